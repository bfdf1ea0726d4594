// Backends `gsl` and `gsl:dogleg`: the GNU Scientific Library's nonlinear least squares
// (gsl_multifit_nlinear, its trust-region method) with the Levenberg–Marquardt or Powell's
// dogleg subproblem, on the model's own Jacobian (AnyProblem::evaluate). Unconstrained,
// unbounded formulations with at least as many residuals as parameters (GSL refuses fewer).
//
// What wrapping a C library takes, each met here (docs/adding-a-backend.md, "Failure modes"):
//  * GSL's default error handler calls abort(): it is switched off around each solve and the
//    previous handler restored; errors are then return codes, kept in raw_status.
//  * An exception must not unwind through GSL's C frames: the callbacks catch everything and
//    return GSL_EBADFUNC; the exception is reported as status error after the solve.
//  * GSL has no clock: kinbench drives gsl_multifit_nlinear_iterate itself and checks the time
//    limit and the iteration cap between iterations.
//  * GSL 2.7 ignores ftol (multifit_nlinear/convergence.c: "(void)ftol"): only its step (xtol)
//    and gradient (gtol) tests stop it, so function_tolerance has no GSL equivalent here.
//  * From a start that is already optimal no step reduces the cost, and iterate says
//    GSL_ENOPROG ("no progress"). Mapped to `failed`, 6 of 40 noise-free arcs failed in a first
//    version, and so did kinbench check-backend's optimal-start check. GSL's gradient test does
//    not hold there either (its gtol is absolute in ‖Jᵀr‖ and the residuals are at rounding,
//    1e-10), and it ignores ftol, the test that would say so. So GSL_ENOPROG is the claim
//    "converged: nothing reduces the cost", and kinbench's verdict decides whether the answer
//    is the reference (an ENOPROG away from it is then wrong_solution, with its reason).
#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_version.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <string>
#include <vector>

#include "core/timer.h"
#include "solvers/option_table.h"
#include "solvers/registry.h"

