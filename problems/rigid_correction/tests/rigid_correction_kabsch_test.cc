// kabsch: the exact least-squares correction, checked against ground truths the tests build.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <iostream>

#include "bench/solve.h"
#include "problems/registry.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/metrics.h"
#include "problems/rigid_correction/model.h"

namespace kinbench::rigid {
namespace {

double f0_of(const Data& d, const Correction& c) { return compute_metrics(d, c).f0; }

TEST(Kabsch, NoiseFreeInstancesRecoverTheMotion) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const Data d = generate({.num_points = 3 + static_cast<int>(seed % 10),
                             .size = 2.0,
                             .rotation_deg = 9.0 * static_cast<double>(seed),
                             .translation = 3.0,
                             .noise = 0.0,
                             .seed = seed});
    const Correction c = kabsch_correction(d);
    // Exact data: only rounding separates the fit from the truth (||R|| = 1, |t| = 3).
    EXPECT_LT((c.motion.R - d.truth->R).cwiseAbs().maxCoeff(), 1e-12) << "seed " << seed;
    EXPECT_LT((c.motion.t - d.truth->t).cwiseAbs().maxCoeff(), 1e-12) << "seed " << seed;
    EXPECT_LT((c.pose1 - d.pose1).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_NEAR(c.motion.R.determinant(), 1.0, 1e-14);
    EXPECT_EQ(c.motion.rank, d.num_points() == 3 ? 2 : 3);  // three points are coplanar
  }
}

// At the optimum F0 = ½ Σ |R X1 + t − X2|² (the midpoint identity of kabsch.h), and no
// perturbation of the rotation lowers it.
// The truth metrics: zero to rounding on noise-free data (the optimum is the truth). With noise
// σ = 0.01 on every coordinate of both poses, a corrected point is the mean of two measurements
// of its body point, so its error is about σ/√2 per coordinate, σ √(3/2) = 0.0122 in RMS over
// the three, plus the fitted motion's own error (measured mean over 50 seeds: 0.0129); the
// rotation's error is about σ / (RMS radius √n) rad per axis, 0.5° for 12 points in a unit
// cube (measured mean angle: 1.0°).
TEST(Kabsch, TruthMetricsAreEstimationAccuracy) {
  const Data exact = generate({.num_points = 12, .noise = 0.0, .seed = 4});
  const Metrics m0 = compute_metrics(exact, kabsch_correction(exact));
  EXPECT_LT(m0.point_error, 1e-14);
  EXPECT_LT(m0.rotation_error_deg, 1e-12);
  double point = 0.0, rotation = 0.0;
  for (std::uint64_t seed = 1; seed <= 50; ++seed) {
    const Data noisy = generate({.num_points = 12, .noise = 0.01, .seed = seed});
    const Metrics m = compute_metrics(noisy, kabsch_correction(noisy));
    point += m.point_error / 50;
    rotation += m.rotation_error_deg / 50;
  }
  std::cout << "12 markers, sigma 0.01: mean point_error " << point << ", mean rotation_error_deg "
            << rotation << "\n";
  EXPECT_GT(point, 0.7 * 0.01 * std::sqrt(1.5));
  EXPECT_LT(point, 1.1 * 0.01 * std::sqrt(1.5));
  EXPECT_GT(rotation, 0.1);
  EXPECT_LT(rotation, 2.0);
  Data no_truth = exact;
  no_truth.truth.reset();
  EXPECT_TRUE(std::isnan(compute_metrics(no_truth, kabsch_correction(no_truth)).point_error));
  // They reach the outcome (and so the CSV) like every metric.
  const auto names = as_list(compute_metrics(exact, kabsch_correction(exact)));
  EXPECT_EQ(names.size(), metric_names().size());
  for (size_t i = 0; i < names.size(); ++i) EXPECT_EQ(names[i].first, metric_names()[i]);
}

// Beyond 2000 points the distance mismatch pairs every point with 256 spread partners (O(n)):
// a lower bound of the all-pairs maximum that still sees one point moved off the rigid body.
// Before (issue #12): all pairs, 54 s for 1e5 markers.
TEST(Kabsch, DistanceMismatchOfLargeBodiesIsSampledAndStillSeesADefect) {
  const Data d = generate({.num_points = 3000, .noise = 0.0, .seed = 2});
  Correction c = kabsch_correction(d);
  EXPECT_LT(compute_metrics(d, c).max_distance_mismatch, 1e-12);
  c.pose2.col(1234) += Eigen::Vector3d(1e-3, 0.0, 0.0);
  const double sampled = compute_metrics(d, c).max_distance_mismatch;
  double all = 0.0;
  for (int j = 0; j < 3000; ++j) {
    all = std::max(all, std::abs((c.pose1.col(1234) - c.pose1.col(j)).norm() -
                                 (c.pose2.col(1234) - c.pose2.col(j)).norm()));
  }
  EXPECT_LE(sampled, all);
  EXPECT_GT(sampled, 0.9 * all);  // 256 partners spread over a cube: one near the worst
}

// Noise-free bodies 1e9 sizes from the origin: the coordinates carry the body to only about
// 2e-7 of its size, so exact answers miss rigidity by that much and F0 is rounding of order
// 1e-11. The rigidity tolerance and the objective floor include the coordinates' rounding
// (verdict.h, rounding_floor): kabsch and the backends stay `ok` (measured without it: all
// three `wrong_solution`, not rigid).
TEST(Kabsch, NoiseFreeBodiesFarFromTheOriginAreOk) {
  Data d = generate({.num_points = 8, .noise = 0.0, .seed = 9});
  d.pose1.colwise() += Eigen::Vector3d(1e9, 2e8, -4e8);
  d.pose2.colwise() += Eigen::Vector3d(1e9, 2e8, -4e8);
  d.truth.reset();
  const auto inst = find_problem("rigid_correction")->from_json(to_json(d));
  for (const char* solver : {"kabsch", "ceres", "ipopt"}) {
    const Outcome o = solve(*inst, solver, "reduced", {});
    EXPECT_EQ(o.result.status, Status::kOk) << solver << ": " << o.result.reason;
  }
}

TEST(Kabsch, NoisyOptimumSatisfiesTheMidpointIdentityAndIsALocalMinimum) {
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const Data d = generate({.num_points = 8, .noise = 0.05, .seed = seed});
    const Correction c = kabsch_correction(d);
    const double half =
        0.5 * ((c.motion.R * d.pose1).colwise() + c.motion.t - d.pose2).squaredNorm();
    const double f0 = f0_of(d, c);
    EXPECT_NEAR(f0, half, 1e-13 * f0);
    for (int axis = 0; axis < 3; ++axis) {
      for (double step : {-1e-4, 1e-4}) {
        const Eigen::Matrix3d dR =
            Eigen::AngleAxisd(step, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
        Correction moved;
        moved.motion.R = dR * c.motion.R;
        moved.motion.t = d.pose2.rowwise().mean() - moved.motion.R * d.pose1.rowwise().mean();
        moved.pose2 = 0.5 * (((moved.motion.R * d.pose1).colwise() + moved.motion.t) + d.pose2);
        moved.pose1 = moved.motion.R.transpose() * (moved.pose2.colwise() - moved.motion.t);
        EXPECT_GT(f0_of(d, moved), f0);
      }
    }
    // Nor does moving the translation away from t = c2 − R c1.
    for (int axis = 0; axis < 3; ++axis) {
      Correction moved;
      moved.motion.R = c.motion.R;
      moved.motion.t = c.motion.t + 1e-4 * Eigen::Vector3d::Unit(axis);
      moved.pose2 = 0.5 * (((moved.motion.R * d.pose1).colwise() + moved.motion.t) + d.pose2);
      moved.pose1 = moved.motion.R.transpose() * (moved.pose2.colwise() - moved.motion.t);
      EXPECT_GT(f0_of(d, moved), f0);
    }
  }
}

TEST(Kabsch, HalfTurnIsRecovered) {
  for (const Eigen::Vector3d& axis :
       {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(Eigen::Vector3d(1, 2, -2) / 3.0)}) {
    Data d = generate({.num_points = 5, .noise = 0.0, .seed = 7});
    d.truth->R = Eigen::AngleAxisd(M_PI, axis).toRotationMatrix();
    d.pose2 = (d.truth->R * d.pose1).colwise() + d.truth->t;
    const Correction c = kabsch_correction(d);
    EXPECT_LT((c.motion.R - d.truth->R).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT(f0_of(d, c), 1e-24);
  }
}

// A mirrored body: the best *proper* rotation, not the reflection. Body = ±a e1, ±b e2, ±c e3
// with a > b > c, pose 2 = pose 1 mirrored in z. Then H = diag(2a², 2b², −2c²) and the best
// rotation maximises tr(R H) over SO(3): R = I (α + β − γ beats every other signed diagonal),
// so F0 = ½ Σ |X1 − X2|² = ½ · 2 · (2c)² = 4 c².
TEST(Kabsch, ReflectedInputGetsTheBestProperRotation) {
  const double a = 3.0, b = 2.0, c = 0.5;
  Data d;
  d.pose1.resize(3, 6);
  d.pose1 << a, -a, 0, 0, 0, 0,  //
      0, 0, b, -b, 0, 0,         //
      0, 0, 0, 0, c, -c;
  d.pose2 = Eigen::Vector3d(1, 1, -1).asDiagonal() * d.pose1;
  const Correction k = kabsch_correction(d);
  EXPECT_NEAR(k.motion.R.determinant(), 1.0, 1e-14);
  EXPECT_LT((k.motion.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(f0_of(d, k), 4 * c * c, 1e-12);
}

// Collinear points: the rotation about the line is free (rank 1), the corrected points are
// not. Their unique values: the 1-D problem along the line, which for equal-direction data
// (pose 2 = pose 1 rotated, noise only along the line) is the midpoint of the two position
// sets after the best 1-D shift — constructed here with a known answer.
TEST(Kabsch, CollinearPointsGiveUniqueCorrectedPoints) {
  Data d;
  d.pose1.resize(3, 4);
  d.pose1 << 0, 1, 2, 4, 0, 0, 0, 0, 0, 0, 0, 0;  // on the x axis
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0, 0, 1)).toRotationMatrix();
  // Pose 2: the same line rotated, positions along it perturbed by e (sum zero).
  const Eigen::Vector4d e(0.01, -0.02, 0.03, -0.02);
  Eigen::Matrix3Xd along(3, 4);
  along << 0 + e(0), 1 + e(1), 2 + e(2), 4 + e(3), 0, 0, 0, 0, 0, 0, 0, 0;
  d.pose2 = (R * along).colwise() + Eigen::Vector3d(5, 6, 7);
  const Correction k = kabsch_correction(d);
  EXPECT_EQ(k.motion.rank, 1);
  // Best 1-D fit: positions s_i vs s_i + e_i with Σ e = 0: no shift; corrected = s_i + e_i / 2.
  for (int i = 0; i < 4; ++i) {
    const double s = d.pose1(0, i) + e(i) / 2;
    EXPECT_NEAR(k.pose1(0, i), s, 1e-12);
    EXPECT_NEAR(k.pose1(1, i), 0.0, 1e-12);
    EXPECT_NEAR(k.pose1(2, i), 0.0, 1e-12);
    const Eigen::Vector3d want2 = R * Eigen::Vector3d(s, 0, 0) + Eigen::Vector3d(5, 6, 7);
    EXPECT_LT((k.pose2.col(i) - want2).norm(), 1e-12);
  }
}

TEST(Kabsch, PlanarBodyHasRankTwoAndAUniqueRotation) {
  Data d = generate({.num_points = 3, .noise = 0.0, .seed = 11});
  const Correction k = kabsch_correction(d);
  EXPECT_EQ(k.motion.rank, 2);
  EXPECT_LT((k.motion.R - d.truth->R).cwiseAbs().maxCoeff(), 1e-12);
}

Eigen::VectorXd shape_of(const Eigen::Matrix3Xd& points, const std::array<int, 3>& anchors) {
  const int n = static_cast<int>(points.cols());
  Eigen::VectorXd g(3 * n - 6);
  body_shape(points.data(), n, anchors, g.data());
  return g;
}

// body_shape (the equalities of `constrained`) is what makes them globally rigid: it is
// invariant under proper motions, it tells a body from its mirror image and from a body whose
// one point is mirrored in the anchor plane (which anchor distances alone cannot), and its
// Jacobian has full row rank 3n − 6 (the body's internal degrees of freedom), coplanar bodies
// included.
TEST(BodyShape, InvariantUnderMotionsAndTellsMirrorsApart) {
  for (int n : {3, 4, 7, 20}) {
    const Data d = generate({.num_points = n, .seed = static_cast<std::uint64_t>(n)});
    const Anchors anchors = choose_anchors(d.pose1);
    ASSERT_GT(anchors.height, 0.0);
    const Eigen::VectorXd g = shape_of(d.pose1, anchors.index);
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(2.1, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
    const Eigen::Matrix3Xd moved = (R * d.pose1).colwise() + Eigen::Vector3d(3, -1, 7);
    // The shape is of order one (the cube of edge 1); rounding of a few ulps.
    EXPECT_LT((shape_of(moved, anchors.index) - g).cwiseAbs().maxCoeff(), 1e-13) << "n " << n;
    // A reflection (x -> -x) keeps every distance but not the shape: e3 turns over, so every
    // point off the anchor plane changes its e3 coordinate's sign.
    if (n == 3) continue;  // a triangle is its own mirror image (up to a proper motion)
    Eigen::Matrix3Xd mirrored = d.pose1;
    mirrored.row(0) *= -1.0;
    EXPECT_GT((shape_of(mirrored, anchors.index) - g).cwiseAbs().maxCoeff(), 1e-3) << "n " << n;
    // One point mirrored in the anchor plane: the same distances to a, b and c.
    {
      int p = 0;
      while (std::find(anchors.index.begin(), anchors.index.end(), p) != anchors.index.end()) ++p;
      const Eigen::Vector3d a = d.pose1.col(anchors.index[0]);
      const Eigen::Vector3d e3 =
          (d.pose1.col(anchors.index[1]) - a).cross(d.pose1.col(anchors.index[2]) - a).normalized();
      Eigen::Matrix3Xd flipped = d.pose1;
      flipped.col(p) -= 2.0 * (d.pose1.col(p) - a).dot(e3) * e3;
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR((flipped.col(p) - d.pose1.col(anchors.index[k])).norm(),
                    (d.pose1.col(p) - d.pose1.col(anchors.index[k])).norm(), 1e-12);
      }
      EXPECT_GT((shape_of(flipped, anchors.index) - g).cwiseAbs().maxCoeff(), 1e-6) << "n " << n;
    }
  }
}

TEST(BodyShape, JacobianHasFullRankEvenForCoplanarBodies) {
  for (int n : {3, 4, 7, 20}) {
    for (bool coplanar : {false, true}) {
      Data d = generate({.num_points = n, .seed = static_cast<std::uint64_t>(n)});
      if (coplanar) d.pose1.row(2).setZero();
      const Anchors anchors = choose_anchors(d.pose1);
      // Central differences of a smooth function of order one: step 1e-6, error ~1e-10.
      Eigen::MatrixXd J(3 * n - 6, 3 * n);
      for (int c = 0; c < 3 * n; ++c) {
        Eigen::Matrix3Xd plus = d.pose1, minus = d.pose1;
        plus.data()[c] += 1e-6;
        minus.data()[c] -= 1e-6;
        J.col(c) = (shape_of(plus, anchors.index) - shape_of(minus, anchors.index)) / 2e-6;
      }
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(J);
      svd.setThreshold(1e-6);
      EXPECT_EQ(svd.rank(), 3 * n - 6) << "n = " << n << (coplanar ? " coplanar" : "");
    }
  }
}

}  // namespace
}  // namespace kinbench::rigid
