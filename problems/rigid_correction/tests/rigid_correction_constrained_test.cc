// rigid_correction `constrained` (Suh's NLLS: all corrected points subject to rigidity) is
// globally rigid: its 3n − 6 equalities (model.h, body_shape) hold exactly for the rigid pairs,
// so the constrained optimum is kabsch's. The former equalities (distances to three anchors)
// also admitted each point's mirror image in the anchor plane: issue #11 measured ipopt and
// nlopt ending *below* kabsch's F0 at such non-rigid pairs on 19 of 60 random bodies.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <iostream>
#include <random>

#include "bench/solve.h"
#include "problems/registry.h"
#include "problems/rigid_correction/instances.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/metrics.h"
#include "problems/rigid_correction/model.h"
#include "tests/testing/derivative_check.h"
#include "tests/testing/outcomes.h"

namespace kinbench::rigid {
namespace {

enum class Body { kGeneral, kNearAnchorPlane, kCoplanar };

// A body of n points in a unit cube, measured in two poses with Gaussian noise. kNearAnchorPlane
// puts every other point within 1e-3 of the anchor plane (of the noise-free body), kCoplanar
// puts the whole body in one plane (the measurements are not, by the noise).
Data make_body(int n, Body kind, double noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::normal_distribution<double> gauss(0.0, 1.0);
  Eigen::Matrix3Xd body(3, n);
  for (int i = 0; i < n; ++i) body.col(i) << u(rng), u(rng), kind == Body::kCoplanar ? 0.0 : u(rng);
  if (kind == Body::kNearAnchorPlane) {
    const Anchors anchors = choose_anchors(body);
    const Eigen::Vector3d a = body.col(anchors.index[0]);
    const Eigen::Vector3d e3 =
        (body.col(anchors.index[1]) - a).cross(body.col(anchors.index[2]) - a).normalized();
    for (int i = 0; i < n; ++i) {
      if (i == anchors.index[0] || i == anchors.index[1] || i == anchors.index[2]) continue;
      body.col(i) += (2e-3 * u(rng) - (body.col(i) - a).dot(e3)) * e3;  // |height| <= 1e-3
    }
  }
  const Eigen::Vector3d axis = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(3.0 * u(rng) + 1.5, axis).toRotationMatrix();
  const Eigen::Vector3d t(2.0 * u(rng), 2.0 * u(rng), 2.0 * u(rng));
  Data d;
  d.name = "body";
  d.pose1 = body;
  d.pose2 = (R * body).colwise() + t;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      d.pose1(k, i) += noise * gauss(rng);
      d.pose2(k, i) += noise * gauss(rng);
    }
  }
  return d;
}

// 1002 seeded bodies, 4–12 markers, noise 0.01–0.05 of the cube: ipopt and nlopt (SLSQP)
// on `constrained`, from the default start (the measured points), reach kabsch's optimum to
// the verdict's target (objective gap <= 1e-6) and are rigid. A third of the bodies have
// their other points within 1e-3 of the anchor plane, a third are coplanar: the shape
// coordinates' Jacobian keeps full rank there (a point's height over the plane is just a small
// coordinate), unlike distance equalities, whose Jacobian loses rank on a coplanar body.
class ConstrainedBackend : public ::testing::TestWithParam<std::string> {};

TEST_P(ConstrainedBackend, ReachesTheKabschOptimumOnAThousandBodies) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  int bodies = 0, not_ok = 0;
  for (std::uint64_t seed = 1; seed <= 1002; ++seed) {
    const Body kind = static_cast<Body>(seed % 3);
    const int n = 4 + static_cast<int>(seed % 9);
    const double noise = 0.01 + 0.04 * static_cast<double>((seed * 7) % 11) / 10.0;
    const auto instance = entry.from_json(to_json(make_body(n, kind, noise, seed)));
    ++bodies;
    const Outcome o = solve(*instance, GetParam(), "constrained", SolveOptions{});
    if (o.result.status != Status::kOk) {
      ++not_ok;
      ADD_FAILURE() << GetParam() << " seed " << seed << " n " << n << " kind "
                    << static_cast<int>(kind) << ": " << to_string(o.result.status) << ": "
                    << o.result.reason << " / " << o.result.raw_status;
      continue;
    }
    EXPECT_LE(std::abs(testing::metric(o, "objective_gap")), 1e-6) << seed;
    EXPECT_LE(testing::metric(o, "max_distance_mismatch"), 1e-8) << seed;
  }
  std::cout << GetParam() << " on constrained: " << bodies - not_ok << " of " << bodies
            << " bodies ok\n";
}

