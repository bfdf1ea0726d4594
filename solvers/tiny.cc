// Backend `tiny`: Ceres' TinySolver, a small dense Levenberg–Marquardt that is header-only and
// allocates nothing per iteration, on the model's own Jacobian (AnyProblem::evaluate, the same
// Jets as every other backend). Unconstrained, unbounded formulations only; declines
// Jacobians beyond 4e6 entries.
//
// This file and its line in solvers/registry.cc are the whole backend: the worked example of
// docs/adding-a-backend.md.
#include <ceres/tiny_solver.h>
#include <ceres/version.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <exception>
#include <limits>
#include <type_traits>
#include <vector>

#include "core/timer.h"
#include "solvers/option_table.h"
#include "solvers/registry.h"

namespace kinbench {
namespace {

// TinySolver's function concept: sizes, and residuals with a column-major Jacobian.
struct TinyFunction {
  using Scalar = double;
  enum { NUM_RESIDUALS = Eigen::Dynamic, NUM_PARAMETERS = Eigen::Dynamic };

  const AnyProblem* problem;
  mutable std::vector<double> row_major;  // AnyProblem's Jacobian layout
  mutable int evaluations = 0;            // calls: each computes r(x)
  mutable int jacobian_evaluations = 0;   // of those, with the Jacobian (TinySolver asked)

  int NumResiduals() const { return problem->num_residuals(); }
  int NumParameters() const { return problem->num_parameters(); }
  bool operator()(const double* x, double* residuals, double* jacobian) const {
    ++evaluations;
    if (jacobian == nullptr) return problem->evaluate(x, residuals, nullptr);
    ++jacobian_evaluations;
    const int m = NumResiduals(), n = NumParameters();
    row_major.resize(static_cast<size_t>(m) * n);
    if (!problem->evaluate(x, residuals, row_major.data())) return false;
    Eigen::Map<Eigen::MatrixXd>(jacobian, m, n) =
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            row_major.data(), m, n);
    return true;
  }
};

// A traced solve's function (core/trace.h): TinySolver has no callback, so each evaluation
// is recorded, rejected trial points included. Its iteration is the trial points evaluated so
// far (one per iteration that got as far as its step), its step ‖x − x_current‖₂ at a trial
// point (TinySolver's own ‖dx‖₂), NaN at a Jacobian evaluation (an accepted point or a
// chunk's start); TinySolver's gradient is computed after the evaluation, so none.
struct TracedTinyFunction : TinyFunction {
  Trace* trace = nullptr;
  const Eigen::VectorXd* current = nullptr;  // the solve's x: the accepted point
  mutable int trials = 0;

