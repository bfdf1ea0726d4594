// Backend `ceres` / `ceres:dogleg`: Ceres Solver's trust-region minimiser on cost functions of
// the model's own Jet evaluation (add_residual_blocks, solvers/ceres_bridge.h: one per declared
// residual block, or one on all parameters), the linear solver chosen by the structure
// (ceres_structure: dense QR for small or dense problems, a Schur complement or sparse Cholesky for
// large block-sparse ones), one thread; any Solver::Options field by name as a native option.
#include <ceres/ceres.h>
#include <ceres/version.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <exception>
#include <limits>
#include <optional>

#include "core/timer.h"
#include "solvers/ceres_bridge.h"
#include "solvers/ceres_settings.h"
#include "solvers/option_table.h"
#include "solvers/registry.h"

// SuiteSparse, for Ceres' sparse linear solvers (SPARSE_NORMAL_CHOLESKY, SPARSE_SCHUR): the
// version of the headers Ceres' own are beside.
#if !defined(CERES_NO_SUITESPARSE) && __has_include(<suitesparse/SuiteSparse_config.h>)
#include <suitesparse/SuiteSparse_config.h>
#define KINBENCH_SUITESPARSE_VERSION                                                               \
  std::to_string(SUITESPARSE_MAIN_VERSION) + "." + std::to_string(SUITESPARSE_SUB_VERSION) + "." + \
      std::to_string(SUITESPARSE_SUBSUB_VERSION)
#endif

