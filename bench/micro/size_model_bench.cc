// The calibration of the backends' size models (core/size_model.h): each backend's first
// iteration (max_iterations = 1, no time limit) on generated instances of growing size, with
// the model's units and the measured seconds per unit. Run on an idle machine with
//   kinbench_size_model --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
//                       --benchmark_out=size_model.json --benchmark_out_format=json
// and set each backend's constant to the largest s_per_unit_model of its rows (conservative:
// the model then over- rather than under-estimates). docs/benchmarking.md, "Size models".
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>

#include "problems/registry.h"
#include "solvers/registry.h"

namespace kb = kinbench;

namespace {

void first_iteration(benchmark::State& state, std::shared_ptr<kb::Instance> instance,
                     std::string solver, std::string formulation) {
  const auto problem = instance->formulation(formulation);
  const auto backend = kb::find_solver(solver)->make();
  const auto model = backend->size_model(problem->traits());
  kb::SolveOptions options;
  options.max_iterations = 1;
  options.time_limit_s = 1e6;
  kb::SolveResult last;
  double total_s = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    last = backend->solve(*problem, options);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(s);
    total_s += s;
  }
  const double n = problem->num_parameters(), m = problem->num_residuals(),
               p = problem->num_equalities();
  state.counters["n"] = n;
  state.counters["m"] = m;
  state.counters["p"] = p;
  if (model) {
    const double units = model->units(n, m, p);
    const double evaluation_s = kb::measure_evaluation_s(*problem);
    state.counters["units"] = units;
    state.counters["evaluation_s"] = evaluation_s;
    state.counters["evaluations"] = last.evaluations;
    state.counters["model_s"] = kb::estimate_first_step_s(*model, *problem, evaluation_s);
    // The measured step: per check of the time limit (per evaluation for NLopt's models).
    const double steps = model->per_evaluation ? std::max(1, last.evaluations) : 1.0;
    const double step_s = total_s / static_cast<double>(state.iterations()) / steps;
    state.counters["step_s"] = step_s;
    // Seconds per unit: the constant the model needs for this row, beyond the evaluations.
    if (units > 0.0) {
      state.counters["s_per_unit"] =
          (step_s - model->evaluations_per_step() * evaluation_s) / units;
    }
  }
  state.SetLabel(std::string(kb::to_string(last.status)));
}

void register_all() {
  struct Size {
    const char* problem;
    const char* key;
    std::vector<int> values;
  };
  const Size sizes[] = {{"rigid_correction", "points", {25, 50, 100, 200, 400}},
                        {"circle_fit", "points", {10000, 100000, 1000000}}};
  // Beyond these sizes a first iteration takes minutes (COBYLA's linear models, SLSQP and the
  // nested-Jet Hessian with equalities): the smaller sizes calibrate them.
  const auto too_slow = [](const std::string& solver, const std::string& formulation, int v) {
    if (solver == "nlopt:cobyla") return v > 50;
    if (solver == "ipopt" || (solver == "nlopt" && formulation == "constrained")) return v > 200;
    return false;
  };
  for (const auto& size : sizes) {
    const kb::ProblemEntry& entry = *kb::find_problem(size.problem);
    for (const int v : size.values) {
      nlohmann::json params = {{size.key, v}, {"noise", 0.01}, {"seed", 1}};
      const std::shared_ptr<kb::Instance> instance =
          entry.from_json(kb::generate_instance(entry, params));
      for (const auto& f : entry.formulations) {
        const auto problem = instance->formulation(f.name);
        for (const auto& s : kb::solver_registry()) {
          const auto backend = s.make();
          if (!backend->unsupported_reason(problem->traits()).empty()) continue;
          if (too_slow(s.name, f.name, v)) continue;
          benchmark::RegisterBenchmark((std::string(size.problem) + "/" + f.name + "/" + s.name +
                                        "/" + size.key + ":" + std::to_string(v))
                                           .c_str(),
                                       first_iteration, instance, s.name, f.name)
              ->UseManualTime()
              ->Iterations(1)
              ->Unit(benchmark::kMillisecond);
        }
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  register_all();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
