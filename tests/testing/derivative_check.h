// Checks a formulation's Jet derivatives against central differences of its own double
// evaluation: the residual Jacobian, the equality Jacobian and the Hessian of the Lagrangian.
//
//   EXPECT_TRUE(kinbench::testing::derivatives_match(*problem, x, lambda));
//
// Central differences with step h = 1e-5 (1 + |x_i|) have truncation error h² |f'''| / 6 and
// rounding error ~ ε |f| / h; for the O(1) quantities of normalised formulations both are
// below 1e-9, so agreement to 1e-7 (absolute plus relative) separates a correct derivative
// from a wrong one (which is off by O(1)) with a wide margin.
#pragma once

#include <ceres/crs_matrix.h>
#include <ceres/problem.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <sstream>
#include <vector>

#include "core/model_problem.h"
#include "solvers/ceres_bridge.h"

namespace kinbench::testing {

inline constexpr double kDerivativeTolerance = 1e-7;

using VectorFn = std::function<void(const std::vector<double>&, std::vector<double>&)>;

// Central-difference Jacobian (row-major m x n) of f at x.
inline std::vector<double> central_jacobian(const VectorFn& f, const std::vector<double>& x,
                                            int m) {
  const int n = static_cast<int>(x.size());
  std::vector<double> jac(static_cast<size_t>(m) * n), plus(m), minus(m);
  for (int j = 0; j < n; ++j) {
    const double h = 1e-5 * (1.0 + std::abs(x[j]));
    std::vector<double> xp = x, xm = x;
    xp[j] += h;
    xm[j] -= h;
    f(xp, plus);
    f(xm, minus);
    for (int i = 0; i < m; ++i) jac[i * n + j] = (plus[i] - minus[i]) / (2.0 * h);
  }
  return jac;
}

inline ::testing::AssertionResult matrices_match(const char* what, const std::vector<double>& got,
                                                 const std::vector<double>& want, int cols) {
  for (size_t k = 0; k < got.size(); ++k) {
    if (!(std::abs(got[k] - want[k]) <= kDerivativeTolerance * (1.0 + std::abs(want[k])))) {
      return ::testing::AssertionFailure()
             << what << " entry (" << k / cols << ", " << k % cols << "): Jet " << got[k]
             << ", central difference " << want[k];
    }
  }
  return ::testing::AssertionSuccess();
}

// Entries that must agree to rounding: two evaluations of the same derivatives (the sparse
// path's Jets over each block's parameters, the dense path's over all of them).
inline ::testing::AssertionResult same_to_rounding(const char* what, const std::vector<double>& got,
                                                   const std::vector<double>& want, int cols) {
  for (size_t k = 0; k < got.size(); ++k) {
    if (!(std::abs(got[k] - want[k]) <= 1e-13 * (1.0 + std::abs(want[k])))) {
      return ::testing::AssertionFailure() << what << " entry (" << k / cols << ", " << k % cols
                                           << "): " << got[k] << " against " << want[k];
    }
  }
  return ::testing::AssertionSuccess();
}

// A sparse matrix's triplets and values, scattered into a dense row-major matrix (each
// triplet once; `symmetric`: also at (col, row)).
inline ::testing::AssertionResult scatter(const Triplets& t, const std::vector<double>& values,
                                          int rows, int cols, bool symmetric,
                                          std::vector<double>* dense) {
  dense->assign(static_cast<size_t>(rows) * cols, 0.0);
  std::vector<char> seen(dense->size(), 0);
  for (std::int64_t k = 0; k < t.size(); ++k) {
    const int r = t.rows[k], c = t.cols[k];
    if (r < 0 || r >= rows || c < 0 || c >= cols || (symmetric && r < c)) {
      return ::testing::AssertionFailure() << "triplet (" << r << ", " << c << ") out of place";
    }
    if (seen[static_cast<size_t>(r) * cols + c]++) {
      return ::testing::AssertionFailure() << "triplet (" << r << ", " << c << ") twice";
    }
    (*dense)[static_cast<size_t>(r) * cols + c] = values[k];
    if (symmetric) (*dense)[static_cast<size_t>(c) * cols + r] = values[k];
  }
  return ::testing::AssertionSuccess();
}

// The sparse interface (core/any_problem.h, issue 16) against the dense one: the residual and
// equality Jacobians' triplets, the Lagrangian Hessian's lower triangle, the O(nnz) gradient,
// and Ceres' residual blocks (solvers/ceres_bridge.h, evaluated by ceres::Problem::Evaluate).
inline ::testing::AssertionResult sparse_matches_dense(const AnyProblem& p,
                                                       const std::vector<double>& x,
                                                       const std::vector<double>& lambda,
                                                       double sigma) {
  const int n = p.num_parameters(), m = p.num_residuals(), e = p.num_equalities();
  std::vector<double> r(m), jac(static_cast<size_t>(m) * n), rs(m), dense;
  p.evaluate(x.data(), r.data(), jac.data());
  const Triplets& jt = p.jacobian_structure();
  if (jt.size() != p.jacobian_nonzeros()) {
    return ::testing::AssertionFailure() << "jacobian_nonzeros() is not the structure's size";
  }
  std::vector<double> values(jt.size());
  if (!p.evaluate_sparse(x.data(), rs.data(), values.data())) {
    return ::testing::AssertionFailure() << "evaluate_sparse";
  }
  if (auto ok = same_to_rounding("sparse residuals", rs, r, 1); !ok) return ok;
  if (auto ok = scatter(jt, values, m, n, false, &dense); !ok) return ok;
  if (auto ok = same_to_rounding("sparse Jacobian", dense, jac, n); !ok) return ok;

  if (e > 0) {
    std::vector<double> h(e), jh(static_cast<size_t>(e) * n), hs(e);
    p.equalities(x.data(), h.data(), jh.data());
    const Triplets& et = p.equality_jacobian_structure();
    if (et.size() != p.equality_jacobian_nonzeros()) {
      return ::testing::AssertionFailure() << "equality_jacobian_nonzeros() is not its size";
    }
    std::vector<double> ev(et.size());
    if (!p.equalities_sparse(x.data(), hs.data(), ev.data())) {
      return ::testing::AssertionFailure() << "equalities_sparse";
    }
    if (auto ok = same_to_rounding("sparse equalities", hs, h, 1); !ok) return ok;
    if (auto ok = scatter(et, ev, e, n, false, &dense); !ok) return ok;
    if (auto ok = same_to_rounding("sparse equality Jacobian", dense, jh, n); !ok) return ok;
  }

  std::vector<double> hess(static_cast<size_t>(n) * n);
  p.lagrangian_hessian(x.data(), sigma, lambda.data(), hess.data());
  const Triplets& ht = p.hessian_structure();
  if (ht.size() > p.hessian_nonzeros_bound()) {
    return ::testing::AssertionFailure() << "the Hessian has more entries than its bound";
  }
  std::vector<double> hv(ht.size());
  if (!p.lagrangian_hessian_sparse(x.data(), sigma, lambda.data(), hv.data())) {
    return ::testing::AssertionFailure() << "lagrangian_hessian_sparse";
  }
  if (auto ok = scatter(ht, hv, n, n, true, &dense); !ok) return ok;
  if (auto ok = same_to_rounding("sparse Lagrangian Hessian", dense, hess, n); !ok) return ok;

  std::vector<double> g(n), want(n, 0.0);
  double cost = 0.0, want_cost = 0.0;
  if (!p.cost_and_gradient(x.data(), &cost, g.data())) {
    return ::testing::AssertionFailure() << "cost_and_gradient";
  }
  for (int i = 0; i < m; ++i) {
    want_cost += 0.5 * r[i] * r[i];
    for (int j = 0; j < n; ++j) want[j] += jac[static_cast<size_t>(i) * n + j] * r[i];
  }
  if (auto ok = same_to_rounding("gradient", g, want, 1); !ok) return ok;
  if (auto ok = same_to_rounding("cost", {cost}, {want_cost}, 1); !ok) return ok;

  // Ceres' residual blocks, columns in x's order.
  std::vector<double> xc = x;
  ceres::Problem problem;
  add_residual_blocks(p, &problem, xc.data());
  ceres::Problem::EvaluateOptions options;
  const std::vector<int>& offsets = p.parameter_block_offsets();
  for (int b = 0; b + 1 < static_cast<int>(offsets.size()); ++b) {
    options.parameter_blocks.push_back(xc.data() + offsets[b]);
  }
  double ceres_cost = 0.0;
  std::vector<double> rc;
  ceres::CRSMatrix crs;
  if (!problem.Evaluate(options, &ceres_cost, &rc, nullptr, &crs)) {
    return ::testing::AssertionFailure() << "Ceres' evaluation of the residual blocks failed";
  }
  if (problem.NumResidualBlocks() < 1 || crs.num_rows != m || crs.num_cols != n) {
    return ::testing::AssertionFailure() << "Ceres' residual blocks have the wrong size";
  }
  if (auto ok = same_to_rounding("Ceres residuals", rc, r, 1); !ok) return ok;
  dense.assign(static_cast<size_t>(m) * n, 0.0);
  for (int i = 0; i < m; ++i) {
    for (int k = crs.rows[i]; k < crs.rows[i + 1]; ++k) {
      dense[static_cast<size_t>(i) * n + crs.cols[k]] = crs.values[k];
    }
  }
  return same_to_rounding("Ceres residual blocks' Jacobian", dense, jac, n);
}

inline ::testing::AssertionResult derivatives_match(const AnyProblem& p,
                                                    const std::vector<double>& x,
                                                    const std::vector<double>& lambda,
                                                    double sigma = 1.0) {
  const int n = p.num_parameters(), m = p.num_residuals(), e = p.num_equalities();
  std::vector<double> r(m), jac(static_cast<size_t>(m) * n);
  if (!p.evaluate(x.data(), r.data(), jac.data()))
    return ::testing::AssertionFailure() << "evaluate";
  const VectorFn residuals = [&](const std::vector<double>& y, std::vector<double>& out) {
    p.evaluate(y.data(), out.data(), nullptr);
  };
  if (auto ok = matrices_match("residual Jacobian", jac, central_jacobian(residuals, x, m), n);
      !ok) {
    return ok;
  }
  // Values with and without derivatives come from the same code; the compiler may order the
  // double and the Jet instantiation's operations differently, which moves the last bits only.
  std::vector<double> r_plain(m);
  p.evaluate(x.data(), r_plain.data(), nullptr);
  for (int i = 0; i < m; ++i) {
    if (!(std::abs(r[i] - r_plain[i]) <= 1e-14 * (1.0 + std::abs(r[i])))) {
      return ::testing::AssertionFailure()
             << "residual " << i << ": Jet value " << r[i] << ", double value " << r_plain[i];
    }
  }

  if (e > 0) {
    std::vector<double> h(e), jh(static_cast<size_t>(e) * n);
    p.equalities(x.data(), h.data(), jh.data());
    const VectorFn eq = [&](const std::vector<double>& y, std::vector<double>& out) {
      p.equalities(y.data(), out.data(), nullptr);
    };
    if (auto ok = matrices_match("equality Jacobian", jh, central_jacobian(eq, x, e), n); !ok) {
      return ok;
    }
  }

  // Hessian of L = sigma ½‖r‖² + λᵀh against central differences of its gradient
  // sigma Jᵀr + Jhᵀλ (itself from the first-order Jets, checked above).
  const VectorFn gradient = [&](const std::vector<double>& y, std::vector<double>& g) {
    std::vector<double> ry(m), jy(static_cast<size_t>(m) * n), hy(e),
        jhy(static_cast<size_t>(e) * n);
    p.evaluate(y.data(), ry.data(), jy.data());
    if (e > 0) p.equalities(y.data(), hy.data(), jhy.data());
    for (int j = 0; j < n; ++j) {
      g[j] = 0.0;
      for (int i = 0; i < m; ++i) g[j] += sigma * jy[i * n + j] * ry[i];
      for (int i = 0; i < e; ++i) g[j] += jhy[i * n + j] * lambda[i];
    }
  };
  std::vector<double> hess(static_cast<size_t>(n) * n);
  if (!p.lagrangian_hessian(x.data(), sigma, lambda.data(), hess.data())) {
    return ::testing::AssertionFailure() << "lagrangian_hessian";
  }
  if (auto ok = matrices_match("Lagrangian Hessian", hess, central_jacobian(gradient, x, n), n);
      !ok) {
    return ok;
  }
  return sparse_matches_dense(p, x, lambda, sigma);
}

}  // namespace kinbench::testing

