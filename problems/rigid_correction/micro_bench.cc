// rigid_correction's own micro benchmarks (part of kinbench_micro;
// problems/rigid_correction/CMakeLists.txt).
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/rigid_correction/kabsch.h"

namespace kb = kinbench;

namespace {

// The points of a generated instance's "pose1"/"pose2" as 3 × n matrices.
Eigen::Matrix3Xd points(const nlohmann::json& doc, const std::string& key) {
  const auto list = kb::read_points(doc, key);
  Eigen::Matrix3Xd m(3, static_cast<Eigen::Index>(list.size()));
  for (size_t i = 0; i < list.size(); ++i) {
    for (int k = 0; k < 3; ++k) m(k, static_cast<Eigen::Index>(i)) = list[i][k];
  }
  return m;
}

// Anchors (issue 15): `kabsch` (the SVD fit with reflection guard and the midpoint correction)
// through the instance, timed as its row is (the method's own solve_time_s, manual time),
// against the same work hand-wired on Eigen: Eigen::umeyama(P, Q, false), then the same
// midpoint correction (both poses), in a tight loop. `core` is kinbench's kabsch_correction
// in the same tight loop: kinbench/core is what the instance layer around the timed call costs
// the timed call itself (cold caches and a heap churned by judging and metrics between
// calls), core/reference what kinbench's own code costs against Eigen's.
void register_anchors() {
  const kb::ProblemEntry& entry = *kb::find_problem("rigid_correction");
  for (const int n : {3, 100}) {
    const nlohmann::json doc =
        kb::generate_instance(entry, {{"points", n}, {"noise", 0.01}, {"seed", 7}});
    const std::shared_ptr<const kb::Instance> instance = entry.from_json(doc);
    const std::string name = "anchor/kabsch_n" + std::to_string(n);
    benchmark::RegisterBenchmark((name + "/kinbench").c_str(), [instance](benchmark::State& s) {
      for (auto _ : s) {
        const auto o = instance->solve_direct("kabsch", {});
        s.SetIterationTime(o->result.solve_time_s);
        if (o->result.status != kb::Status::kOk) s.SkipWithError(o->result.reason.c_str());
      }
    })->UseManualTime();
    const Eigen::Matrix3Xd P = points(doc, "pose1"), Q = points(doc, "pose2");
    benchmark::RegisterBenchmark((name + "/reference").c_str(), [P, Q](benchmark::State& s) {
      for (auto _ : s) {
        const Eigen::Matrix4d T = Eigen::umeyama(P, Q, false);
        const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
        const Eigen::Vector3d t = T.topRightCorner<3, 1>();
        const Eigen::Matrix3Xd pose2 = 0.5 * (((R * P).colwise() + t) + Q);
        const Eigen::Matrix3Xd pose1 = R.transpose() * (pose2.colwise() - t);
        benchmark::DoNotOptimize(pose1.data());
        benchmark::DoNotOptimize(pose2.data());
      }
    });
    kb::rigid::Data data;
    data.pose1 = P;
    data.pose2 = Q;
    benchmark::RegisterBenchmark((name + "/core").c_str(), [data](benchmark::State& s) {
      for (auto _ : s) {
        const kb::rigid::Correction c = kb::rigid::kabsch_correction(data);
        benchmark::DoNotOptimize(c.pose1.data());
        benchmark::DoNotOptimize(c.pose2.data());
      }
    });
  }
}

[[maybe_unused]] const bool registered = (register_anchors(), true);

}  // namespace