  bool operator()(const double* x, double* residuals, double* jacobian) const {
    const bool ok = TinyFunction::operator()(x, residuals, jacobian);
    if (!ok) return false;
    const int n = NumParameters();
    double step = std::numeric_limits<double>::quiet_NaN();
    if (jacobian == nullptr) {
      ++trials;
      step = (Eigen::Map<const Eigen::VectorXd>(x, n) - *current).norm();
    }
    trace->record({.iteration = trials,
                   .evaluations = evaluations,
                   .jacobian_evaluations = jacobian_evaluations,
                   .step_norm = step},
                  x, static_cast<std::size_t>(n));
    return true;
  }
};

using Tiny = ceres::TinySolver<TinyFunction>;

// `settings` as the Options of TinySolver<Function> (each instantiation has its own type of the
// same fields; the size check catches a field a newer Ceres adds).
template <class Function>
typename ceres::TinySolver<Function>::Options options_for_function(const Tiny::Options& settings) {
  using Options = typename ceres::TinySolver<Function>::Options;
  static_assert(sizeof(Options) == sizeof(Tiny::Options));
  if constexpr (std::is_same_v<Options, Tiny::Options>) {
    return settings;
  } else {
    Options o;
    o.max_num_iterations = settings.max_num_iterations;
    o.gradient_tolerance = settings.gradient_tolerance;
    o.parameter_tolerance = settings.parameter_tolerance;
    o.function_tolerance = settings.function_tolerance;
    o.cost_threshold = settings.cost_threshold;
    o.initial_trust_region_radius = settings.initial_trust_region_radius;
    return o;
  }
}

const char* status_name(Tiny::Status s) {
  switch (s) {
    case Tiny::GRADIENT_TOO_SMALL:
      return "GRADIENT_TOO_SMALL";
    case Tiny::RELATIVE_STEP_SIZE_TOO_SMALL:
      return "RELATIVE_STEP_SIZE_TOO_SMALL";
    case Tiny::COST_TOO_SMALL:
      return "COST_TOO_SMALL";
    case Tiny::HIT_MAX_ITERATIONS:
      return "HIT_MAX_ITERATIONS";
    case Tiny::COST_CHANGE_TOO_SMALL:
      return "COST_CHANGE_TOO_SMALL";
  }
  return "unknown";
}

// Its Jacobian is one dense matrix: beyond this many entries (32 MB) the backend declines.
constexpr double kMaxJacobianEntries = 4e6;

// Seconds per m·n² of the first iteration (JᵀJ of the dense Jacobian and its solve), measured
// with kinbench_size_model (docs/benchmarking.md, "Size models").
constexpr double kSecondsPerUnit = 1e-10;

// TinySolver's Options from SolveOptions; max_num_iterations is the whole solve's cap (the
// chunks below share it).
Tiny::Options tiny_options(const SolveOptions& options) {
  Tiny::Options o;
  o.gradient_tolerance = options.gradient_tolerance;
  o.parameter_tolerance = options.parameter_tolerance;
  o.function_tolerance = options.function_tolerance;
  o.max_num_iterations = options.max_iterations;
  return o;
}

// Every field of TinySolver::Options (docs/backend-options.md).
const OptionTable<Tiny::Options>& option_table() {
  static const OptionTable<Tiny::Options> table = [] {
    OptionTable<Tiny::Options> t("TinySolver");
    constexpr double kBig = std::numeric_limits<double>::max();
    t.integer("max_num_iterations", &Tiny::Options::max_num_iterations, 0);
    t.real("gradient_tolerance", &Tiny::Options::gradient_tolerance, 0.0, kBig);
    t.real("parameter_tolerance", &Tiny::Options::parameter_tolerance, 0.0, kBig);
    t.real("function_tolerance", &Tiny::Options::function_tolerance, 0.0, kBig);
    t.real("cost_threshold", &Tiny::Options::cost_threshold, 0.0, kBig);
    t.real("initial_trust_region_radius", &Tiny::Options::initial_trust_region_radius, 1e-300,
           kBig);
    return t;
  }();
  return table;
}

class TinyBackend final : public Solver {
 public:
  std::string unsupported_reason(const FormulationTraits& traits) const override {
    if (traits.has_equalities)
      return "TinySolver has no constraints; use an unconstrained formulation";
    if (traits.has_bounds) return "TinySolver has no bounds";
    return {};
  }

  std::optional<SizeModel> size_model(const FormulationTraits&) const override {
    return SizeModel{SizeModel::Work::kJacobianQr, kSecondsPerUnit};
  }

  std::string check_options(BackendOptions* options) const override {
    Tiny::Options o = tiny_options(SolveOptions{});
    return option_table().apply(options, &o);
  }

  // TinySolver has no clock (kinbench's is checked between chunks); its iteration cap is
  // kinbench's at most.
  std::string check_limits(const BackendOptions& options,
                           const SolveOptions& limits) const override {
    return check_bounds("TinySolver", options, {iteration_bound("max_num_iterations", limits)});
  }

  BackendOptions effective_options(const SolveOptions& options) const override {
    return option_table().values(settings_of(options, nullptr));
  }

  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    if (auto why = unsupported_reason(problem.traits()); !why.empty()) return skipped(why);
    std::string bad;
    const Tiny::Options settings = settings_of(options, &bad);
    if (!bad.empty()) return invalid_options(bad);
    if (auto why = decline_dense("tiny", *size_model(problem.traits()), problem,
                                 options.time_limit_s, kMaxJacobianEntries);
        !why.empty()) {
      return skipped(why);
    }
    SolveResult result;
    TracedTinyFunction traced;
    traced.problem = &problem;
    traced.trace = options.trace;
    // The untraced solve runs on TinyFunction itself: no hook, no test of it per evaluation.
    TinyFunction& function = traced;
    try {
      if (options.trace != nullptr) {
        solve_with(problem, options, settings, &traced, &result);
      } else {
        solve_with(problem, options, settings, &function, &result);
      }
    } catch (const std::exception& e) {
      // From the model (TinySolver catches nothing) or an allocation: an `error` result, with
      // the evaluations made until then.
      record_exception(e, &result);
      result.x.clear();
    }
    result.evaluations = function.evaluations;
    result.jacobian_evaluations = function.jacobian_evaluations;
    return result;
  }

