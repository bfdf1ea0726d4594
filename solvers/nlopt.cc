// Backends `nlopt` (LD_SLSQP), `nlopt:lbfgs` (LD_LBFGS) and `nlopt:cobyla` (LN_COBYLA):
// NLopt minimises f(x) = ½‖r(x)‖², gradient Jᵀr from the shared Jet evaluator (O(nonzeros),
// block by block where the formulation declares residual blocks), with the
// formulation's equalities as one vector constraint (row-major Jacobian, NLopt's layout).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <nlopt.hpp>

#include "core/timer.h"
#include "solvers/option_table.h"
#include "solvers/registry.h"

namespace kinbench {
namespace {

struct Callback {
  const AnyProblem* problem;
  std::vector<double> r;
  int evaluations = 0;           // of f, with or without the gradient
  int gradient_evaluations = 0;  // of those, with the gradient (NLopt asked for it)
  bool evaluation_failed = false;
  bool non_finite = false;  // the model returned NaN or Inf
  // What the model threw (the first), which ends the run as an `error` result. NLopt's C++
  // wrapper would map it to a code (std::invalid_argument to INVALID_ARGS, anything else to
  // FAILURE) and lose its message.
  std::exception_ptr exception = nullptr;
  Trace* trace = nullptr;  // a traced solve's (traced_objective)
};

// Runs `evaluate` for a callback: an exception from the model is kept and NLopt stopped.
template <class F>
void guarded(Callback* cb, F&& evaluate) {
  try {
    evaluate();
  } catch (const nlopt::forced_stop&) {
    throw;
  } catch (const std::exception&) {
    if (!cb->exception) cb->exception = std::current_exception();
    throw nlopt::forced_stop();
  }
}

// f = ½‖r‖² and, when NLopt asks, ∇f = Jᵀr in O(nonzeros) (AnyProblem::cost_and_gradient).
double objective(unsigned n, const double* x, double* grad, void* data) {
  auto* cb = static_cast<Callback*>(data);
  const AnyProblem& p = *cb->problem;
  ++cb->evaluations;
  if (grad) ++cb->gradient_evaluations;
  double f = 0.0;
  bool ok = false;
  guarded(cb, [&] {
    ok = grad ? p.cost_and_gradient(x, &f, grad)
              : p.evaluate_sparse(x, cb->r.data(), nullptr) &&
                    (f = half_squared_norm(cb->r.data(), p.num_residuals()), true);
  });
  if (!ok) {
    cb->evaluation_failed = true;
    throw nlopt::forced_stop();
  }
  // NLopt's algorithms do not test what they are given: on NaN residuals COBYLA ran on past its
  // time limit (kinbench check-backend, model:non-finite). A non-finite value stops the solve.
  bool finite = std::isfinite(f);
  for (unsigned i = 0; grad != nullptr && finite && i < n; ++i) finite = std::isfinite(grad[i]);
  if (!finite) {
    cb->evaluation_failed = cb->non_finite = true;
    throw nlopt::forced_stop();
  }
  return f;
}

// A traced solve's objective (core/trace.h): NLopt has no iteration callback, so each
// evaluation is recorded (iteration = evaluation count), at the x NLopt passed; NLopt reports
// no gradient or step norm. An untraced solve runs on objective() itself.
double traced_objective(unsigned n, const double* x, double* grad, void* data) {
  const double f = objective(n, x, grad, data);  // throws forced_stop on a failed evaluation
  auto* cb = static_cast<Callback*>(data);
  cb->trace->record({.iteration = cb->evaluations,
                     .evaluations = cb->evaluations,
                     .jacobian_evaluations = cb->gradient_evaluations},
                    x, n);
  return f;
}

void equality_constraints(unsigned m, double* h, unsigned /*n*/, const double* x, double* grad,
                          void* data) {
  auto* cb = static_cast<Callback*>(data);
  bool ok = false;
  guarded(cb, [&] { ok = cb->problem->equalities(x, h, grad); });
  if (!ok) {
    cb->evaluation_failed = true;
    throw nlopt::forced_stop();
  }
  for (unsigned i = 0; i < m; ++i) {
    if (!std::isfinite(h[i])) {
      cb->evaluation_failed = cb->non_finite = true;
      throw nlopt::forced_stop();
    }
  }
}

// COBYLA builds linear models from n + 1 points and treats each equality as two inequalities;
// its cost per step grows like (n + 2m) n². Measured on a 20-point rigid_correction instance
// (120 parameters, 54 equalities): no convergence in 60 s, F0 still 5e-4 above the optimum,
// while 60 parameters and 24 equalities converge in 1.7 s. Larger constrained formulations
// are skipped with this reason rather than left to run into the time limit.
constexpr int kCobylaMaxConstrainedParameters = 100;

// Seconds per unit of each algorithm's first iteration (core/size_model.h), measured with
// kinbench_size_model (docs/benchmarking.md, "Size models"). SLSQP's dense least-squares
// subproblem is far slower per flop with equalities than without. Without equalities the
// calibration (≤ 400 markers, 2.2e-10) was 8× low beyond the cache: on rigid_correction
// `reduced` the first evaluation step took 0.9 s at n = 906, 10.8 s at 1806 and 50 s at 3006
// (1.2e-9, 1.8e-9, 1.85e-9 per n³; issue 16's scale suite, where nlopt ran past its 30 s limit
// into the watchdog).
constexpr double kSlsqpSecondsPerUnit = 2e-9;
constexpr double kSlsqpConstrainedSecondsPerUnit = 1e-9;
constexpr double kCobylaSecondsPerUnit = 5e-10;

// What an NLopt solve is configured with: kinbench's mapping of SolveOptions, then the native
// options (docs/backend-options.md), each an NLopt stopping criterion or setting of the same
// name (nlopt_set_<name>; constraint_tol is the tolerance of every equality).
struct NloptSettings {
  double ftol_rel = 0.0, ftol_abs = 0.0, xtol_rel = 0.0, xtol_abs = 0.0;
  double maxtime = 0.0, constraint_tol = 0.0;
  // 0: derived from SolveOptions::max_iterations and the size (see solve()).
  int maxeval = 0;
  // L-BFGS's number of stored gradients; 0: NLopt's own choice (nlopt_set_vector_storage).
  int vector_storage = 0;
  // COBYLA's first step, relative to each parameter's size (at least 1); 0: kinbench's 0.1.
  double initial_step = 0.0;
};

// L-BFGS's history within kinbench's storage bound (history_cap: NLopt's own rule for its
// default, luksan_plis's MEMAVAIL / n, at least 10) and the evaluation cap, beyond which it
// cannot fill. Measured before: vector_storage = 100000 on 906 parameters allocated 720 MB and
// took 3.2 s against a 1 s limit (the history is allocated and zeroed before NLopt's clock).
std::int64_t storage_cap(int n, std::int64_t max_evaluations) {
  return std::max<std::int64_t>(1, std::min<std::int64_t>(history_cap(10, n), max_evaluations));
}

NloptSettings settings_of(const SolveOptions& options) {
  NloptSettings s;
  s.ftol_rel = options.function_tolerance;
  s.xtol_rel = options.parameter_tolerance;
  s.maxtime = options.time_limit_s;
  s.constraint_tol = options.constraint_tolerance;
  s.maxeval = options.max_evaluations;
  return s;
}

const OptionTable<NloptSettings>& option_table() {
  static const OptionTable<NloptSettings> table = [] {
    OptionTable<NloptSettings> t("NLopt");
    constexpr double kBig = std::numeric_limits<double>::max();
    t.real("ftol_rel", &NloptSettings::ftol_rel, 0.0, kBig);
    t.real("ftol_abs", &NloptSettings::ftol_abs, 0.0, kBig);
    t.real("xtol_rel", &NloptSettings::xtol_rel, 0.0, kBig);
    t.real("xtol_abs", &NloptSettings::xtol_abs, 0.0, kBig);
    t.real("maxtime", &NloptSettings::maxtime, 0.0, kBig);
    t.real("constraint_tol", &NloptSettings::constraint_tol, 0.0, kBig);
    t.integer("maxeval", &NloptSettings::maxeval, 0);
    t.integer("vector_storage", &NloptSettings::vector_storage, 0);
    t.real("initial_step", &NloptSettings::initial_step, 0.0, 1e6);
    return t;
  }();
  return table;
}

class NloptSolver final : public Solver {
 public:
  explicit NloptSolver(std::string_view variant) {
    if (variant == "lbfgs") {
      algorithm_ = nlopt::LD_LBFGS;
      supports_equalities_ = false;
    } else if (variant == "cobyla") {
      algorithm_ = nlopt::LN_COBYLA;
      derivative_free_ = true;
    } else {
      algorithm_ = nlopt::LD_SLSQP;
    }
  }

