// An external backend, `example:gauss-newton`: undamped Gauss–Newton steps (Eigen's
// column-pivoting QR on the model's Jacobian) with a step-halving line search. It sees only
// kinbench's AnyProblem, as every backend does, and keeps the backend rules of
// docs/adding-a-backend.md: every outcome a SolveResult with a reason and a raw status, no
// exception out of solve(), the time limit checked between iterations (the method has no clock
// of its own), setup and solve timed apart, evaluations counted as core/solver.h defines them.
// `kinbench_external check-backend example:gauss-newton` checks all of it.
#include <Eigen/Dense>
#include <cmath>
#include <exception>
#include <string>

#include "core/timer.h"
#include "solvers/registry.h"

namespace example {

using kinbench::AnyProblem;
using kinbench::SolveOptions;
using kinbench::SolveResult;
using kinbench::Status;

class GaussNewton final : public kinbench::Solver {
 public:
  std::string unsupported_reason(const kinbench::FormulationTraits& traits) const override {
    if (traits.has_equalities || traits.has_bounds) return "unconstrained formulations only";
    return {};
  }

  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    if (auto why = unsupported_reason(problem.traits()); !why.empty()) {
      return kinbench::skipped(why);
    }
    SolveResult result;
    try {
      run(problem, options, &result);
    } catch (const std::exception& e) {
      // A wrong-size initial guess (starting_point), a model that throws, bad_alloc.
      kinbench::record_exception(e, &result);
      result.x.clear();
    }
    return result;
  }

 private:
  static void finish(SolveResult* r, Status status, std::string raw, std::string reason = {}) {
    r->status = status;
    r->raw_status = std::move(raw);
    r->reason = std::move(reason);
  }

  static void run(const AnyProblem& problem, const SolveOptions& options, SolveResult* result) {
    kinbench::Stopwatch setup;
    const int m = problem.num_residuals(), n = problem.num_parameters();
    Eigen::VectorXd x =
        Eigen::Map<const Eigen::VectorXd>(kinbench::starting_point(problem, options).data(), n);
    Eigen::VectorXd r(m);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, n);
    result->setup_time_s = setup.seconds();

    kinbench::Stopwatch timer;
    finish(result, Status::kMaxIterations, "iteration limit",
           "Gauss-Newton reached the iteration limit");
    for (; result->iterations < options.max_iterations; ++result->iterations) {
      ++result->evaluations;  // r and J at x
      ++result->jacobian_evaluations;
      if (!problem.evaluate(x.data(), r.data(), J.data()) || !r.allFinite() || !J.allFinite()) {
        finish(result, Status::kFailed, "evaluation failed",
               "the model cannot be evaluated at an iterate, or is not finite there");
        break;
      }
      const double cost = 0.5 * r.squaredNorm();
      const Eigen::VectorXd step = Eigen::MatrixXd(J).colPivHouseholderQr().solve(-r);
      if (step.norm() <= options.parameter_tolerance * (x.norm() + options.parameter_tolerance)) {
        finish(result, Status::kOk, "step below parameter_tolerance");
        break;
      }
      double t = 1.0, trial_cost = cost;  // halve the step until the cost decreases
      for (int k = 0; k < 30; ++k, t *= 0.5) {
        const Eigen::VectorXd trial = x + t * step;
        ++result->evaluations;  // r alone
        trial_cost = problem.cost(trial.data());
        if (trial_cost < cost) break;
      }
      if (!(trial_cost < cost) || cost - trial_cost <= options.function_tolerance * cost) {
        // No descent left at rounding level: the cost cannot decrease further. From an optimal
        // start this is the first iteration, and it is convergence, not a failure (kinbench
        // check-backend, optimal-start); the verdict judges the answer either way.
        if (trial_cost < cost) x += t * step;
        finish(result, Status::kOk, "cost decrease below function_tolerance");
        break;
      }
      x += t * step;
      if (timer.seconds() >= options.time_limit_s) {
        ++result->iterations;
        finish(result, Status::kTimeout, "time limit", "Gauss-Newton reached the time limit");
        break;
      }
    }
    result->solve_time_s = timer.seconds();
    result->x.assign(x.data(), x.data() + n);
    result->objective = problem.cost(result->x.data());
  }
};

void register_gauss_newton() {
  kinbench::register_solver(
      {"example:gauss-newton",
       "an external backend: Gauss-Newton with step halving (examples/)",
       [] { return std::make_unique<GaussNewton>(); },
       {{"eigen", std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                      "." + std::to_string(EIGEN_MINOR_VERSION)}}});
}

}  // namespace example