namespace kinbench {
namespace {

// Its Jacobian is one dense matrix: beyond this many entries (32 MB) the backend declines.
constexpr double kMaxJacobianEntries = 4e6;
// Seconds per m·n² of the first iteration (the dense Jacobian's QR, redone for each trial
// step), measured with `kinbench solve --max-iterations 1` on rigid_correction `reduced`:
// 0.55 s at 200 markers (1.25e-9 per m·n²), 10.4 s at 450 (2.1e-9); TinySolver took 0.15 and
// 0.89 s on the same instances.
constexpr double kSecondsPerUnit = 2.1e-9;
// solver=svd's iteration against QR's (below).
constexpr double kSvdFactor = 2.0;

enum class Trs { kLm, kLmAccel, kDogleg, kDoubleDogleg, kSubspace2D };
enum class Scale { kMore, kLevenberg, kMarquardt };
enum class LinearSolver { kQr, kCholesky, kModifiedCholesky, kSvd };

template <class E, size_t N>
bool parse_name(const char* const (&names)[N], const std::string& text, E* value) {
  for (size_t i = 0; i < N; ++i) {
    if (text == names[i]) {
      *value = static_cast<E>(i);
      return true;
    }
  }
  return false;
}

constexpr const char* kTrsNames[] = {"lm", "lmaccel", "dogleg", "ddogleg", "subspace2D"};
constexpr const char* kScaleNames[] = {"more", "levenberg", "marquardt"};
constexpr const char* kSolverNames[] = {"qr", "cholesky", "mcholesky", "svd"};

bool parse_trs(std::string t, Trs* v) { return parse_name(kTrsNames, t, v); }
const char* show_trs(Trs v) { return kTrsNames[static_cast<int>(v)]; }
bool parse_scale(std::string t, Scale* v) { return parse_name(kScaleNames, t, v); }
const char* show_scale(Scale v) { return kScaleNames[static_cast<int>(v)]; }
bool parse_solver(std::string t, LinearSolver* v) { return parse_name(kSolverNames, t, v); }
const char* show_solver(LinearSolver v) { return kSolverNames[static_cast<int>(v)]; }

// What a solve is configured with: kinbench's mapping of SolveOptions, then the native options
// (docs/backend-options.md), each a field of gsl_multifit_nlinear_parameters or a test
// tolerance of gsl_multifit_nlinear_test.
struct GslSettings {
  Trs trs = Trs::kLm;
  Scale scale = Scale::kMore;                               // GSL's default
  LinearSolver solver = LinearSolver::kQr;                  // GSL's default
  double factor_up = 3.0, factor_down = 2.0, avmax = 0.75;  // GSL's defaults
  double xtol = 0.0, gtol = 0.0;
  int max_iterations = 0;
};

GslSettings gsl_settings(bool dogleg, const SolveOptions& options) {
  GslSettings s;
  s.trs = dogleg ? Trs::kDogleg : Trs::kLm;
  s.xtol = options.parameter_tolerance;
  s.gtol = options.gradient_tolerance;
  s.max_iterations = options.max_iterations;
  return s;
}

const OptionTable<GslSettings>& option_table() {
  static const OptionTable<GslSettings> table = [] {
    OptionTable<GslSettings> t("GSL");
    constexpr double kBig = std::numeric_limits<double>::max();
    t.choice("trs", &GslSettings::trs, parse_trs, show_trs);
    t.choice("scale", &GslSettings::scale, parse_scale, show_scale);
    t.choice("solver", &GslSettings::solver, parse_solver, show_solver);
    t.real("factor_up", &GslSettings::factor_up, 1.0, kBig);
    t.real("factor_down", &GslSettings::factor_down, 1.0, kBig);
    t.real("avmax", &GslSettings::avmax, 0.0, kBig);
    t.real("xtol", &GslSettings::xtol, 0.0, kBig);
    t.real("gtol", &GslSettings::gtol, 0.0, kBig);
    t.integer("max_iterations", &GslSettings::max_iterations, 0);
    return t;
  }();
  return table;
}

gsl_multifit_nlinear_parameters native_parameters(const GslSettings& s) {
  gsl_multifit_nlinear_parameters p = gsl_multifit_nlinear_default_parameters();
  const gsl_multifit_nlinear_trs* trs[] = {
      gsl_multifit_nlinear_trs_lm, gsl_multifit_nlinear_trs_lmaccel,
      gsl_multifit_nlinear_trs_dogleg, gsl_multifit_nlinear_trs_ddogleg,
      gsl_multifit_nlinear_trs_subspace2D};
  const gsl_multifit_nlinear_scale* scale[] = {gsl_multifit_nlinear_scale_more,
                                               gsl_multifit_nlinear_scale_levenberg,
                                               gsl_multifit_nlinear_scale_marquardt};
  const gsl_multifit_nlinear_solver* solver[] = {
      gsl_multifit_nlinear_solver_qr, gsl_multifit_nlinear_solver_cholesky,
      gsl_multifit_nlinear_solver_mcholesky, gsl_multifit_nlinear_solver_svd};
  p.trs = trs[static_cast<int>(s.trs)];
  p.scale = scale[static_cast<int>(s.scale)];
  p.solver = solver[static_cast<int>(s.solver)];
  p.factor_up = s.factor_up;
  p.factor_down = s.factor_down;
  p.avmax = s.avmax;
  return p;
}

// The callbacks' shared state: the problem, and what went wrong inside a callback (an
// exception is caught there, never unwound through GSL).
struct Callback {
  const AnyProblem* problem;
  std::exception_ptr exception;
  bool failed = false;  // the model could not be evaluated or was not finite
  // After the start: a trial point where the model fails is a step to reject, not the end.
  bool started = false;
};

bool all_finite(const double* v, size_t n) {
  return std::all_of(v, v + n, [](double d) { return std::isfinite(d); });
}

int residuals(const gsl_vector* x, void* data, gsl_vector* f) {
  auto* cb = static_cast<Callback*>(data);
  try {
    // gsl_vector may be strided; the models take contiguous arrays.
    std::vector<double> xs(x->size), fs(f->size);
    for (size_t i = 0; i < x->size; ++i) xs[i] = gsl_vector_get(x, i);
    if (!cb->problem->evaluate(xs.data(), fs.data(), nullptr) || !all_finite(fs.data(), f->size)) {
      if (!cb->started) {
        cb->failed = true;
        return GSL_EBADFUNC;
      }
      // GSL's trust_iterate returns a trial point's callback status as its own, ending the
      // solve where Ceres and TinySolver reject the step. A huge finite residual (‖f‖² =
      // 1e300) makes GSL reject it and shrink its trust region (NaN would not shrink it).
      const double huge = 1e150 / std::sqrt(static_cast<double>(f->size));
      for (size_t i = 0; i < f->size; ++i) gsl_vector_set(f, i, huge);
      return GSL_SUCCESS;
    }
    for (size_t i = 0; i < f->size; ++i) gsl_vector_set(f, i, fs[i]);
    return GSL_SUCCESS;
  } catch (...) {
    cb->exception = std::current_exception();
    return GSL_EBADFUNC;
  }
}

int jacobian(const gsl_vector* x, void* data, gsl_matrix* jac) {
  auto* cb = static_cast<Callback*>(data);
  try {
    const size_t m = jac->size1, n = jac->size2;
    std::vector<double> xs(n), fs(m), js(m * n);
    for (size_t i = 0; i < n; ++i) xs[i] = gsl_vector_get(x, i);
    if (!cb->problem->evaluate(xs.data(), fs.data(), js.data()) || !all_finite(js.data(), m * n)) {
      cb->failed = true;
      return GSL_EBADFUNC;
    }
    for (size_t i = 0; i < m; ++i) std::memcpy(gsl_matrix_ptr(jac, i, 0), &js[i * n], n * 8);
    return GSL_SUCCESS;
  } catch (...) {
    cb->exception = std::current_exception();
    return GSL_EBADFUNC;
  }
}

// GSL's error handler, switched off for one solve (its default aborts the process) and the
// caller's restored after it. The handler is process-global: two GSL solves on two threads at
// once would race (kinbench solves on one thread per process; its workers are forked).
class ErrorHandlerOff {
 public:
  ErrorHandlerOff() : previous_(gsl_set_error_handler_off()) {}
  ~ErrorHandlerOff() { gsl_set_error_handler(previous_); }
  ErrorHandlerOff(const ErrorHandlerOff&) = delete;
  ErrorHandlerOff& operator=(const ErrorHandlerOff&) = delete;

