// The `ceres` backends' Solver::Options, shared with the micro benchmarks' hand-wired anchors
// (problems/*/micro_bench.cc), so the two cannot drift apart.
#pragma once

#include <ceres/solver.h>

#include <algorithm>
#include <vector>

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

// Formulations with residual blocks (core/blocks.h) beyond this many parameters get a linear
// solver chosen by their structure; below it dense QR, which Ceres' authors recommend for
// "small problems (a couple of hundred parameters and a few thousand residuals)"
// (ceres-solver.org, Solving Non-linear Least Squares, "Linear Solvers").
inline constexpr int kCeresDenseParameters = 200;
// A Schur complement of at most this many parameters is factorised dense (DENSE_SCHUR); more,
// sparse (SPARSE_SCHUR). Ceres' authors: DENSE_SCHUR for "up to a hundred cameras" (a
// camera: 6 to 9 parameters).
inline constexpr int kCeresDenseSchurParameters = 1000;

// The linear solver for a problem's structure, as Ceres' authors recommend: one dense block
// or a small problem, DENSE_QR; where an independent set of parameter blocks (no two in one
// residual block) holds at least half the parameters, the Schur complement over the rest
// (DENSE_SCHUR when that rest is small, else SPARSE_SCHUR) with that set eliminated first;
// otherwise SPARSE_NORMAL_CHOLESKY. Returns the blocks to eliminate first (empty: no Schur).
struct CeresStructure {
  ceres::LinearSolverType linear_solver = ceres::DENSE_QR;
  std::vector<int> eliminate;  // parameter block ids, for a Schur solver's first group
};
inline CeresStructure ceres_structure(const AnyProblem& problem) {
  CeresStructure out;
  if (!problem.has_blocks() || problem.num_parameters() <= kCeresDenseParameters) return out;
  const std::vector<int>& offsets = problem.parameter_block_offsets();
  const int num_blocks = problem.num_parameter_blocks();
  const AnyProblem::BlockGraph g = problem.residual_block_graph();
  const int num_residual_blocks = static_cast<int>(g.starts.size()) - 1;
  // Each parameter block's residual blocks (CSR transpose of g).
  std::vector<int> degree(num_blocks, 0);
  for (int id : g.ids) ++degree[id];
  std::vector<int> start(num_blocks + 1, 0);
  for (int b = 0; b < num_blocks; ++b) start[b + 1] = start[b] + degree[b];
  std::vector<int> fill(start.begin(), start.end() - 1), uses(g.ids.size());
  for (int k = 0; k < num_residual_blocks; ++k) {
    for (int e = g.starts[k]; e < g.starts[k + 1]; ++e) uses[fill[g.ids[e]]++] = k;
  }
  // Greedy independent set, fewest residual blocks first (Ceres' own heuristic, in spirit).
  std::vector<int> order(num_blocks);
  for (int b = 0; b < num_blocks; ++b) order[b] = b;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return degree[a] < degree[b]; });
  std::vector<char> state(num_blocks, 0);  // 0 free, 1 chosen, 2 a neighbour of a chosen one
  int eliminated = 0;
  for (int b : order) {
    if (state[b] != 0) continue;
    state[b] = 1;
    out.eliminate.push_back(b);
    eliminated += offsets[b + 1] - offsets[b];
    for (int u = start[b]; u < start[b + 1]; ++u) {
      const int k = uses[u];
      for (int e = g.starts[k]; e < g.starts[k + 1]; ++e) {
        if (state[g.ids[e]] == 0) state[g.ids[e]] = 2;
      }
    }
  }
  const int rest = problem.num_parameters() - eliminated;
  if (2 * eliminated >= problem.num_parameters() && rest > 0) {
    out.linear_solver =
        rest <= kCeresDenseSchurParameters ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
  } else {
    out.linear_solver = ceres::SPARSE_NORMAL_CHOLESKY;
    out.eliminate.clear();
  }
  return out;
}

}  // namespace kinbench