namespace kinbench {
namespace {

using Options = ceres::Solver::Options;

// The Solver::Options fields a user may set by name (docs/backend-options.md): every numeric,
// boolean and enumerated field of the minimiser and the linear solvers. Left out: output and
// logging (kinbench keeps the solve silent), callbacks, orderings and dump files, which have
// no text form. Ranges are Ceres' own: Options::IsValid checks the whole set afterwards.
const OptionTable<Options>& option_table() {
  static const OptionTable<Options> table = [] {
    OptionTable<Options> t("Ceres");
    using O = Options;
    t.choice("minimizer_type", &O::minimizer_type, ceres::StringToMinimizerType,
             ceres::MinimizerTypeToString);
    t.choice("line_search_direction_type", &O::line_search_direction_type,
             ceres::StringToLineSearchDirectionType, ceres::LineSearchDirectionTypeToString);
    t.choice("line_search_type", &O::line_search_type, ceres::StringToLineSearchType,
             ceres::LineSearchTypeToString);
    t.choice("nonlinear_conjugate_gradient_type", &O::nonlinear_conjugate_gradient_type,
             ceres::StringToNonlinearConjugateGradientType,
             ceres::NonlinearConjugateGradientTypeToString);
    // Held at history_cap(20, n) in solve() (option_table.h).
    t.integer("max_lbfgs_rank", &O::max_lbfgs_rank);
    t.boolean("use_approximate_eigenvalue_bfgs_scaling",
              &O::use_approximate_eigenvalue_bfgs_scaling);
    t.choice("line_search_interpolation_type", &O::line_search_interpolation_type,
             ceres::StringToLineSearchInterpolationType,
             ceres::LineSearchInterpolationTypeToString);
    t.real("min_line_search_step_size", &O::min_line_search_step_size);
    t.real("line_search_sufficient_function_decrease",
           &O::line_search_sufficient_function_decrease);
    t.real("max_line_search_step_contraction", &O::max_line_search_step_contraction);
    t.real("min_line_search_step_contraction", &O::min_line_search_step_contraction);
    // The work inside one iteration: capped (option_table.h, inner_work_cap).
    t.integer("max_num_line_search_step_size_iterations",
              &O::max_num_line_search_step_size_iterations, 0, inner_work_cap(20),
              inner_work_why(20));
    t.integer("max_num_line_search_direction_restarts", &O::max_num_line_search_direction_restarts,
              0, inner_work_cap(5), inner_work_why(5));
    t.real("line_search_sufficient_curvature_decrease",
           &O::line_search_sufficient_curvature_decrease);
    t.real("max_line_search_step_expansion", &O::max_line_search_step_expansion);
    t.choice("trust_region_strategy_type", &O::trust_region_strategy_type,
             ceres::StringToTrustRegionStrategyType, ceres::TrustRegionStrategyTypeToString);
    t.choice("dogleg_type", &O::dogleg_type, ceres::StringToDoglegType, ceres::DoglegTypeToString);
    t.boolean("use_nonmonotonic_steps", &O::use_nonmonotonic_steps);
    t.integer("max_consecutive_nonmonotonic_steps", &O::max_consecutive_nonmonotonic_steps);
    t.integer("max_num_iterations", &O::max_num_iterations);
    t.real("max_solver_time_in_seconds", &O::max_solver_time_in_seconds);
    t.integer("num_threads", &O::num_threads, 1, 1,
              "one thread per solve: a worker is one process, and parallelism is kinbench run "
              "--jobs (the cores the harness grants)");
    t.real("initial_trust_region_radius", &O::initial_trust_region_radius);
    t.real("max_trust_region_radius", &O::max_trust_region_radius);
    t.real("min_trust_region_radius", &O::min_trust_region_radius);
    t.real("min_relative_decrease", &O::min_relative_decrease);
    t.real("min_lm_diagonal", &O::min_lm_diagonal);
    t.real("max_lm_diagonal", &O::max_lm_diagonal);
    t.integer("max_num_consecutive_invalid_steps", &O::max_num_consecutive_invalid_steps);
    t.real("function_tolerance", &O::function_tolerance);
    t.real("gradient_tolerance", &O::gradient_tolerance);
    t.real("parameter_tolerance", &O::parameter_tolerance);
    t.choice("linear_solver_type", &O::linear_solver_type, ceres::StringToLinearSolverType,
             ceres::LinearSolverTypeToString);
    t.choice("preconditioner_type", &O::preconditioner_type, ceres::StringToPreconditionerType,
             ceres::PreconditionerTypeToString);
    t.choice("visibility_clustering_type", &O::visibility_clustering_type,
             ceres::StringToVisibilityClusteringType, ceres::VisibilityClusteringTypeToString);
    t.choice("dense_linear_algebra_library_type", &O::dense_linear_algebra_library_type,
             ceres::StringToDenseLinearAlgebraLibraryType,
             ceres::DenseLinearAlgebraLibraryTypeToString);
    t.choice("sparse_linear_algebra_library_type", &O::sparse_linear_algebra_library_type,
             ceres::StringToSparseLinearAlgebraLibraryType,
             ceres::SparseLinearAlgebraLibraryTypeToString);
    t.boolean("use_explicit_schur_complement", &O::use_explicit_schur_complement);
    t.boolean("use_postordering", &O::use_postordering);
    t.boolean("dynamic_sparsity", &O::dynamic_sparsity);
    t.boolean("use_mixed_precision_solves", &O::use_mixed_precision_solves);
    t.integer("max_num_refinement_iterations", &O::max_num_refinement_iterations, 0,
              inner_work_cap(0), inner_work_why(0));
    t.boolean("use_inner_iterations", &O::use_inner_iterations);
    t.real("inner_iteration_tolerance", &O::inner_iteration_tolerance);
    t.integer("min_linear_solver_iterations", &O::min_linear_solver_iterations, 0,
              inner_work_cap(500), inner_work_why(500));
    t.integer("max_linear_solver_iterations", &O::max_linear_solver_iterations, 0,
              inner_work_cap(500), inner_work_why(500));
    t.real("eta", &O::eta);
    t.boolean("jacobi_scaling", &O::jacobi_scaling);
    t.boolean("check_gradients", &O::check_gradients);
    t.real("gradient_check_relative_precision", &O::gradient_check_relative_precision);
    t.real("gradient_check_numeric_derivative_relative_step_size",
           &O::gradient_check_numeric_derivative_relative_step_size);
    return t;
  }();
  return table;
}

// What Options::IsValid lets through and kinbench refuses (docs/backend-options.md): empty, or
// why not.
std::string refused(const Options& o) {
  if (o.check_gradients) {
    // Numeric differentiation of every residual block at every Jacobian evaluation: a cost
    // outside the size models, and a check whose report goes to the log kinbench keeps silent;
    // on rigid_correction it failed correct Jacobians ("Gradient Error detected!").
    return "Ceres option 'check_gradients' = 'true' is a debugging aid kinbench does not run: "
           "its cost is outside the time limit's size models and its report goes to a silenced "
           "log (the model's derivatives are tested by kinbench's own derivative checks)";
  }
  if (o.preconditioner_type == ceres::SUBSET) {
    // It needs residual_blocks_for_subset_preconditioner, which has no text form; with
    // ITERATIVE_SCHUR Options::IsValid lets it through and Ceres aborts the process (a glog
    // CHECK, "Unknown Preconditioner Type").
    return "Ceres option 'preconditioner_type' = 'SUBSET' needs "
           "residual_blocks_for_subset_preconditioner, which kinbench cannot set";
  }
  return {};
}

// kinbench's settings for `options`, its native options applied over them; empty `why` when
// they are valid together (Options::IsValid, refused()). kinbench's bounds hold whatever the
// options say (docs/backend-options.md, "Bounds"): the iteration cap and the time limit, and
// L-BFGS's history at history_cap for `n` parameters (0: unknown, not held).
Options solver_options(const SolveOptions& options, bool dogleg, std::string* why,
                       const CeresStructure* structure = nullptr, int n = 0) {
  Options o = ceres_backend_options(options, dogleg);
  if (structure != nullptr) o.linear_solver_type = structure->linear_solver;
  BackendOptions native = options.backend_options;
  *why = option_table().apply(&native, &o);
  if (why->empty() && !o.IsValid(why)) *why = "Ceres rejects the options: " + *why;
  if (why->empty()) *why = refused(o);
  o.max_num_iterations = std::min(o.max_num_iterations, options.max_iterations);
  o.max_solver_time_in_seconds = std::min(o.max_solver_time_in_seconds, options.time_limit_s);
  if (n > 0) o.max_lbfgs_rank = std::min(o.max_lbfgs_rank, history_cap(20, n));
  return o;
}

bool is_dense(ceres::LinearSolverType type) {
  return type == ceres::DENSE_QR || type == ceres::DENSE_NORMAL_CHOLESKY;
}

// Seconds per m·n² of the first iteration (residual and Jacobian at the start, one dense QR
// step), measured with kinbench_size_model (docs/benchmarking.md, "Size models").
constexpr double kSecondsPerUnit = 1.7e-10;
// Seconds per unit (nonzeros of the Jacobian and of the Hessian's blocks) of an iteration on a
// block-sparse formulation (ceres_structure's Schur solver): 3e-8 on rigid_correction `reduced`
// at 10⁵ markers (2.4 s for 7 iterations, 1e7 units); rounded up.
constexpr double kSparseSecondsPerUnit = 5e-8;
// A dense linear solver the options ask for where the structure chose a sparse one builds the
// whole m×n Jacobian, and line-search BFGS an n×n inverse Hessian: beyond this many entries
// (32 MB, as TinySolver and GSL) it declines.
constexpr double kMaxDenseJacobianEntries = 4e6;

// A traced solve's hook (core/trace.h): Ceres calls it after each iteration (and once for the
// start, iteration 0), with update_state_every_iteration set so that the parameter block `x`
// holds the current accepted point. Only the start and successful steps are recorded: after a
// rejected step the point is the one recorded before.
class TraceCallback final : public ceres::IterationCallback {
 public:
  TraceCallback(Trace* trace, const EvaluationCount* count, const double* x, std::size_t n)
      : trace_(trace), count_(count), x_(x), n_(n) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    if (summary.iteration == 0 || summary.step_is_successful) {
      trace_->record({.iteration = summary.iteration,
                      .evaluations = count_->evaluations,
                      .jacobian_evaluations = count_->jacobian_evaluations,
                      .gradient_norm = summary.gradient_max_norm,
                      .step_norm = summary.iteration == 0 ? std::numeric_limits<double>::quiet_NaN()
                                                          : summary.step_norm},
                     x_, n_);
    }
    return ceres::SOLVER_CONTINUE;
  }