 private:
  gsl_error_handler_t* previous_;
};

// A traced solve's record of the workspace's current point (core/trace.h) after kinbench's
// loop made `iteration` iterations: GSL's own counts, ‖g‖∞ of its gradient g = Jᵀf and, after
// an iteration, ‖dx‖₂ of its step.
void record_iterate(Trace* trace, const gsl_multifit_nlinear_fdf& fdf,
                    const gsl_multifit_nlinear_workspace& w, int iteration) {
  double gradient = 0.0;
  for (size_t i = 0; i < w.g->size; ++i) {
    gradient = std::max(gradient, std::abs(gsl_vector_get(w.g, i)));
  }
  double step = std::numeric_limits<double>::quiet_NaN();
  if (iteration > 0) {
    step = 0.0;
    for (size_t i = 0; i < w.dx->size; ++i) {
      step += gsl_vector_get(w.dx, i) * gsl_vector_get(w.dx, i);
    }
    step = std::sqrt(step);
  }
  const gsl_vector* x = w.x;  // the workspace's own vector (gsl_vector_alloc): stride 1
  trace->record({.iteration = iteration,
                 .evaluations = static_cast<int>(fdf.nevalf + fdf.nevaldf),
                 .jacobian_evaluations = static_cast<int>(fdf.nevaldf),
                 .gradient_norm = gradient,
                 .step_norm = step},
                x->data, x->size);
}

class GslBackend final : public Solver {
 public:
  explicit GslBackend(bool dogleg) : dogleg_(dogleg) {}

