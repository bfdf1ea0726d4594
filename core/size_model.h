// Size models: what a dense backend's first step costs on a problem of a given size, so a
// backend that could not stop within its time limit declines (status skipped, with the estimate
// in the reason) instead of running for minutes inside one step it cannot interrupt.
//
// Ceres, TinySolver and Ipopt check their time limit between iterations, NLopt between
// evaluations. The estimate of one such step is
//   seconds_per_unit · units(n, m, p)  +  evaluations_per_step · (one measured evaluation)
// where units count the step's dense linear algebra (below) and the evaluation — residuals
// and Jacobian at the start, timed once before the solve when the Jacobian is small enough to
// build — covers what the dense term does not (10⁶ points of an arc with 2 parameters).
// The constants are measured with kinbench_size_model (bench/micro/size_model_bench.cc;
// docs/benchmarking.md, "Size models"). A backend declines when the estimate exceeds the time
// limit, so a solve ends within about twice its limit when the model is right.
#pragma once

#include <string>
#include <string_view>

#include "core/any_problem.h"

namespace kinbench {

struct SizeModel {
  // The dense work of one step: n parameters, m residuals, p equalities.
  enum class Work {
    kJacobianQr,      // m·n²: the dense m×n Jacobian factorised (QR, or JᵀJ and Cholesky)
    kKkt,             // (n + p)³: a dense (n + p)-square system factorised
    kHessianAndKkt,   // m·n² + (n + p)³: a dense Hessian from nested Jets, then the KKT
    kDerivativeFree,  // (n + 2p)·n²: COBYLA's linear models (each equality is two inequalities)
    kEvaluationOnly,  // nothing beyond the evaluation (L-BFGS: O(n) per step besides)
    // nnz(J) + nnz(Jh) + nnz(H): a formulation with residual blocks (core/blocks.h), its
    // sparse matrices assembled and factorised (a Schur complement, sparse Cholesky, MUMPS)
    kSparse,
  };
  Work work;
  double seconds_per_unit = 0.0;  // measured: the largest ratio of the calibration
  // The step between two checks of the time limit is one evaluation (NLopt checks maxtime at
  // each) rather than one iteration.
  bool per_evaluation = false;

  double units(double n, double m, double p) const;
  // The units of a formulation: its sizes, and for kSparse its nonzeros.
  double units(const AnyProblem& problem) const;
  // Evaluations (residuals and Jacobian) in one step, measured with kinbench_size_model on
  // arcs of 10⁶ points, where the evaluations are all the cost: Ceres' first iteration took
  // 3.5 (the start, the step's residuals, the Jacobian at the accepted point), Ipopt's 3.3,
  // TinySolver's 2.6; an NLopt evaluation step 1.1 (some evaluations without the gradient).
  double evaluations_per_step() const { return per_evaluation ? 1.25 : 4.0; }
  const char* describe() const;  // e.g. "m·n², the dense Jacobian's factorisation"
};

// Seconds of one evaluation of residuals and Jacobian at the formulation's initial guess (the
// dense backends allocate that Jacobian themselves; a formulation with residual blocks: its
// sparse Jacobian, O(nonzeros)). Beyond kMaxProbeEntries entries (400 MB)
// it times the residuals alone and counts 200·⌈n/8⌉ + 1 of them: a Jacobian cost up to 185
// residual-only evaluations per sweep of 8 directions (circle_fit's constrained formulation
// on 10⁶ points, the largest ratio measured).
inline constexpr double kMaxProbeEntries = 5e7;
double measure_evaluation_s(const AnyProblem& problem);

// The estimated seconds of the first step. `evaluation_s` < 0: measured here.
double estimate_first_step_s(const SizeModel& model, const AnyProblem& problem,
                             double evaluation_s = -1.0);

// A step estimated below this never declines: overrunning a tiny limit by less is not worth a
// skipped row, and a backend asked for 1e-9 s must still say `timeout` (its conformance).
inline constexpr double kMinDeclinedStepS = 0.5;

// Empty when the estimate is within time_limit_s (or below kMinDeclinedStepS); otherwise the
// skip reason, naming the backend, the estimate, the sizes and the model. The evaluation is
// measured only where it can matter.
std::string decline_by_size(std::string_view backend, const SizeModel& model,
                            const AnyProblem& problem, double time_limit_s);

// A backend that builds the whole m×n Jacobian as one dense matrix (TinySolver, GSL): its skip
// reason when that matrix would have more than `max_entries` entries, else decline_by_size's.
// Empty when it can take the problem.
std::string decline_dense(std::string_view backend, const SizeModel& model,
                          const AnyProblem& problem, double time_limit_s, double max_entries);

}  // namespace kinbench
