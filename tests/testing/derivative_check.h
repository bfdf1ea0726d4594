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

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <sstream>
#include <vector>

#include "core/problem.h"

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
  return matrices_match("Lagrangian Hessian", hess, central_jacobian(gradient, x, n), n);
}

}  // namespace kinbench::testing

namespace kinbench::testing {

// The Ceres cost function (Ceres's own Jets on the same model) gives the same residuals and
// Jacobian as AnyProblem::evaluate, to rounding.
inline ::testing::AssertionResult ceres_cost_matches(const AnyProblem& p,
                                                     const std::vector<double>& x) {
  const int n = p.num_parameters(), m = p.num_residuals();
  std::unique_ptr<ceres::CostFunction> cost(p.new_cost_function());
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