 private:
  Trace* trace_;
  const EvaluationCount* count_;
  const double* x_;
  std::size_t n_;
};

class CeresSolver final : public Solver {
 public:
  explicit CeresSolver(bool dogleg) : dogleg_(dogleg) {}

  std::string unsupported_reason(const FormulationTraits& traits) const override {
    if (traits.has_equalities) {
      return "Ceres has no equality constraints; use an unconstrained formulation";
    }
    return {};
  }

  std::optional<SizeModel> size_model(const FormulationTraits& traits) const override {
    if (traits.has_blocks && traits.num_parameters > kCeresDenseParameters) {
      return SizeModel{SizeModel::Work::kSparse, kSparseSecondsPerUnit};
    }
    return SizeModel{SizeModel::Work::kJacobianQr, kSecondsPerUnit};
  }

  std::string check_options(BackendOptions* options) const override {
    Options o = ceres_backend_options(SolveOptions{}, dogleg_);
    std::string why = option_table().apply(options, &o);
    if (why.empty() && !o.IsValid(&why)) why = "Ceres rejects the options: " + why;
    if (why.empty()) why = refused(o);
    return why;
  }

  std::string check_limits(const BackendOptions& options,
                           const SolveOptions& limits) const override {
    return check_bounds("Ceres", options,
                        {iteration_bound("max_num_iterations", limits),
                         time_bound("max_solver_time_in_seconds", limits)});
  }