INSTANTIATE_TEST_SUITE_P(IpoptAndNlopt, ConstrainedBackend, ::testing::Values("ipopt", "nlopt"));

// Collinear points have no anchor plane: `constrained` declines with the reason, `reduced`
// still solves them.
TEST(RigidConstrained, CollinearPointsAreSkippedWithTheReason) {
  Data d = make_body(5, Body::kGeneral, 0.0, 7);
  for (int i = 0; i < 5; ++i) d.pose1.col(i) = Eigen::Vector3d(i, 2.0 * i, -i) * 0.1;
  d.pose2 = (d.pose1.colwise() + Eigen::Vector3d(1, 0, 0));
  const auto instance = find_problem("rigid_correction")->from_json(to_json(d));
  const Outcome o = solve(*instance, "ipopt", "constrained", SolveOptions{});
  EXPECT_EQ(o.result.status, Status::kSkipped);
  EXPECT_NE(o.result.reason.find("collinear"), std::string::npos) << o.result.reason;
  EXPECT_EQ(solve(*instance, "ceres", "reduced", SolveOptions{}).result.status, Status::kOk);
}

// The equalities' Jet Jacobian and the exact Lagrangian Hessian (nested Jets) against central
// differences, on a general and on a coplanar body.
TEST(RigidConstrained, DerivativesMatchCentralDifferences) {
  for (Body kind : {Body::kGeneral, Body::kCoplanar}) {
    const auto instance =
        find_problem("rigid_correction")->from_json(to_json(make_body(6, kind, 0.02, 3)));
    const auto p = instance->formulation("constrained");
    std::vector<double> x = p->initial_guess();
    for (size_t i = 0; i < x.size(); ++i) x[i] += 0.01 * std::sin(1.0 + static_cast<double>(i));
    std::vector<double> lambda(p->num_equalities());
    for (size_t j = 0; j < lambda.size(); ++j) lambda[j] = 0.3 * std::cos(static_cast<double>(j));
    EXPECT_TRUE(testing::derivatives_match(*p, x, lambda)) << static_cast<int>(kind);
  }
}

// The verdict's polish formulation (the motion alone, the points eliminated).
TEST(RigidMotion, DerivativesMatchCentralDifferencesAndF0IsLSquaredNormSquared) {
  const Data d = make_body(7, Body::kGeneral, 0.02, 11);
  const Normalization norm = Normalization::of(d);
  const auto p = make_problem("motion", MotionFormulation{7, norm.flatten(d.pose1, norm.center1),
                                                          norm.flatten(d.pose2, norm.center2)});
  for (double angle : {0.0, 0.05, 2.0}) {
    std::vector<double> x = {0.48 * angle, -0.6 * angle, 0.64 * angle, 0.1, -0.2, 0.05};
    EXPECT_TRUE(testing::derivatives_match(*p, x, {})) << "angle " << angle;
  }
  // At kabsch's motion, L² ‖r‖² is kabsch's F0 (the midpoints are the best points).
  const Correction k = kabsch_correction(d);
  const Eigen::AngleAxisd aa(k.motion.R);
  const Eigen::Vector3d w = aa.angle() * aa.axis();
  const Eigen::Vector3d t = (k.motion.t + k.motion.R * norm.center1 - norm.center2) / norm.scale;
  const std::vector<double> x = {w(0), w(1), w(2), t(0), t(1), t(2)};
  EXPECT_NEAR(2.0 * p->cost(x.data()) * norm.scale * norm.scale, correction_f0(d, k),
              1e-12 * correction_f0(d, k));
}

}  // namespace
}  // namespace kinbench::rigid
