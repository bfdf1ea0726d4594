// The backend interface: a Solver minimises ½‖r(x)‖² subject to h(x) = 0 on any AnyProblem,
// knowing nothing of the problem behind it.
//
// Example (compiled by tests/header_examples.cmake):
//
//   #include "solvers/registry.h"  // a backend by name
//
//   // The answer of Ipopt on `problem` under a 5 s limit, empty unless the backend claims
//   // success (a claim kinbench's verdict then checks: bench/solve.h).
//   std::vector<double> ipopt_answer(const kinbench::AnyProblem& problem) {
//     kinbench::SolveOptions options = kinbench::options_for(kinbench::RowSettings{});
//     options.time_limit_s = 5.0;
//     const kinbench::SolverEntry* entry = kinbench::find_solver("ipopt");
//     const kinbench::SolveResult res = entry->make()->solve(problem, options);
//     return res.status == kinbench::Status::kOk ? res.x : std::vector<double>{};
//   }
//
// Every backend maps its native termination onto Status and keeps its own words in
// `raw_status`, so a failure is a result with a reason, never a crash.
#pragma once

#include <exception>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/any_problem.h"
#include "core/settings.h"
#include "core/size_model.h"
#include "core/trace.h"

namespace kinbench {

// f = ½‖r‖² of the m residuals `r`, for backends that minimise the objective themselves.
inline double half_squared_norm(const double* r, int m) {
  double sum = 0.0;
  for (int i = 0; i < m; ++i) sum += r[i] * r[i];
  return 0.5 * sum;
}

// ∇f = Jᵀr, from the row-major m×n Jacobian of the residuals `r`.
inline void gradient_of_half_squared_norm(const double* jacobian, const double* r, int m, int n,
                                          double* grad) {
  for (int j = 0; j < n; ++j) grad[j] = 0.0;
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) grad[j] += jacobian[i * n + j] * r[i];
  }
}

// The one status vocabulary of every result (docs/design.md).
enum class Status {
  kOk,             // the answer reaches the instance's reference at the target (kinbench checks)
  kInaccurate,     // feasible, in the reference's basin, but its objective gap is above target
  kWrongSolution,  // infeasible, or a local minimum / stall away from the reference
  kMaxIterations,  // iteration or evaluation cap reached
  kFailed,         // the method gave up (singular system, line search failure, ...)
  kError,          // an exception escaped the backend
  kTimeout,        // the time limit was reached
  kCrash,          // the worker process died (harness only)
  kSkipped,        // the solver does not apply to this formulation or instance
  kInvalidInput,   // the instance itself is unusable
};

std::string_view to_string(Status status);
std::optional<Status> status_from_string(std::string_view text);

// A backend's native options (docs/backend-options.md): option name → value as text, as the
// user gave it on `kinbench solve --option key=value` or in a suite's solver table. Each backend
// checks them against its own option table (Solver::check_options) and applies them over the
// settings it derives from SolveOptions: a native option wins.
using BackendOptions = std::map<std::string, std::string>;

// The canonical text of a backend's options: "key=value;key=value" in key order, "" for none.
// Keys hold no '=', ';' or space and values no ';' (check_option_text), so the text is one
// field of the results CSV and part of a row's identity.
std::string canonical_options(const BackendOptions& options);
// Empty when `key` and `value` can be written as canonical text; else what is wrong.
std::string check_option_text(const std::string& key, const std::string& value);

struct SolveOptions {
  // Stopping tolerances. Their meaning follows each backend's own (relative cost decrease,
  // relative step, gradient / KKT error, constraint violation); docs/design.md maps them.
  double function_tolerance = 1e-14;
  double parameter_tolerance = 1e-12;
  double gradient_tolerance = 1e-12;
  double constraint_tolerance = 1e-11;
  int max_iterations = kDefaultMaxIterations;
  // Cap on model evaluations for backends that count evaluations rather than iterations
  // (NLopt); 0 lets the backend derive one from max_iterations and the problem size.
  int max_evaluations = 0;
  double time_limit_s = kSolveTimeLimit;
  // Empty: the formulation's default initial guess.
  std::vector<double> initial_guess;
  // kinbench's verdict target, not a backend option: an answer is `ok` when its objective gap
  // to the instance's reference is at most this (core/verdict.h).
  double target_gap = kDefaultTargetGap;
  // kinbench's, not a backend option: whether a backend's judged outcome carries the problem's
  // solution fields (a circle's center and sampled arc path, a pose: ProblemInstance::
  // solution_fields). `kinbench solve` prints them; the harness, whose CSV has no solution,
  // leaves them off (they would be a tenth of a small Ceres solve). The verdict, objective and
  // metrics do not depend on it. A direct solver's own fields are always there.
  bool solution_details = true;
  // The backend's native options, already checked and canonical (Solver::check_options).
  BackendOptions backend_options;
  // kinbench's, not a backend option: when set, the backend records its iterates into it
  // through its library's own hook (core/trace.h): Trace::begin() where its solve clock starts,
  // Trace::record() at each iterate, in the formulation's parameters. Set only on the untimed
  // replay of a row (bench/trace_rows.h), never on a timed solve. Null: no recording, and no
  // cost of it.
  Trace* trace = nullptr;
};

