// Google Benchmark cases generated from the registries: every solver (direct and backend ×
// formulation) on every shipped paper instance; each problem adds its own from its folder
// (the MICRO sources of problems/<id>/CMakeLists.txt, registered when they load). These time the
// whole kinbench::solve (instance layer included); their counter `layer` is the instance
// layer's cost as a fraction of the backend's own setup and solve time. Run with
//   kinbench_micro --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
//                  --benchmark_out=results/micro.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "bench/solve.h"
#include "problems/registry.h"
#include "solvers/registry.h"

#ifndef KINBENCH_SOURCE_DIR
#define KINBENCH_SOURCE_DIR "."
#endif

namespace kb = kinbench;

namespace {

void run_solve(benchmark::State& state, std::shared_ptr<kb::Instance> instance, std::string solver,
               std::string formulation, std::vector<double> initial_guess) {
  kb::SolveOptions options;
  options.initial_guess = std::move(initial_guess);
  options.solution_details = false;  // as the harness solves: its CSV has no solution
  kb::Outcome last;
  // The backend's (or direct method's) own times, to tell the instance layer's share: the
  // counter `layer` is (whole solve − setup − solve time) / (setup + solve time).
  double own_s = 0.0;
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    last = solve(*instance, solver, formulation, options);
    own_s += last.result.setup_time_s + last.result.solve_time_s;
    benchmark::DoNotOptimize(last.objective);
  }
  const double whole_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (own_s > 0.0) state.counters["layer"] = (whole_s - own_s) / own_s;
  if (last.result.status != kb::Status::kOk) {
    state.SkipWithError(
        ("status " + std::string(kb::to_string(last.result.status)) + ": " + last.result.reason)
            .c_str());
  }
  state.counters["iterations"] = last.result.iterations;
  state.counters["evaluations"] = last.result.evaluations;
}

void register_all() {
  for (const auto& problem : kb::problem_registry()) {
    const std::filesystem::path dir =
        std::filesystem::path(KINBENCH_SOURCE_DIR) / "problems" / problem.name / "instances";
    if (!std::filesystem::is_directory(dir)) continue;
    std::vector<std::filesystem::path> files;
    for (const auto& f : std::filesystem::directory_iterator(dir)) files.push_back(f.path());
    std::sort(files.begin(), files.end());
    for (const auto& file : files) {
      std::ifstream in(file);
      std::shared_ptr<kb::Instance> instance = problem.from_json(nlohmann::json::parse(in));
      const std::string prefix = problem.name + "/" + instance->name() + "/";
      for (const auto& d : problem.direct_solvers) {
        benchmark::RegisterBenchmark((prefix + kb::kClosedForm + "/" + d.name).c_str(), run_solve,
                                     instance, d.name, std::string(), std::vector<double>());
      }
      for (const auto& s : kb::solver_registry()) {
        const auto backend = s.make();
        for (const auto& f : problem.formulations) {
          if (!backend->unsupported_reason(instance->formulation(f.name)->traits()).empty()) {
            continue;
          }
          benchmark::RegisterBenchmark((prefix + f.name + "/" + s.name).c_str(), run_solve,
                                       instance, s.name, f.name, std::vector<double>());
          // A warm start where the problem has one (ProblemEntry::near_truth_init).
          if (problem.near_truth_init.empty()) continue;
          try {
            const auto warm = instance->initial_guess(f.name, problem.near_truth_init);
            benchmark::RegisterBenchmark(
                (prefix + f.name + "/" + s.name + "/init=" + problem.near_truth_init).c_str(),
                run_solve, instance, s.name, f.name, warm);
          } catch (const kb::InputError&) {  // an instance without a truth
          }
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