 private:
  // kinbench's settings, the native options over them, the iteration cap held (`why`: a bad
  // option, when asked).
  static Tiny::Options settings_of(const SolveOptions& options, std::string* why) {
    Tiny::Options o = tiny_options(options);
    BackendOptions native = options.backend_options;
    std::string bad = option_table().apply(&native, &o);
    if (why != nullptr) *why = std::move(bad);
    o.max_num_iterations = std::min(o.max_num_iterations, options.max_iterations);
    return o;
  }

  // The chunked solve on `Function` (TinyFunction, or TracedTinyFunction for a traced solve);
  // throws what the model throws.
  template <class Function>
  void solve_with(const AnyProblem& problem, const SolveOptions& options,
                  const Tiny::Options& settings, Function* function_ptr,
                  SolveResult* result_ptr) const {
    Function& function = *function_ptr;
    SolveResult& result = *result_ptr;
    Stopwatch setup;
    const std::vector<double> start = starting_point(problem, options);
    ceres::TinySolver<Function> solver;
    solver.options = options_for_function<Function>(settings);
    const int max_iterations = settings.max_num_iterations;
    Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(start.data(), start.size());
    result.setup_time_s = setup.seconds();
    // TinySolver has no clock: it runs in chunks of `chunk` iterations, the time limit checked
    // between them (each chunk restarts its trust region, and costs one more evaluation).
    // Where the size model says ten iterations would take a good part of the limit, chunks are
    // shorter (down to one iteration, the step the decline above is about).
    const double per_iteration_s =
        estimate_first_step_s(*size_model(problem.traits()), problem, 0.0);
    const int chunk =
        per_iteration_s > 0.0
            ? static_cast<int>(std::clamp(0.25 * options.time_limit_s / per_iteration_s, 1.0, 10.0))
            : 10;
    if constexpr (std::is_same_v<Function, TracedTinyFunction>) {
      function.current = &x;
      options.trace->begin();
    }
    Stopwatch timer;
    Tiny::Status last = Tiny::HIT_MAX_ITERATIONS;
    bool out_of_time = false;
    while (result.iterations < max_iterations) {
      solver.options.max_num_iterations = std::min(chunk, max_iterations - result.iterations);
      const auto& summary = solver.Solve(function, &x);
      result.iterations += summary.iterations;
      last = static_cast<Tiny::Status>(summary.status);
      if (last != Tiny::HIT_MAX_ITERATIONS || !x.allFinite()) break;
      if (timer.seconds() >= options.time_limit_s) {
        out_of_time = true;
        break;
      }
    }
    result.solve_time_s = timer.seconds();
    result.raw_status = status_name(last);
    result.x.assign(x.data(), x.data() + x.size());
    result.objective = problem.cost(result.x.data());
    if (!x.allFinite() || !std::isfinite(result.objective)) {
      // TinySolver does not check its evaluations: a non-finite end is a failure.
      result.status = Status::kFailed;
      result.reason = "TinySolver ended at a point where the model is not finite";
    } else if (last != Tiny::HIT_MAX_ITERATIONS) {
      result.status = Status::kOk;
    } else if (out_of_time) {
      result.status = Status::kTimeout;
      result.reason = "TinySolver reached the time limit";
    } else {
      result.status = Status::kMaxIterations;
      result.reason = "TinySolver reached the iteration limit";
    }
  }
};

}  // namespace

std::unique_ptr<Solver> make_tiny_solver() { return std::make_unique<TinyBackend>(); }

// TinySolver is a header of Ceres' on Eigen.
std::vector<LibraryVersion> tiny_libraries() {
  return {
      {"ceres", CERES_VERSION_STRING},
      {"eigen", std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                    "." + std::to_string(EIGEN_MINOR_VERSION)}};
}

}  // namespace kinbench
