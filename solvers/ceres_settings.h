// The `ceres` backends' Solver::Options, shared with the micro benchmarks' hand-wired anchors
// (problems/*/micro_bench.cc), so the two cannot drift apart.
#pragma once

#include <ceres/solver.h>

#include "core/solver.h"

namespace kinbench {

// Levenberg-Marquardt (or Powell's dogleg), dense QR, one thread, silent; caps and tolerances
// from `options`.
inline ceres::Solver::Options ceres_backend_options(const SolveOptions& options, bool dogleg) {
  ceres::Solver::Options o;
  o.trust_region_strategy_type = dogleg ? ceres::DOGLEG : ceres::LEVENBERG_MARQUARDT;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = options.max_iterations;
  o.max_solver_time_in_seconds = options.time_limit_s;
  o.function_tolerance = options.function_tolerance;
  o.parameter_tolerance = options.parameter_tolerance;
  o.gradient_tolerance = options.gradient_tolerance;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  return o;
}

}  // namespace kinbench
