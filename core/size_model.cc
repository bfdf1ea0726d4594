#include "core/size_model.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

namespace kinbench {
namespace {

std::string short_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

}  // namespace

double SizeModel::units(double n, double m, double p) const {
  switch (work) {
    case Work::kJacobianQr:
      return m * n * n;
    case Work::kKkt:
      return (n + p) * (n + p) * (n + p);
    case Work::kHessianAndKkt:
      return m * n * n + (n + p) * (n + p) * (n + p);
    case Work::kDerivativeFree:
      return (n + 2.0 * p) * n * n;
    case Work::kEvaluationOnly:
    case Work::kSparse:  // needs the nonzeros: units(problem)
      return 0.0;
  }
  return 0.0;
}

double SizeModel::units(const AnyProblem& problem) const {
  if (work == Work::kSparse) {
    return static_cast<double>(problem.jacobian_nonzeros()) +
           static_cast<double>(problem.equality_jacobian_nonzeros()) +
           static_cast<double>(problem.hessian_nonzeros_bound());
  }
  return units(problem.num_parameters(), problem.num_residuals(), problem.num_equalities());
}

const char* SizeModel::describe() const {
  switch (work) {
    case Work::kJacobianQr:
      return "m·n² for the dense Jacobian's factorisation";
    case Work::kKkt:
      return "(n + p)³ for the dense KKT system";
    case Work::kHessianAndKkt:
      return "m·n² + (n + p)³ for the nested-Jet Hessian and the KKT system";
    case Work::kDerivativeFree:
      return "(n + 2p)·n² for COBYLA's linear models";
    case Work::kEvaluationOnly:
      return "one evaluation of residuals and Jacobian";
    case Work::kSparse:
      return "nnz(J) + nnz(Jh) + nnz(H) for the sparse matrices";
  }
  return "";
}

double measure_evaluation_s(const AnyProblem& problem) {
  if (problem.has_blocks()) {
    const std::vector<double> x = problem.initial_guess();
    std::vector<double> r(problem.num_residuals()), values(problem.jacobian_nonzeros());
    const auto t0 = std::chrono::steady_clock::now();
    problem.evaluate_sparse(x.data(), r.data(), values.data());
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const double n = problem.num_parameters(), m = problem.num_residuals();
  const bool whole = m * n <= kMaxProbeEntries;
  const std::vector<double> x = problem.initial_guess();
  std::vector<double> r(problem.num_residuals());
  std::vector<double> jacobian(whole ? static_cast<size_t>(m * n) : 0);
  const auto t0 = std::chrono::steady_clock::now();
  problem.evaluate(x.data(), r.data(), whole ? jacobian.data() : nullptr);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return whole ? s : s * (200.0 * std::ceil(n / 8.0) + 1.0);
}

double estimate_first_step_s(const SizeModel& model, const AnyProblem& problem,
                             double evaluation_s) {
  const double dense = model.seconds_per_unit * model.units(problem);
  if (evaluation_s < 0.0) evaluation_s = measure_evaluation_s(problem);
  return dense + model.evaluations_per_step() * evaluation_s;
}

std::string decline_by_size(std::string_view backend, const SizeModel& model,
                            const AnyProblem& problem, double time_limit_s) {
  const double dense = estimate_first_step_s(model, problem, 0.0);
  // Measure an evaluation only where it can matter: not when the dense term alone exceeds the
  // limit, and not when even a generous bound of the evaluations (1 µs per residual and sweep
  // of 8 directions, 3× the slowest measured) leaves the step far within it (every small
  // problem: no probe, no cost).
  const double sweeps = problem.has_blocks() ? static_cast<double>(problem.jacobian_nonzeros()) /
                                                   std::max(problem.num_residuals(), 1) / 8.0
                                             : std::ceil(problem.num_parameters() / 8.0);
  const double bound =
      1e-6 * problem.num_residuals() * (sweeps + 1.0) * model.evaluations_per_step();
  const double limit = std::max(time_limit_s, kMinDeclinedStepS);
  double estimate = dense;
  if (dense <= limit && dense + bound > 0.1 * limit) {
    estimate = estimate_first_step_s(model, problem);
  }
  if (!(estimate > limit)) return {};
  return std::string(backend) + " declines: its first " +
         (model.per_evaluation ? "evaluation" : "iteration") + " is estimated at " +
         short_text(estimate) + " s for n = " + std::to_string(problem.num_parameters()) +
         " parameters, m = " + std::to_string(problem.num_residuals()) +
         " residuals, p = " + std::to_string(problem.num_equalities()) + " equalities (" +
         model.describe() +
         " plus the evaluations; size model measured on the reference machine, "
         "docs/benchmarking.md), above the time limit of " +
         short_text(time_limit_s) + " s, within which it could not stop";
}

std::string decline_dense(std::string_view backend, const SizeModel& model,
                          const AnyProblem& problem, double time_limit_s, double max_entries) {
  if (auto why = decline_by_size(backend, model, problem, time_limit_s); !why.empty()) return why;
  const double entries = static_cast<double>(problem.num_residuals()) * problem.num_parameters();
  if (!(entries > max_entries)) return {};
  return "the dense Jacobian would have " + std::to_string(static_cast<long long>(entries)) +
         " entries (limit " + short_text(max_entries) + ")";
}

}  // namespace kinbench
