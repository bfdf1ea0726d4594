// An external backend, `example:gauss-newton`: undamped Gauss–Newton steps (Eigen's
// column-pivoting QR on the model's Jacobian) with a step-halving line search. It sees only
// kinbench's AnyProblem, as every backend does (docs/adding-a-backend.md).
#include <Eigen/Dense>
#include <chrono>
#include <cmath>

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
    const int m = problem.num_residuals(), n = problem.num_parameters();
    kinbench::Stopwatch timer;
    Eigen::VectorXd x =
        Eigen::Map<const Eigen::VectorXd>(kinbench::starting_point(problem, options).data(), n);
    Eigen::VectorXd r(m);
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, n);
    result.raw_status = "iteration limit";
    result.status = Status::kMaxIterations;
    result.reason = "Gauss-Newton reached the iteration limit";
    for (; result.iterations < options.max_iterations; ++result.iterations) {
      ++result.evaluations;
      if (!problem.evaluate(x.data(), r.data(), J.data())) {
        result.status = Status::kFailed;
        result.reason = "the model cannot be evaluated at an iterate";
        result.raw_status = "evaluation failed";
        break;
      }
      const double cost = 0.5 * r.squaredNorm();
      const Eigen::VectorXd step = Eigen::MatrixXd(J).colPivHouseholderQr().solve(-r);
      if (step.norm() <= options.parameter_tolerance * (x.norm() + options.parameter_tolerance)) {
        result.status = Status::kOk;
        result.reason.clear();
        result.raw_status = "step below parameter_tolerance";
        break;
      }
      double t = 1.0, trial_cost = cost;  // halve the step until the cost decreases
      for (int k = 0; k < 30; ++k, t *= 0.5) {
        const Eigen::VectorXd trial = x + t * step;
        ++result.evaluations;
        trial_cost = problem.cost(trial.data());
        if (trial_cost < cost) break;
      }
      if (!(trial_cost < cost) || cost - trial_cost <= options.function_tolerance * cost) {
        // No descent left at rounding level: converged (the cost cannot decrease further).
        if (trial_cost < cost) x += t * step;
        result.status = Status::kOk;
        result.reason.clear();
        result.raw_status = "cost decrease below function_tolerance";
        break;
      }
      x += t * step;
      if (timer.seconds() > options.time_limit_s) {
        result.status = Status::kTimeout;
        result.reason = "Gauss-Newton reached the time limit";
        result.raw_status = "time limit";
        break;
      }
    }
    result.solve_time_s = timer.seconds();
    result.x.assign(x.data(), x.data() + n);
    result.objective = problem.cost(result.x.data());
    return result;
  }
};

void register_gauss_newton() {
  kinbench::register_solver({"example:gauss-newton",
                             "an external backend: Gauss-Newton with step halving (examples/)",
                             [] { return std::make_unique<GaussNewton>(); }});
}

}  // namespace example
