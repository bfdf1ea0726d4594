// The backend conformance suite (`kinbench check-backend NAME`, docs/adding-a-backend.md): what
// every backend must do, checked on every registered problem and on small models kinbench
// builds itself. It ships with the install, so a backend written outside kinbench gets the
// same checks as the in-tree ones (tests/backends_test.cc runs it on every registered backend).
//
// Example (compiled by tests/header_examples.cmake):
//
//   #include <iostream>
//
//   // GSL's checks as `kinbench check-backend gsl` prints them; 0 when none failed.
//   int check_gsl() {
//     const auto checks = kinbench::check_backend("gsl", {});
//     kinbench::print_check_header(std::cout);
//     for (const auto& c : checks) kinbench::print_check(c, std::cout);
//     kinbench::print_check_summary(checks, "gsl", std::cout);
//     return kinbench::all_passed(checks) ? 0 : 1;
//   }
//
// The checks, per problem and formulation the backend takes (on the problem's conformance
// probe, ProblemEntry::probe, a generated instance with ground truth):
//   reaches-reference  from the near-truth start: ok, and the probe's error metric below its
//                      tolerance (the problem is well posed there); `inaccurate` (in the
//                      reference's basin, short of the target) is a warning
//   solves-the-problem (per problem) reaches-reference is ok on some formulation
//   optimal-start      from the answer it just found: still ok (no "no progress" failure)
//   trace              a traced solve (SolveOptions::trace) from the near-truth start: the
//                      backend's recorded points have time_s >= 0 and non-decreasing, counts
//                      non-decreasing and within the solve's, every x finite and of the
//                      formulation's size, the last near the answer; a backend that records
//                      nothing passes with the note "records no trace"
//   default-start      from the formulation's default start: ok means the metric is below
//                      tolerance; any other status carries a reason and a raw status
//   iteration-cap      max_iterations = 1 from the default start: max_iterations (n/a where
//                      the backend reached the reference within the cap, kinbench checked)
//   time-limit         a 1 ns time limit from the default start: timeout (the same n/a)
//   wrong-size-guess   an initial guess of the wrong size: error
//   declines           a formulation the backend does not take: skipped, with a reason
// and once per backend on models kinbench constructs (core/model_problem.h), with known optima:
//   model:rosenbrock                   Rosenbrock from (-1.2, 1): reaches x = (1, 1)
//   model:rosenbrock-iteration-cap     the same with max_iterations = 1: max_iterations
//   model:rosenbrock-time-limit        the same with a 1 ns limit: timeout
//   model:unevaluable                  residuals that cannot be evaluated: failed or error
//   model:non-finite                   residuals that are NaN: not ok, with a reason
//   model:throws                       residuals that throw: error (the exception is caught)
// A model check is n/a when the backend declines the model (skipped with a reason).
#pragma once

#include <functional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "bench/isolation.h"
#include "core/solver.h"

namespace kinbench {

struct ConformanceCheck {
  std::string name = {};         // "reaches-reference", "model:throws", ...
  std::string problem = {};      // "" for a model check
  std::string formulation = {};  // "" for a model check
  std::string expected = {};     // what the check requires, in words
  // The outcome: the status after kinbench's verdict (for a problem) or the backend's own (for
  // a model), its reason and the backend's raw status. `ran` is false for a check that did not
  // apply and so was not run.
  bool ran = false;
  Status status = Status::kError;
  std::string reason = {}, raw_status = {};
  int iterations = 0;
  double seconds = 0.0;  // wall time of the check's solve
  // kWarning: short of the check but within the contract (an `inaccurate` answer: in the
  // reference's basin, above the target gap); it does not fail the suite.
  enum class Verdict { kPassed, kFailed, kNotApplicable, kWarning };
  Verdict verdict = Verdict::kFailed;
  std::string why = {};  // why it failed, or why it does not apply; empty when passed
};

std::string_view to_string(ConformanceCheck::Verdict verdict);

struct ConformanceOptions {
  std::string problem;  // only this problem's checks ("" every registered problem)
  // Time limit of each solve (the probes are small: every in-tree backend needs well under
  // 1 s); a solve that reaches it fails its check as a timeout.
  double time_limit_s = kCheckBackendTimeLimit;
  // Called after each check, as soon as it is made (the CLI prints it then).
  std::function<void(const ConformanceCheck&)> on_check = {};
  // Called before each check's solve, with its name, problem and formulation set.
  std::function<void(const ConformanceCheck&)> on_start = {};
};

// Runs the checks on the registered backend `solver`. Throws std::invalid_argument when no
// backend has that name or `options.problem` names no registered problem.
std::vector<ConformanceCheck> check_backend(std::string_view solver,
                                            const ConformanceOptions& options);

// Seconds a check's solve may run past its time limit before the child is killed.
inline constexpr double kCheckGraceS = 10.0;

// The same in a forked process, so that a backend that crashes or hangs is a failed check, not
// the end of the caller: a child dying of a signal is the check it was in, failed with status
// crash; a solve that runs past options.time_limit_s + grace_s is killed, its check failed
// with status timeout. Either way the checks after it do not run. `on_check` is called in this
// process as each check arrives (`on_start` is the child's). The child is isolated as every
// kinbench worker is (bench/isolation.h: it dies with its parent, runs under `limits`' memory
// limit and counts its failed allocations): a check during which an allocation failed is
// failed, status error "out of memory (limit ...)", whatever the backend then said. A child
// that cannot have its limit fails the check "conformance" and runs none. `kinbench
// check-backend` uses it.
std::vector<ConformanceCheck> check_backend_isolated(std::string_view solver,
                                                     const ConformanceOptions& options,
                                                     double grace_s = kCheckGraceS,
                                                     const IsolationLimits& limits = {});

// True when no check failed (n/a and warnings are not failures).
bool all_passed(const std::vector<ConformanceCheck>& checks);

// The table: a header line, one line per check (verdict, check, problem/formulation, expected,
// what it got, why it failed or does not apply), then the counts and each failed check again.
void print_check(const ConformanceCheck& check, std::ostream& out);
void print_check_header(std::ostream& out);
void print_check_summary(const std::vector<ConformanceCheck>& checks, std::string_view solver,
                         std::ostream& out);

}  // namespace kinbench