  std::string unsupported_reason(const FormulationTraits& traits) const override {
    if (traits.has_equalities) return "GSL has no constraints; use an unconstrained formulation";
    if (traits.has_bounds) return "GSL's nonlinear least squares has no bounds";
    if (traits.num_residuals > 0 && traits.num_residuals < traits.num_parameters) {
      return "GSL needs at least as many residuals as parameters (" +
             std::to_string(traits.num_residuals) + " < " + std::to_string(traits.num_parameters) +
             ")";
    }
    return {};
  }

  std::optional<SizeModel> size_model(const FormulationTraits&) const override {
    return SizeModel{SizeModel::Work::kJacobianQr, kSecondsPerUnit};
  }

  std::string check_options(BackendOptions* options) const override {
    GslSettings s = gsl_settings(dogleg_, SolveOptions{});
    return option_table().apply(options, &s);
  }

  // GSL has no clock (kinbench's is checked between iterations); its iteration cap
  // (kinbench's loop) is kinbench's at most.
  std::string check_limits(const BackendOptions& options,
                           const SolveOptions& limits) const override {
    return check_bounds("GSL", options, {iteration_bound("max_iterations", limits)});
  }

  BackendOptions effective_options(const SolveOptions& options) const override {
    return option_table().values(settings_of(options, nullptr));
  }

  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    if (auto why = unsupported_reason(problem.traits()); !why.empty()) return skipped(why);
    std::string bad;
    const GslSettings settings = settings_of(options, &bad);
    if (!bad.empty()) return invalid_options(bad);
    const char* name = dogleg_ ? "gsl:dogleg" : "gsl";
    // The model is measured with QR; `solver=svd` takes longer per iteration (measured 1.9× on
    // rigid_correction `reduced`, 906 parameters, 40 s against 21 s for one iteration).
    SizeModel model = *size_model(problem.traits());
    if (settings.solver == LinearSolver::kSvd) model.seconds_per_unit *= kSvdFactor;
    if (auto why = decline_dense(name, model, problem, options.time_limit_s, kMaxJacobianEntries);
        !why.empty()) {
      return skipped(why);
    }
    SolveResult result;
    try {
      run(problem, options, settings, &result);
    } catch (const std::exception& e) {
      record_exception(e, &result);
      result.x.clear();  // no answer from a solve that threw
    }
    return result;
  }

 private:
  // kinbench's settings, the native options over them, the iteration cap held (`why`: a bad
  // option, when asked).
  GslSettings settings_of(const SolveOptions& options, std::string* why) const {
    GslSettings s = gsl_settings(dogleg_, options);
    BackendOptions native = options.backend_options;
    std::string bad = option_table().apply(&native, &s);
    if (why != nullptr) *why = std::move(bad);
    s.max_iterations = std::min(s.max_iterations, options.max_iterations);
    return s;
  }

  static void run(const AnyProblem& problem, const SolveOptions& options,
                  const GslSettings& settings, SolveResult* result) {
    Stopwatch setup;
    const std::vector<double> start = starting_point(problem, options);  // throws on a bad size
    const size_t n = problem.num_parameters(), m = problem.num_residuals();
    const ErrorHandlerOff handler_off;
    Callback cb{&problem, nullptr, false};
    gsl_multifit_nlinear_fdf fdf{};
    fdf.f = residuals;
    fdf.df = jacobian;
    fdf.fvv = nullptr;
    fdf.n = m;
    fdf.p = n;
    fdf.params = &cb;
    const gsl_multifit_nlinear_parameters parameters = native_parameters(settings);
    std::unique_ptr<gsl_multifit_nlinear_workspace, void (*)(gsl_multifit_nlinear_workspace*)> w(
        gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &parameters, m, n),
        gsl_multifit_nlinear_free);
    if (!w) throw std::bad_alloc();
    gsl_vector_const_view x0 = gsl_vector_const_view_array(start.data(), n);
    result->setup_time_s = setup.seconds();