  std::string unsupported_reason(const FormulationTraits& traits) const override {
    if (traits.has_equalities && !supports_equalities_) {
      return std::string("NLopt ") +
             nlopt_algorithm_name(static_cast<nlopt_algorithm>(algorithm_)) +
             " has no equality constraints; use an unconstrained formulation";
    }
    if (derivative_free_ && traits.num_equalities > 0 &&
        traits.num_parameters > kCobylaMaxConstrainedParameters) {
      return "COBYLA with " + std::to_string(traits.num_equalities) + " equalities on " +
             std::to_string(traits.num_parameters) + " parameters is beyond its reach (limit " +
             std::to_string(kCobylaMaxConstrainedParameters) +
             "); use an unconstrained formulation";
    }
    return {};
  }

  std::optional<SizeModel> size_model(const FormulationTraits& traits) const override {
    // NLopt checks maxtime at every evaluation: the models are per evaluation.
    if (algorithm_ == nlopt::LD_LBFGS) {
      return SizeModel{SizeModel::Work::kEvaluationOnly, 0.0, true};
    }
    if (derivative_free_) {
      return SizeModel{SizeModel::Work::kDerivativeFree, kCobylaSecondsPerUnit, true};
    }
    return SizeModel{SizeModel::Work::kKkt,
                     traits.has_equalities ? kSlsqpConstrainedSecondsPerUnit : kSlsqpSecondsPerUnit,
                     true};
  }

