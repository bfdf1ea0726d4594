// The calibration of the backends' size models (core/size_model.h): each backend's first
// iteration (max_iterations = 1, no time limit) on generated instances of growing size, with
// the model's units and the measured seconds per unit. Run on an idle machine with
//   kinbench_size_model --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
//                       --benchmark_out=size_model.json --benchmark_out_format=json
// (the sizes: bench/micro/size_model.toml, a suite; --suite=PATH another) and set each
// backend's constant to the largest s_per_unit_model of its rows (conservative:
// the model then over- rather than under-estimates). docs/benchmarking.md, "Size models".
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>

#include "bench/suite.h"
#include "solvers/registry.h"

namespace kb = kinbench;

namespace {

void first_iteration(benchmark::State& state, std::shared_ptr<const kb::Instance> instance,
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

// One benchmark per job of the calibration suite (bench/micro/size_model.toml, or the file given
// as --suite=PATH): the job's backend on its formulation of its instance. Direct solvers have
// no iterations and are left out.
void register_all(const std::string& suite_path) {
  const kb::Suite suite = kb::read_suite(suite_path, "");
  for (const kb::Job& job : kb::expand(suite)) {
    if (job.formulation == kb::kClosedForm) continue;
    for (size_t k = 0; k < job.instances.size(); ++k) {
      const std::shared_ptr<const kb::Instance>& instance = job.instances[k];
      benchmark::RegisterBenchmark((job.problem->name + "/" + job.formulation + "/" + job.solver +
                                    "/" + job.rows[k].instance)
                                       .c_str(),
                                   first_iteration, instance, job.backend, job.formulation)
          ->UseManualTime()
          ->Iterations(1)
          ->Unit(benchmark::kMillisecond);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  std::string suite = KINBENCH_SOURCE_DIR "/bench/micro/size_model.toml";
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--suite=", 0) == 0) {
      suite = arg.substr(8);
    } else {
      std::fprintf(stderr, "kinbench_size_model: unknown argument '%s'\n", argv[i]);
      return 2;
    }
  }
  try {
    register_all(suite);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "kinbench_size_model: %s\n", e.what());
    return 2;
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