  BackendOptions effective_options(const SolveOptions& options) const override {
    std::string why;
    return option_table().values(solver_options(options, dogleg_, &why));
  }

  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    if (auto why = unsupported_reason(problem.traits()); !why.empty()) return skipped(why);
    const char* name = dogleg_ ? "ceres:dogleg" : "ceres";
    if (const std::string decline = decline_by_cost(problem, options, name); !decline.empty()) {
      return skipped(decline);
    }
    SolveResult result;
    try {
      Stopwatch clock;  // setup, solve, teardown back to back (Stopwatch::lap)
      result.x = starting_point(problem, options);
      // Ceres' problem, options and summary: built here and released after the solve, both in
      // setup_time_s (the library's own work around the solve, not kinbench's instance layer).
      struct Run {
        ceres::Problem problem;
        Options options;
        ceres::Solver::Summary summary;
      };
      auto run = std::make_optional<Run>();
      double* x = result.x.data();
      // A traced solve counts the evaluations as Ceres makes them (its Summary has them only
      // at the end) and records through an IterationCallback; an untraced one has neither.
      EvaluationCount count;
      std::optional<TraceCallback> trace_callback;
      add_residual_blocks(problem, &run->problem, x, options.trace ? &count : nullptr);
      const std::vector<int>& offsets = problem.parameter_block_offsets();
      if (problem.has_bounds()) {
        const auto lo = problem.lower_bounds(), hi = problem.upper_bounds();
        for (int b = 0; b < problem.num_parameter_blocks(); ++b) {
          for (int i = offsets[b]; i < offsets[b + 1]; ++i) {
            if (std::isfinite(lo[i])) {
              run->problem.SetParameterLowerBound(x + offsets[b], i - offsets[b], lo[i]);
            }
            if (std::isfinite(hi[i])) {
              run->problem.SetParameterUpperBound(x + offsets[b], i - offsets[b], hi[i]);
            }
          }
        }
      }
      std::string why;
      const CeresStructure structure = ceres_structure(problem);
      run->options = solver_options(options, dogleg_, &why, &structure, problem.num_parameters());
      const ceres::LinearSolverType type = run->options.linear_solver_type;
      if (why.empty() && !structure.eliminate.empty() &&
          (type == ceres::DENSE_SCHUR || type == ceres::SPARSE_SCHUR ||
           type == ceres::ITERATIVE_SCHUR)) {
        // The independent set first, the rest second: what Ceres would find itself, given.
        auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
        std::vector<char> first(problem.num_parameter_blocks(), 0);
        for (int b : structure.eliminate) first[b] = 1;
        for (int b = 0; b < problem.num_parameter_blocks(); ++b) {
          ordering->AddElementToGroup(x + offsets[b], first[b] ? 0 : 1);
        }
        run->options.linear_solver_ordering = std::move(ordering);
      }
      if (options.trace != nullptr) {
        trace_callback.emplace(options.trace, &count, x, result.x.size());
        run->options.update_state_every_iteration = true;
        run->options.callbacks.push_back(&*trace_callback);
      }
      result.setup_time_s = clock.lap();
      if (!why.empty()) return invalid_options(why);

      if (options.trace != nullptr) options.trace->begin();
      ceres::Solve(run->options, &run->problem, &run->summary);
      result.solve_time_s = clock.lap();

      const ceres::TerminationType termination = run->summary.termination_type;
      const std::string message = std::move(run->summary.message);
      result.iterations = run->summary.num_successful_steps + run->summary.num_unsuccessful_steps;
      // Ceres counts residual-only evaluations (the cost at a trial step) and evaluations of
      // the Jacobian with the residuals (at an accepted point) apart: both computed r(x).
      result.evaluations =
          run->summary.num_residual_evaluations + run->summary.num_jacobian_evaluations;
      result.jacobian_evaluations = run->summary.num_jacobian_evaluations;
      result.objective = run->summary.final_cost;
      run.reset();
      result.setup_time_s += clock.lap();

      result.raw_status = std::string(ceres::TerminationTypeToString(termination)) + ": " + message;
      map_termination(termination, message, &result);
    } catch (const std::exception& e) {
      // From the model (Ceres passes a cost function's exception on at num_threads = 1) or
      // from Ceres itself: no answer.
      record_exception(e, &result);
      result.x.clear();
    }
    return result;
  }