    // The start's r and J (gsl_multifit_nlinear_init) are part of the solve, as in every backend.
    if (options.trace != nullptr) options.trace->begin();
    Stopwatch timer;
    int code = gsl_multifit_nlinear_init(&x0.vector, &fdf, w.get());
    cb.started = true;
    if (options.trace != nullptr && code == GSL_SUCCESS) {
      record_iterate(options.trace, fdf, *w, 0);
    }
    bool converged = false, out_of_time = false;
    int info = 0;
    while (code == GSL_SUCCESS && result->iterations < settings.max_iterations) {
      code = gsl_multifit_nlinear_iterate(w.get());
      if (code == GSL_ENOPROG) {
        converged = true;  // no step reduces the cost (above): the verdict judges the answer
        info = 0;
        break;
      }
      if (code != GSL_SUCCESS) break;
      ++result->iterations;
      if (options.trace != nullptr) record_iterate(options.trace, fdf, *w, result->iterations);
      if (gsl_multifit_nlinear_test(settings.xtol, settings.gtol, 0.0, &info, w.get()) ==
          GSL_SUCCESS) {
        converged = true;
        break;
      }
      if (timer.seconds() >= options.time_limit_s) {
        out_of_time = true;
        break;
      }
    }
    result->solve_time_s = timer.seconds();
    // GSL asks for r and J in separate calls; the Jacobian callback computes r again with J
    // (AnyProblem::evaluate), so each counts as an evaluation too (core/solver.h). With
    // trs=lmaccel GSL's finite-difference second directional derivative evaluates r more
    // often than nevalf says.
    result->evaluations = static_cast<int>(fdf.nevalf + fdf.nevaldf);
    result->jacobian_evaluations = static_cast<int>(fdf.nevaldf);
    if (cb.exception) std::rethrow_exception(cb.exception);  // -> record_exception: error
    const gsl_vector* x = gsl_multifit_nlinear_position(w.get());
    result->x.resize(n);
    for (size_t i = 0; i < n; ++i) result->x[i] = gsl_vector_get(x, i);
    result->objective = problem.cost(result->x.data());

    if (code == GSL_ENOPROG) {
      result->raw_status = "GSL_ENOPROG: no step reduces the cost";
    } else if (converged) {
      result->raw_status =
          info == 1 ? "GSL_SUCCESS: small step (xtol)" : "GSL_SUCCESS: small gradient (gtol)";
    } else if (code == GSL_SUCCESS) {
      result->raw_status = "GSL_CONTINUE: neither test met";
    } else {
      result->raw_status = "GSL error " + std::to_string(code) + ": " + gsl_strerror(code);
    }
    if (cb.failed) {
      result->status = Status::kFailed;
      result->reason = "the model could not be evaluated, or was not finite";
    } else if (converged) {
      result->status = Status::kOk;
    } else if (code != GSL_SUCCESS) {
      result->status = Status::kFailed;
      result->reason = std::string("GSL failed: ") + gsl_strerror(code);
    } else if (out_of_time) {
      result->status = Status::kTimeout;
      result->reason = "GSL reached the time limit";
    } else {
      result->status = Status::kMaxIterations;
      result->reason = "GSL reached the iteration limit";
    }
  }

  bool dogleg_;
};

}  // namespace

std::unique_ptr<Solver> make_gsl_solver(bool dogleg) {
  return std::make_unique<GslBackend>(dogleg);
}

std::vector<LibraryVersion> gsl_libraries() { return {{"gsl", GSL_VERSION}}; }

}  // namespace kinbench