namespace kinbench::testing {

// The Ceres cost function (solvers/ceres_bridge.h: Ceres' view of the problem's own Jet
// evaluation) gives the same residuals and Jacobian as AnyProblem::evaluate, to rounding.
inline ::testing::AssertionResult ceres_cost_matches(const AnyProblem& p,
                                                     const std::vector<double>& x) {
  const int n = p.num_parameters(), m = p.num_residuals();
  std::unique_ptr<ceres::CostFunction> cost(new_cost_function(p));
  std::vector<double> r(m), jac(static_cast<size_t>(m) * n), rc(m), jc(static_cast<size_t>(m) * n);
  p.evaluate(x.data(), r.data(), jac.data());
  const double* params[] = {x.data()};
  double* jacobians[] = {jc.data()};
  if (!cost->Evaluate(params, rc.data(), jacobians)) {
    return ::testing::AssertionFailure() << "Ceres evaluation failed";
  }
  for (int i = 0; i < m; ++i) {
    if (std::abs(r[i] - rc[i]) > 1e-14 * (1.0 + std::abs(r[i]))) {
      return ::testing::AssertionFailure() << "residual " << i << ": " << r[i] << " vs " << rc[i];
    }
  }
  return matrices_match("Ceres Jacobian", jc, jac, n);
}

}  // namespace kinbench::testing