 private:
  // Why this backend declines `problem` for what a step would cost (empty: it does not).
  std::string decline_by_cost(const AnyProblem& problem, const SolveOptions& options,
                              const char* name) const {
    // The linear solver in effect decides what a step costs: a native linear_solver_type may
    // ask for a dense one where the structure chose a sparse one (DENSE_QR on rigid_correction
    // `reduced` at 2000 markers: a 12000 × 6006 dense Jacobian, 577 MB and 3.8 s against a 1 s
    // limit). Then the dense backends' decline holds (its size model, its largest Jacobian).
    std::string why;
    const CeresStructure structure = ceres_structure(problem);
    const Options o = solver_options(options, dogleg_, &why, &structure);
    const bool forced_dense = o.minimizer_type == ceres::TRUST_REGION &&
                              is_dense(o.linear_solver_type) && !is_dense(structure.linear_solver);
    const std::string decline =
        forced_dense
            ? decline_dense(name, SizeModel{SizeModel::Work::kJacobianQr, kSecondsPerUnit}, problem,
                            options.time_limit_s, kMaxDenseJacobianEntries)
            : decline_by_size(name, *size_model(problem.traits()), problem, options.time_limit_s);
    if (!decline.empty()) return decline;
    // Line search with (dense) BFGS keeps an n × n inverse Hessian: on 2000 markers (6006
    // parameters, 288 MB) 7.8 s against a 1 s limit; on 20000, std::bad_alloc.
    const double n = problem.num_parameters();
    if (o.minimizer_type == ceres::LINE_SEARCH && o.line_search_direction_type == ceres::BFGS &&
        n * n > kMaxDenseJacobianEntries) {
      return std::string(name) + " declines: line_search_direction_type BFGS keeps a " +
             "dense n × n inverse Hessian, " + shortest_text(n * n) +
             " entries for n = " + shortest_text(n) + " (limit " +
             shortest_text(kMaxDenseJacobianEntries) + "); LBFGS keeps a few vectors";
    }
    return {};
  }

  // The status of a solve that ended with Ceres' `termination` and `message`.
  static void map_termination(ceres::TerminationType termination, const std::string& message,
                              SolveResult* result) {
    switch (termination) {
      case ceres::CONVERGENCE:
      case ceres::USER_SUCCESS:
        result->status = Status::kOk;
        break;
      case ceres::NO_CONVERGENCE:
        // Ceres reports both caps as NO_CONVERGENCE; only its message tells them apart.
        if (message.find("time") != std::string::npos) {
          result->status = Status::kTimeout;
          result->reason = "Ceres reached the time limit";
        } else {
          result->status = Status::kMaxIterations;
          result->reason = "Ceres reached the iteration limit";
        }
        break;
      case ceres::FAILURE:
      case ceres::USER_FAILURE:
        result->status = Status::kFailed;
        result->reason = message;
        break;
    }
  }

  bool dogleg_;
};

}  // namespace

std::unique_ptr<Solver> make_ceres_solver(bool dogleg) {
  return std::make_unique<CeresSolver>(dogleg);
}

std::vector<LibraryVersion> ceres_libraries() {
  std::vector<LibraryVersion> libraries = {
      {"ceres", CERES_VERSION_STRING},
      {"eigen", std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                    "." + std::to_string(EIGEN_MINOR_VERSION)}};
#ifdef KINBENCH_SUITESPARSE_VERSION
  libraries.push_back({"suitesparse", KINBENCH_SUITESPARSE_VERSION});
#endif
  return libraries;
}

}  // namespace kinbench