  std::string check_options(BackendOptions* options) const override {
    NloptSettings s = settings_of(SolveOptions{});
    if (auto why = option_table().apply(options, &s); !why.empty()) return why;
    // 0 is NLopt's "no limit" for both (nlopt_set_maxtime, nlopt_set_maxeval): kinbench's
    // bounds hold on every solve, so it is refused rather than silently replaced.
    const bool no_time_limit = options->count("maxtime") && s.maxtime == 0.0;
    if (no_time_limit || (options->count("maxeval") && s.maxeval == 0)) {
      const std::string key = no_time_limit ? "maxtime" : "maxeval";
      return "NLopt option '" + key + "' = '" + options->at(key) +
             "' is NLopt's 'no limit': kinbench's " +
             (no_time_limit ? "time limit" : "evaluation cap") +
             " holds on every solve (give a positive value at most it, or leave it out)";
    }
    // Settings this algorithm does not read would be silently ignored: only their default is
    // accepted (what meta.json records).
    const char* name = variant_name();
    if (algorithm_ != nlopt::LD_LBFGS && s.vector_storage != 0) {
      return std::string("NLopt option 'vector_storage' applies to nlopt:lbfgs only: ") + name +
             " does not read it";
    }
    if (!derivative_free_ && s.initial_step != 0.0) {
      return std::string("NLopt option 'initial_step' applies to nlopt:cobyla only: ") + name +
             " does not read it";
    }
    return {};
  }

  // maxtime at most the time limit; maxeval at most the evaluation cap kinbench derives
  // (SolveOptions::max_evaluations, or 10 × max_iterations; COBYLA's depends on the size and is
  // held in solve()).
  std::string check_limits(const BackendOptions& options,
                           const SolveOptions& limits) const override {
    std::vector<OptionBound> bounds = {time_bound("maxtime", limits)};
    if (limits.max_evaluations > 0) {
      bounds.push_back({"maxeval", static_cast<double>(limits.max_evaluations),
                        "kinbench's evaluation cap, " + std::to_string(limits.max_evaluations)});
    } else if (!derivative_free_) {
      const std::int64_t cap = evaluation_cap(limits, 0);
      bounds.push_back({"maxeval", static_cast<double>(cap),
                        "kinbench's evaluation cap, " + std::to_string(cap) +
                            " (10 × the iteration cap: kinbench solve --max-iterations, a "
                            "suite's max_iterations)"});
    }
    return check_bounds("NLopt", options, bounds);
  }

