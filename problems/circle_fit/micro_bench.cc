// circle_fit's own micro benchmarks (part of kinbench_micro; problems/circle_fit/CMakeLists.txt).
#include <benchmark/benchmark.h>
#include <ceres/ceres.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/micro/ipopt_reference.h"
#include "core/model_problem.h"
#include "problems/circle_fit/model.h"
#include "problems/registry.h"
#include "solvers/ceres_settings.h"
#include "solvers/registry.h"

#ifndef KINBENCH_SOURCE_DIR
#define KINBENCH_SOURCE_DIR "."
#endif

namespace kb = kinbench;

namespace {

using Model = kb::circle::ReducedFormulation;

struct DynamicFunctor {
  const Model* model;
  template <class T>
  bool operator()(T const* const* x, T* r) const {
    return model->residuals(x[0], r);
  }
};

struct Functor {
  const Model* model;
  template <class T>
  bool operator()(const T* x, T* r) const {
    return model->residuals(x, r);
  }
};

// Anchors (issue 15) on the reduced formulation of a noisy 120° arc: the `ceres` backend
// against the same solve wired by hand (AutoDiffCostFunction<F, DYNAMIC, 2>, the backend's
// options), and the `ipopt` backend against a minimal TNLP (bench/micro/ipopt_reference.h).
void register_anchors() {
  std::ifstream in(std::filesystem::path(KINBENCH_SOURCE_DIR) /
                   "problems/circle_fit/instances/arc120_n9_noise.json");
  const std::shared_ptr<const kb::Instance> instance =
      kb::find_problem("circle_fit")->from_json(nlohmann::json::parse(in));
  const std::shared_ptr<const kb::AnyProblem> problem = instance->formulation("reduced");
  kb::micro::register_ipopt_anchor("ipopt_circle", problem);
  kb::micro::register_backend_anchor("ceres_circle", "ceres", problem);
  benchmark::RegisterBenchmark("anchor/ceres_circle/reference", [problem](benchmark::State& s) {
    const Model& model = dynamic_cast<const kb::ModelProblem<Model>&>(*problem).model();
    const ceres::Solver::Options options = kb::ceres_backend_options(kb::SolveOptions{}, false);
    int iterations = 0;
    for (auto _ : s) {
      std::vector<double> x = problem->initial_guess();
      ceres::Problem p;
      p.AddResidualBlock(new ceres::AutoDiffCostFunction<Functor, ceres::DYNAMIC, 2>(
                             new Functor{&model}, model.num_residuals()),
                         nullptr, x.data());
      ceres::Solver::Summary summary;
      ceres::Solve(options, &p, &summary);
      iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
      benchmark::DoNotOptimize(x);
    }
    s.counters["iterations"] = iterations;
  });
  // For comparison: what the backend did before the model declared its size.
  benchmark::RegisterBenchmark(
      "anchor/ceres_circle/reference_dynamic", [problem](benchmark::State& s) {
        const Model& model = dynamic_cast<const kb::ModelProblem<Model>&>(*problem).model();
        const ceres::Solver::Options options = kb::ceres_backend_options(kb::SolveOptions{}, false);
        for (auto _ : s) {
          std::vector<double> x = problem->initial_guess();
          ceres::Problem p;
          auto* cost =
              new ceres::DynamicAutoDiffCostFunction<DynamicFunctor, 8>(new DynamicFunctor{&model});
          cost->AddParameterBlock(2);
          cost->SetNumResiduals(model.num_residuals());
          p.AddResidualBlock(cost, nullptr, x.data());
          ceres::Solver::Summary summary;
          ceres::Solve(options, &p, &summary);
          benchmark::DoNotOptimize(x);
        }
      });
}

[[maybe_unused]] const bool registered = (register_anchors(), true);

}  // namespace
