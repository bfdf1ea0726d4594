// The one solve → assess step (kinbench_harness): the only place where a problem's instance
// and the backends meet. A direct solver of the problem runs inside the instance; a backend
// runs on the instance's formulation, and the instance judges what it returned.
#pragma once

#include <string_view>
#include <vector>

#include "bench/trace_rows.h"
#include "core/any_problem.h"
#include "core/outcome.h"
#include "problems/instance.h"
#include "problems/registry.h"

namespace kinbench {

// Runs the backend `solver` on `problem` (skipped when the backend cannot take it, error when
// no backend has that name; a backend's exception is an error result, not the end of the run).
SolveResult run_backend(std::string_view solver, const AnyProblem& problem,
                        const SolveOptions& options);

// Checks native options for `solver` of the problem `entry` (the backend's own table, values
// rewritten canonically): empty when they are valid; else one sentence naming the solver and
// the option. A direct solver of the problem takes none.
std::string check_solver_options(const ProblemEntry& entry, std::string_view solver,
                                 BackendOptions* options);
// Checks checked, canonical native options of the backend `solver` against kinbench's bounds at
// `limits` (its time limit and iteration cap, Solver::check_limits): empty when none lifts one;
// else one sentence naming the solver, the option and the bound. docs/backend-options.md.
std::string check_solver_limits(std::string_view solver, const BackendOptions& options,
                                const SolveOptions& limits);

// Runs `solver` on `instance`: one of its problem's direct solvers, or a registered backend on
// `formulation` (skipped where the instance cannot give that formulation), and returns the
// judged Outcome. The instance's reference is computed first, outside every solve's timing.
// Native options (options.backend_options) on a direct solver are an `error` outcome.
Outcome solve(const Instance& instance, std::string_view solver, std::string_view formulation,
              const SolveOptions& options);

// A row's solves (docs/benchmarking.md, "A row"): one warm-up, then `repeats` timed solves of
// the same input, and the Outcome of the last, judged. A backend's formulation is built once
// and the instance layer (decoding, judging, metrics, a polish) runs once, on the last solve:
// the warm-up and the other repeats are the backend's solve alone. `times` gets the timed
// solves' solve_time_s, in order. A warm-up that is `skipped` is not repeated.
// When `trace` is given it gets the row's trace (bench/trace_rows.h; docs/benchmarking.md,
// "Traces"): a backend's from one more, untimed solve with SolveOptions::trace set, after the
// timed ones (none for a row without an answer, or one that timed out or raised an error); a
// direct solver's is its answer at the median time.
Outcome solve_timed(const Instance& instance, std::string_view solver, std::string_view formulation,
                    const SolveOptions& options, int repeats, std::vector<double>* times,
                    std::vector<TraceRow>* trace = nullptr);

}  // namespace kinbench