struct SolveResult {
  Status status = Status::kFailed;
  std::string reason;      // one human sentence when status is not kOk
  std::string raw_status;  // the backend's own termination code or message
  std::vector<double> x;   // final parameters (empty when the backend produced none)
  int iterations = 0;
  // The model's evaluations (docs/design.md, "Solvers"): `evaluations` counts the points x at
  // which the backend had the residual vector r(x) (or ½‖r(x)‖²) computed, alone or together
  // with derivatives, once per computation (a value the backend reuses from its own cache is
  // not counted again; the same x evaluated twice counts twice). `jacobian_evaluations` counts
  // those of them that also computed derivatives: the Jacobian, or the gradient Jᵀr. So
  // 0 <= jacobian_evaluations <= evaluations, and a derivative-free method has none.
  // Evaluations of the equalities h(x) and of the Lagrangian Hessian are not counted.
  int evaluations = 0;
  int jacobian_evaluations = 0;
  double setup_time_s = 0.0;  // building the library's problem, and releasing it after the solve
  double solve_time_s = 0.0;
  // Filled by the backend alone: its library's own final ½‖r‖² at `x`, in the formulation's
  // normalised units (Ceres' Summary::final_cost, Ipopt's final objective; NLopt and
  // TinySolver AnyProblem::cost(x)); NaN without one (direct solvers leave it NaN). Nothing
  // downstream reads or overwrites it, and it is written nowhere: the verdict (assess(),
  // core/verdict.h) takes the problem's objective from the decoded answer (the problem's
  // judge()) into Outcome::objective, Σ r² in the user's units without the ½, which is what the
  // CSV's `objective` and `kinbench solve`'s "objective" hold. It is for callers of
  // Solver::solve itself.
  double objective = std::numeric_limits<double>::quiet_NaN();
};

class Solver {
 public:
  virtual ~Solver() = default;
  // Why this backend cannot solve a formulation with these traits; empty when it can.
  virtual std::string unsupported_reason(const FormulationTraits& traits) const = 0;
  // Never throws for a numerical failure: every outcome is a SolveResult.
  virtual SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const = 0;
  // What its first iteration costs by size (core/size_model.h); none for a backend whose
  // iterations are cheap at every size it accepts. solve() declines by it.
  virtual std::optional<SizeModel> size_model(const FormulationTraits&) const {
    return std::nullopt;
  }
  // Checks native options against the backend's own option table and rewrites each value in
  // its canonical text (1e-8 for 0.00000001, an enum's own spelling), so that equal settings
  // make equal rows. Empty when every option is known and its value well-typed and in range;
  // else one sentence naming the first bad option. A backend without options rejects any.
  virtual std::string check_options(BackendOptions* options) const;
  // Checks native options (already through check_options, canonical) against kinbench's bounds
  // at `limits` (its time limit and iteration cap; docs/backend-options.md, "Bounds"): an option
  // may tighten them, never lift them. Empty when none lifts one; else one sentence naming the
  // option and the bound. A backend's solve() also holds every bound whatever its options say
  // (it clamps a time or iteration option to the bound), so this is the up-front refusal
  // (`kinbench solve`, a suite's solver table) of what would otherwise be overridden.
  virtual std::string check_limits(const BackendOptions& /*options*/,
                                   const SolveOptions& /*limits*/) const {
    return {};
  }
  // The native settings a solve with `options` runs with (its backend_options, checked, over
  // what the backend derives from the rest), option by option as check_options accepts them;
  // meta.json records them for the suite's settings: the backend's effective defaults.
  virtual BackendOptions effective_options(const SolveOptions& options) const {
    return options.backend_options;
  }
};

// Options under a row's settings (its iteration cap, time limit and verdict target), the rest
// as SolveOptions' defaults.
SolveOptions options_for(const RowSettings& settings);

// The initial guess a solve starts from: options.initial_guess, or the formulation's.
// Throws std::invalid_argument when the given guess has the wrong size.
std::vector<double> starting_point(const AnyProblem& problem, const SolveOptions& options);

// Result helpers shared by the backends.
SolveResult skipped(std::string reason);
// Status `error` for native options the backend refuses at solve time (raw_status "options").
SolveResult invalid_options(std::string why);
// Records an exception that escaped a backend's library as status `error`.
void record_exception(const std::exception& e, SolveResult* result);

}  // namespace kinbench
