// The kinbench side of every anchor (anchor/<case>/kinbench in kinbench_micro, docs/
// benchmarking.md "Anchors"): the registered backend alone, Solver::solve on the AnyProblem
// with default SolveOptions, no verdict. Each problem's micro_bench.cc registers the hand-wired
// reference beside it.
#pragma once

#include <benchmark/benchmark.h>

#include <memory>
#include <string>

#include "core/any_problem.h"
#include "core/solver.h"
#include "solvers/registry.h"

namespace kinbench::micro {

inline void register_backend_anchor(const std::string& name, const std::string& solver,
                                    std::shared_ptr<const AnyProblem> problem) {
  benchmark::RegisterBenchmark(("anchor/" + name + "/kinbench").c_str(),
                               [solver, problem](benchmark::State& state) {
                                 const auto backend = find_solver(solver)->make();
                                 const SolveOptions options;
                                 SolveResult r;
                                 for (auto _ : state) {
                                   r = backend->solve(*problem, options);
                                   benchmark::DoNotOptimize(r.x);
                                 }
                                 state.counters["iterations"] = r.iterations;
                                 if (r.status != Status::kOk) state.SkipWithError(r.reason.c_str());
                               });
}

}  // namespace kinbench::micro
