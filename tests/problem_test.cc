// The residual-model contract: Jet evaluation, nested-Jet Hessians, the Ceres adapter and the
// rotation helper, checked against closed forms.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "core/model_problem.h"
#include "problems/geometry.h"
#include "tests/testing/derivative_check.h"

namespace kinbench {
namespace {

// r = [10 (x1 − x0²), 1 − x0] (Rosenbrock), h = x0² + x1² − 1.
struct Rosenbrock {
  int num_parameters() const { return 2; }
  int num_residuals() const { return 2; }
  int num_equalities() const { return 1; }
  template <class T>
  bool residuals(const T* x, T* r) const {
    r[0] = lift<T>(10.0) * (x[1] - x[0] * x[0]);
    r[1] = lift<T>(1.0) - x[0];
    return true;
  }
  template <class T>
  bool equalities(const T* x, T* h) const {
    h[0] = x[0] * x[0] + x[1] * x[1] - lift<T>(1.0);
    return true;
  }
  void initial_guess(double* x) const { x[0] = -1.2, x[1] = 1.0; }
};

TEST(ModelProblem, SizesTraitsAndInitialGuess) {
  const auto p = make_problem("rosenbrock", Rosenbrock{});
  EXPECT_EQ(p->name(), "rosenbrock");
  EXPECT_EQ(p->num_parameters(), 2);
  EXPECT_EQ(p->num_equalities(), 1);
  EXPECT_TRUE(p->traits().has_equalities);
  EXPECT_FALSE(p->has_bounds());
  EXPECT_EQ(p->initial_guess(), (std::vector<double>{-1.2, 1.0}));
  EXPECT_TRUE(std::isinf(p->lower_bounds()[0]));
}

TEST(ModelProblem, JacobianEqualsAnalytic) {
  const auto p = make_problem("rosenbrock", Rosenbrock{});
  const double x[] = {0.3, -0.7};
  double r[2], J[4], h[1], Jh[2];
  ASSERT_TRUE(p->evaluate(x, r, J));
  ASSERT_TRUE(p->equalities(x, h, Jh));
  // dr0/dx = [−20 x0, 10], dr1/dx = [−1, 0], dh/dx = [2 x0, 2 x1]: exact in floating point.
  EXPECT_EQ(J[0], -20.0 * x[0]);
  EXPECT_EQ(J[1], 10.0);
  EXPECT_EQ(J[2], -1.0);
  EXPECT_EQ(J[3], 0.0);
  EXPECT_DOUBLE_EQ(Jh[0], 2 * x[0]);
  EXPECT_DOUBLE_EQ(Jh[1], 2 * x[1]);
  EXPECT_DOUBLE_EQ(p->cost(x), 0.5 * (r[0] * r[0] + r[1] * r[1]));
}

TEST(ModelProblem, LagrangianHessianEqualsAnalytic) {
  const auto p = make_problem("rosenbrock", Rosenbrock{});
  const double x[] = {0.3, -0.7}, sigma = 0.5, lambda[] = {1.7};
  double H[4];
  ASSERT_TRUE(p->lagrangian_hessian(x, sigma, lambda, H));
  // L = sigma (50 (x1 − x0²)² + ½ (1 − x0)²) + λ (x0² + x1² − 1):
  //   L_00 = sigma (−200 (x1 − x0²) + 400 x0² + 1) + 2 λ,  L_01 = −200 sigma x0,
  //   L_11 = 100 sigma + 2 λ.
  const double l00 =
      sigma * (-200.0 * (x[1] - x[0] * x[0]) + 400.0 * x[0] * x[0] + 1.0) + 2 * lambda[0];
  EXPECT_NEAR(H[0], l00, 1e-12 * std::abs(l00));
  EXPECT_NEAR(H[1], -200.0 * sigma * x[0], 1e-12);
  EXPECT_NEAR(H[3], 100.0 * sigma + 2 * lambda[0], 1e-12);
}

// A model with more parameters than one Jet pass carries exercises the striding.
struct Coupled {
  int n;
  int num_parameters() const { return n; }
  int num_residuals() const { return n + 1; }
  template <class T>
  bool residuals(const T* x, T* r) const {
    using std::sin;
    T sum = lift<T>(0.0);
    for (int i = 0; i < n; ++i) {
      r[i] = sin(x[i]) * x[(i + 1) % n] - lift<T>(0.1 * i);
      sum += x[i] * x[i];
    }
    r[n] = sum;
    return true;
  }
};

TEST(ModelProblem, StridedJacobianAndHessianMatchCentralDifferences) {
  for (int n : {1, kJetStride - 1, kJetStride, kJetStride + 1, 3 * kJetStride + 2}) {
    const auto p = make_problem("coupled", Coupled{n});
    std::vector<double> x(n);
    for (int i = 0; i < n; ++i) x[i] = 0.3 + 0.1 * i;
    EXPECT_TRUE(testing::derivatives_match(*p, x, {}, 0.7)) << "n = " << n;
    EXPECT_TRUE(testing::ceres_cost_matches(*p, x)) << "n = " << n;
  }
}

TEST(Rotation, MatchesEigenAngleAxisFromTinyToLargeAngles) {
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const double p[] = {0.7, -1.1, 2.3};
  for (double angle : {0.0, 1e-12, 1e-6, 1e-3, 0.05, 0.0999, 0.1001, 1.0, 3.0, M_PI}) {
    const Eigen::Vector3d w = angle * axis;
    double out[3];
    rotate_by_rotation_vector(w.data(), p, out);
    const Eigen::Vector3d want = Eigen::AngleAxisd(angle, axis) * Eigen::Vector3d(p[0], p[1], p[2]);
    for (int i = 0; i < 3; ++i)  // Both are Rodrigues in double: a few ulps of |p| = 2.7 apart.
      EXPECT_NEAR(out[i], want(i), 2e-15) << "angle " << angle;
  }
}

// The rotation's first and second derivatives near and at zero (the Taylor branch) and across
// the branch switch match central differences.
struct RotatePoint {
  int num_parameters() const { return 3; }
  int num_residuals() const { return 3; }
  template <class T>
  bool residuals(const T* w, T* r) const {
    const T p[3] = {lift<T>(0.7), lift<T>(-1.1), lift<T>(2.3)};
    rotate_by_rotation_vector(w, p, r);
    return true;
  }
};

TEST(Rotation, DerivativesMatchCentralDifferencesAtAndAwayFromZero) {
  const auto p = make_problem("rotate", RotatePoint{});
  for (double angle : {0.0, 1e-4, 0.09, 0.11, 1.0, 3.0}) {
    const std::vector<double> w = {angle * 0.6, -angle * 0.8, 0.0};
    EXPECT_TRUE(testing::derivatives_match(*p, w, {})) << "angle " << angle;
  }
}

}  // namespace
}  // namespace kinbench
