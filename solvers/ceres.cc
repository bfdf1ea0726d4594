// Backend `ceres` / `ceres:dogleg`: Ceres Solver's trust-region minimiser on the model's own
// DynamicAutoDiffCostFunction (AnyProblem::new_cost_function), dense QR, one thread.
#include <ceres/ceres.h>

#include <cmath>
#include <exception>

#include "core/timer.h"
#include "solvers/ceres_settings.h"
#include "solvers/registry.h"

namespace kinbench {
namespace {

// Seconds per m·n² of the first iteration (residual and Jacobian at the start, one dense QR
// step), measured with kinbench_size_model (docs/benchmarking.md, "Size models").
constexpr double kSecondsPerUnit = 1.7e-10;

class CeresSolver final : public Solver {
 public:
  explicit CeresSolver(bool dogleg) : dogleg_(dogleg) {}

  std::string unsupported_reason(const FormulationTraits& traits) const override {
    if (traits.has_equalities) {
      return "Ceres has no equality constraints; use an unconstrained formulation";
    }
    return {};
  }

  std::optional<SizeModel> size_model(const FormulationTraits&) const override {
    return SizeModel{SizeModel::Work::kJacobianQr, kSecondsPerUnit};
  }

  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    if (auto why = unsupported_reason(problem.traits()); !why.empty()) return skipped(why);
    if (auto why = decline_by_size(dogleg_ ? "ceres:dogleg" : "ceres",
                                   *size_model(problem.traits()), problem, options.time_limit_s);
        !why.empty()) {
      return skipped(why);
    }
    SolveResult result;
    try {
      Stopwatch setup;
      result.x = starting_point(problem, options);
      ceres::Problem ceres_problem;
      ceres_problem.AddResidualBlock(problem.new_cost_function(), nullptr, result.x.data());
      if (problem.has_bounds()) {
        const auto lo = problem.lower_bounds(), hi = problem.upper_bounds();
        for (int i = 0; i < problem.num_parameters(); ++i) {
          if (std::isfinite(lo[i])) ceres_problem.SetParameterLowerBound(result.x.data(), i, lo[i]);
          if (std::isfinite(hi[i])) ceres_problem.SetParameterUpperBound(result.x.data(), i, hi[i]);
        }
      }
      const ceres::Solver::Options ceres_options = ceres_backend_options(options, dogleg_);
      result.setup_time_s = setup.seconds();
      if (std::string why; !ceres_options.IsValid(&why)) {
        result.status = Status::kError;
        result.reason = "invalid Ceres options: " + why;
        result.raw_status = "Solver::Options::IsValid";
        return result;
      }

      ceres::Solver::Summary summary;
      Stopwatch timer;
      ceres::Solve(ceres_options, &ceres_problem, &summary);
      result.solve_time_s = timer.seconds();

      result.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
      result.evaluations = summary.num_residual_evaluations;
      result.objective = summary.final_cost;
      result.raw_status = std::string(ceres::TerminationTypeToString(summary.termination_type)) +
                          ": " + summary.message;
      switch (summary.termination_type) {
        case ceres::CONVERGENCE:
        case ceres::USER_SUCCESS:
          result.status = Status::kOk;
          break;
        case ceres::NO_CONVERGENCE:
          // Ceres reports both caps as NO_CONVERGENCE; only its message tells them apart.
          if (summary.message.find("time") != std::string::npos) {
            result.status = Status::kTimeout;
            result.reason = "Ceres reached the time limit";
          } else {
            result.status = Status::kMaxIterations;
            result.reason = "Ceres reached the iteration limit";
          }
          break;
        case ceres::FAILURE:
        case ceres::USER_FAILURE:
          result.status = Status::kFailed;
          result.reason = summary.message;
          break;
      }
    } catch (const std::exception& e) {
      record_exception(e, &result);
    }
    return result;
  }

 private:
  bool dogleg_;
};

}  // namespace

std::unique_ptr<Solver> make_ceres_solver(bool dogleg) {
  return std::make_unique<CeresSolver>(dogleg);
}

}  // namespace kinbench
