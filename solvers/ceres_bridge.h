// The bridge from core's problems to Ceres: cost functions and residual blocks on an
// AnyProblem's own Jet evaluation (AnyProblem::residual_block_functions, core/any_problem.h).
// Core never sees Ceres' problem, cost functions or solver; this is the only place they meet.
//
// A model with residual blocks (core/blocks.h) gets one cost function per block, of exactly the
// block's sizes, each one Jet pass over the block's own parameters (what Ceres'
// AutoDiffCostFunction of those sizes computes, by the same arithmetic); a dense model one cost
// function on all of x, its Jacobian in one Jet pass where its parameter count is static (else
// stride-8 passes, as DynamicAutoDiffCostFunction<F, 8>).
//
//   ceres::Problem p;
//   add_residual_blocks(problem, &p, x.data());      // x and `problem` must outlive p
#pragma once

#include <ceres/cost_function.h>
#include <ceres/problem.h>

#include <memory>

#include "core/any_problem.h"

namespace kinbench {

// Ceres' CostFunction on one of core's BlockFunctions (which it owns), the parameter blocks'
// sizes from `offsets` (AnyProblem::parameter_block_offsets).
class BlockCostFunction final : public ceres::CostFunction {
 public:
  BlockCostFunction(std::unique_ptr<const BlockFunction> function, const std::vector<int>& offsets);
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    return function_->evaluate(parameters, residuals, jacobians);
  }

 private:
  std::unique_ptr<const BlockFunction> function_;
};

// A new cost function (the caller owns it) of r(x) on one parameter block of all
// num_parameters(). It refers to `problem`, so it must not outlive it.
ceres::CostFunction* new_cost_function(const AnyProblem& problem);

// The model's evaluations as Ceres makes them, for a trace (core/trace.h): Ceres evaluates
// every residual block once per evaluation of the whole problem, so the calls of one block are
// SolveResult's evaluations, and those with Jacobians its jacobian_evaluations.
struct EvaluationCount {
  int evaluations = 0;
  int jacobian_evaluations = 0;
};

// Adds r(x) to `ceres_problem` on the parameters `x` (which must outlive it): one residual
// block per declared block, on the parameter blocks at parameter_block_offsets(); else one
// cost function on all of x.
//
// With `count` (a traced solve only), the first residual block's cost function counts the
// evaluations into it; without, the cost functions are exactly the uncounted ones.
void add_residual_blocks(const AnyProblem& problem, ceres::Problem* ceres_problem, double* x,
                         EvaluationCount* count = nullptr);

}  // namespace kinbench
