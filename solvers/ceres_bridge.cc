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

void add_residual_blocks(const AnyProblem& problem, ceres::Problem* ceres_problem, double* x) {
  const std::vector<int>& offsets = problem.parameter_block_offsets();
  std::vector<double*> blocks;
  for (std::unique_ptr<const BlockFunction>& f : problem.residual_block_functions()) {
    blocks.clear();
    for (int id : f->parameter_blocks()) blocks.push_back(x + offsets[id]);
    ceres_problem->AddResidualBlock(new BlockCostFunction(std::move(f), offsets), nullptr, blocks);
  }
}

}  // namespace kinbench