  BackendOptions effective_options(const SolveOptions& options) const override {
    NloptSettings s = settings_of(options);
    BackendOptions native = options.backend_options;
    (void)option_table().apply(&native, &s);
    s.maxtime = bounded_time(s.maxtime, options);
    BackendOptions out;
    // The cap solve() derives, where it does not depend on the size (COBYLA's does: left out).
    if (!derivative_free_ || options.max_evaluations > 0) {
      const std::int64_t cap = evaluation_cap(options, 0);
      s.maxeval = static_cast<int>(s.maxeval > 0 ? std::min<std::int64_t>(s.maxeval, cap) : cap);
      out = option_table().values(s);
    } else {
      out = option_table().values(s);
      if (s.maxeval <= 0) out.erase("maxeval");
    }
    return out;
  }

  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    if (auto why = unsupported_reason(problem.traits()); !why.empty()) return skipped(why);
    NloptSettings settings = settings_of(options);
    BackendOptions native = options.backend_options;
    if (auto why = option_table().apply(&native, &settings); !why.empty()) {
      return invalid_options(why);
    }
    const char* name = variant_name();
    if (auto why =
            decline_by_size(name, *size_model(problem.traits()), problem, options.time_limit_s);
        !why.empty()) {
      return skipped(why);
    }
    SolveResult result;
    const int n = problem.num_parameters(), m = problem.num_equalities();
    bool evaluations_clamped = false;
    Callback cb{&problem, std::vector<double>(problem.num_residuals())};
    nlopt::opt opt(algorithm_, n);
    try {
      Stopwatch setup;
      result.x = starting_point(problem, options);
      cb.trace = options.trace;
      opt.set_min_objective(options.trace ? traced_objective : objective, &cb);
      if (m > 0) {
        opt.add_equality_mconstraint(equality_constraints, &cb,
                                     std::vector<double>(m, settings.constraint_tol));
      }
      if (problem.has_bounds()) {
        opt.set_lower_bounds(problem.lower_bounds());
        opt.set_upper_bounds(problem.upper_bounds());
      }
      opt.set_ftol_rel(settings.ftol_rel);
      opt.set_ftol_abs(settings.ftol_abs);
      opt.set_xtol_rel(settings.xtol_rel);
      opt.set_xtol_abs(settings.xtol_abs);
      // kinbench's bounds hold whatever the native options say (docs/backend-options.md,
      // "Bounds"): the time limit, and the evaluation cap it derives.
      opt.set_maxtime(bounded_time(settings.maxtime, options));
      const std::int64_t cap = evaluation_cap(options, n);
      const std::int64_t max_evaluations =
          settings.maxeval > 0 ? std::min<std::int64_t>(settings.maxeval, cap) : cap;
      evaluations_clamped = settings.maxeval > cap;
      opt.set_maxeval(static_cast<int>(max_evaluations));
      if (settings.vector_storage > 0) {
        opt.set_vector_storage(static_cast<unsigned>(
            std::min<std::int64_t>(settings.vector_storage, storage_cap(n, max_evaluations))));
      }
      if (derivative_free_) {
        // NLopt's default first step for a parameter starting at 0 stalls COBYLA (measured on
        // both Choo cases: 800000 evaluations, F0 2.6% high). Formulations keep parameters of
        // order one, so a tenth of the parameter's size, at least 0.1, is a sensible first step.
        const double relative = settings.initial_step > 0.0 ? settings.initial_step : 0.1;
        std::vector<double> step(n);
        for (int i = 0; i < n; ++i) step[i] = relative * std::max(1.0, std::abs(result.x[i]));
        opt.set_initial_step(step);
      }
      result.setup_time_s = setup.seconds();

      if (options.trace != nullptr) options.trace->begin();
      Stopwatch timer;
      double f = 0.0;
      try {
        opt.optimize(result.x, f);
      } catch (const std::exception&) {
        // The C++ wrapper throws for every negative result (roundoff_limited, forced_stop,
        // invalid_argument, bad_alloc, runtime_error); the code is in last_optimize_result().
      }
      result.solve_time_s = timer.seconds();
      map_result(opt.last_optimize_result(), cb, &result);
      if (evaluations_clamped && result.status == Status::kMaxIterations) {
        result.reason += " (kinbench's cap of " + std::to_string(cap) + " evaluations for " +
                         std::to_string(n) +
                         " parameters, below maxeval = " + std::to_string(settings.maxeval) + ")";
      }
    } catch (const std::exception& e) {
      record_exception(e, &result);
      result.x.clear();
    }
    result.evaluations = cb.evaluations;
    result.jacobian_evaluations = cb.gradient_evaluations;
    // NLopt has no notion of an iteration: report its evaluation count.
    result.iterations = opt.get_numevals();
    if (!result.x.empty()) result.objective = problem.cost(result.x.data());
    return result;
  }

