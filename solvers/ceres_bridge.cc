#include "solvers/ceres_bridge.h"

#include <vector>

namespace kinbench {

BlockCostFunction::BlockCostFunction(std::unique_ptr<const BlockFunction> function,
                                     const std::vector<int>& offsets)
    : function_(std::move(function)) {
  set_num_residuals(function_->num_residuals());
  std::vector<int>* sizes = mutable_parameter_block_sizes();
  for (int id : function_->parameter_blocks()) sizes->push_back(offsets[id + 1] - offsets[id]);
}

ceres::CostFunction* new_cost_function(const AnyProblem& problem) {
  const std::vector<int> all = {0, problem.num_parameters()};
  return new BlockCostFunction(problem.dense_function(), all);
}

namespace {

// A cost function that counts its evaluations into an EvaluationCount, then evaluates the
// wrapped one (which it owns).
class CountingCostFunction final : public ceres::CostFunction {
 public:
  CountingCostFunction(std::unique_ptr<ceres::CostFunction> inner, EvaluationCount* count)
      : inner_(std::move(inner)), count_(count) {
    set_num_residuals(inner_->num_residuals());
    *mutable_parameter_block_sizes() = inner_->parameter_block_sizes();
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    ++count_->evaluations;
    if (jacobians != nullptr) ++count_->jacobian_evaluations;
    return inner_->Evaluate(parameters, residuals, jacobians);
  }

 private:
  std::unique_ptr<ceres::CostFunction> inner_;
  EvaluationCount* count_;
};

}  // namespace

void add_residual_blocks(const AnyProblem& problem, ceres::Problem* ceres_problem, double* x,
                         EvaluationCount* count) {
  const std::vector<int>& offsets = problem.parameter_block_offsets();
  std::vector<double*> blocks;
  for (std::unique_ptr<const BlockFunction>& f : problem.residual_block_functions()) {
    blocks.clear();
    for (int id : f->parameter_blocks()) blocks.push_back(x + offsets[id]);
    ceres::CostFunction* cost = new BlockCostFunction(std::move(f), offsets);
    if (count != nullptr) {
      cost = new CountingCostFunction(std::unique_ptr<ceres::CostFunction>(cost), count);
      count = nullptr;  // one block counts for all
    }
    ceres_problem->AddResidualBlock(cost, nullptr, blocks);
  }
}

}  // namespace kinbench
