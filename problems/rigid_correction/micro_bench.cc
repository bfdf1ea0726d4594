// rigid_correction's own micro benchmarks (part of kinbench_micro;
// problems/rigid_correction/CMakeLists.txt).
#include <benchmark/benchmark.h>
#include <ceres/ceres.h>

#include <Eigen/Geometry>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "bench/micro/anchor.h"
#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/model.h"
#include "solvers/ceres_settings.h"
#include "solvers/registry.h"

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

// Anchor (issue 16) of the sparse path: the `ceres` backend on `reduced` for 2000 markers
// (one AutoDiffCostFunction per marker block, DENSE_SCHUR with the points eliminated, chosen
// by ceres_structure) against the same solve wired by hand: the same block functor
// (ReducedFormulation::Marker) in AutoDiffCostFunction<Marker, 6, 6, 3>, the points in the
// first elimination group, the backend's options and linear solver.
void register_sparse_anchor() {
  const kb::ProblemEntry& entry = *kb::find_problem("rigid_correction");
  const std::shared_ptr<const kb::Instance> instance = entry.from_json(
      kb::generate_instance(entry, {{"points", 2000}, {"noise", 0.01}, {"seed", 7}}));
  const std::shared_ptr<const kb::AnyProblem> problem = instance->formulation("reduced");
  kb::micro::register_backend_anchor("ceres_rigid_n2000", "ceres", problem);
  benchmark::RegisterBenchmark(
      "anchor/ceres_rigid_n2000/reference", [problem](benchmark::State& s) {
        using Model = kb::rigid::ReducedFormulation;
        const Model& model = dynamic_cast<const kb::ModelProblem<Model>&>(*problem).model();
        ceres::Solver::Options options = kb::ceres_backend_options(kb::SolveOptions{}, false);
        options.linear_solver_type = ceres::DENSE_SCHUR;
        int iterations = 0;
        for (auto _ : s) {
          std::vector<double> x = problem->initial_guess();
          ceres::Problem p;
          auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
          const double inv_scale = 1.0 / model.motion_scale();
          for (int i = 0; i < model.n; ++i) {
            auto* marker = new Model::Marker;
            marker->inv_scale = inv_scale;
            for (int c = 0; c < 3; ++c) {
              marker->x1[c] = model.x1[3 * i + c];
              marker->x2[c] = model.x2[3 * i + c];
            }
            p.AddResidualBlock(new ceres::AutoDiffCostFunction<Model::Marker, 6, 6, 3>(marker),
                               nullptr, x.data(), x.data() + 6 + 3 * i);
            ordering->AddElementToGroup(x.data() + 6 + 3 * i, 0);
          }
          ordering->AddElementToGroup(x.data(), 1);
          options.linear_solver_ordering = ordering;
          ceres::Solver::Summary summary;
          ceres::Solve(options, &p, &summary);
          iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
          benchmark::DoNotOptimize(x);
        }
        s.counters["iterations"] = iterations;
      });
}

[[maybe_unused]] const bool registered = (register_anchors(), register_sparse_anchor(), true);

}  // namespace