 private:
  const char* variant_name() const {
    return algorithm_ == nlopt::LD_LBFGS ? "nlopt:lbfgs"
           : derivative_free_            ? "nlopt:cobyla"
                                         : "nlopt";
  }
  // NLopt's maxtime within kinbench's time limit (0, NLopt's "none", is the limit itself).
  static double bounded_time(double maxtime, const SolveOptions& options) {
    return maxtime > 0.0 ? std::min(maxtime, options.time_limit_s) : options.time_limit_s;
  }
  // kinbench's evaluation cap on `n` parameters: SolveOptions::max_evaluations, or derived from
  // the iteration cap (a derivative-free method needs O(n) evaluations for what one gradient
  // gives). Within NLopt's int.
  std::int64_t evaluation_cap(const SolveOptions& options, int n) const {
    const std::int64_t cap = options.max_evaluations > 0 ? options.max_evaluations
                             : derivative_free_ ? std::int64_t{options.max_iterations} * 5 * (n + 1)
                                                : std::int64_t{options.max_iterations} * 10;
    return std::min<std::int64_t>(cap, std::numeric_limits<int>::max());
  }

  static void map_result(nlopt::result code, const Callback& cb, SolveResult* result) {
    if (cb.exception) {
      try {
        std::rethrow_exception(cb.exception);
      } catch (const std::exception& e) {
        record_exception(e, result);
        result->x.clear();  // no answer, and the model would throw again at it
        return;
      }
    }
    result->raw_status = nlopt_result_to_string(static_cast<nlopt_result>(code));
    switch (code) {
      case nlopt::SUCCESS:
      case nlopt::STOPVAL_REACHED:
      case nlopt::FTOL_REACHED:
      case nlopt::XTOL_REACHED:
        result->status = Status::kOk;
        return;
      case nlopt::MAXEVAL_REACHED:
        result->status = Status::kMaxIterations;
        result->reason = "NLopt reached the evaluation limit";
        return;
      case nlopt::MAXTIME_REACHED:
        result->status = Status::kTimeout;
        result->reason = "NLopt reached the time limit";
        return;
      case nlopt::ROUNDOFF_LIMITED:
        result->status = Status::kFailed;
        result->reason = "NLopt halted: roundoff errors limited progress";
        return;
      case nlopt::FORCED_STOP:
        result->status = Status::kFailed;
        result->reason = cb.non_finite ? "the model returned a non-finite value (NaN or Inf)"
                         : cb.evaluation_failed ? "the model could not be evaluated"
                                                : "NLopt was stopped";
        return;
      case nlopt::INVALID_ARGS:
      case nlopt::OUT_OF_MEMORY:
        result->status = Status::kError;
        result->reason = "NLopt rejected the problem (" + result->raw_status + ")";
        return;
      default:
        result->status = Status::kFailed;
        result->reason = "NLopt failed (" + result->raw_status + ")";
        return;
    }
  }

  nlopt::algorithm algorithm_ = nlopt::LD_SLSQP;
  bool supports_equalities_ = true;
  bool derivative_free_ = false;
};

}  // namespace

std::unique_ptr<Solver> make_nlopt_solver(std::string_view algorithm) {
  return std::make_unique<NloptSolver>(algorithm);
}

// The version of the NLopt library loaded (nlopt_version), not of its headers.
std::vector<LibraryVersion> nlopt_libraries() {
  int major = 0, minor = 0, bugfix = 0;
  nlopt_version(&major, &minor, &bugfix);
  return {{"nlopt",
           std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(bugfix)}};
}

}  // namespace kinbench
