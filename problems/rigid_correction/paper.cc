#include "problems/rigid_correction/paper.h"

#include <Eigen/Core>
#include <Eigen/LU>
#include <cmath>

namespace kinbench::rigid {
namespace {

// Step 1: origin at point A, x along AB, y along the part of AC perpendicular to AB.
struct PlaneFrame {
  Eigen::Vector3d origin, ux, uy;
  Eigen::Matrix<double, 2, 3> planar;  // (x, y) of A, B, C
};

bool make_frame(const Eigen::Matrix3Xd& p, PlaneFrame* f, std::string* why) {
  f->origin = p.col(0);
  const Eigen::Vector3d ab = p.col(1) - p.col(0), ac = p.col(2) - p.col(0);
  const double size = std::max(ab.norm(), ac.norm());
  if (ab.norm() <= 1e-9 * size || size == 0.0) {
    *why = "points 1 and 2 coincide: the paper's plane frame is undefined";
    return false;
  }
  f->ux = ab / ab.norm();
  const double along = ac.dot(f->ux);
  const Eigen::Vector3d perp = ac - along * f->ux;
  if (perp.norm() <= 1e-9 * size) {
    *why = "the three points are collinear: the paper's plane frame is undefined";
    return false;
  }
  f->uy = perp / perp.norm();
  f->planar << 0.0, ab.norm(), along, 0.0, 0.0, perp.norm();
  return true;
}

Eigen::Matrix3Xd to_space(const PlaneFrame& f, const Eigen::Matrix<double, 2, 3>& planar) {
  Eigen::Matrix3Xd out(3, 3);
  for (int i = 0; i < 3; ++i) out.col(i) = f.origin + planar(0, i) * f.ux + planar(1, i) * f.uy;
  return out;
}

}  // namespace

PaperOutcome paper_correction(const Data& data, const PaperReading& reading) {
  PaperOutcome out;
  if (data.num_points() != 3) {
    out.reason = "the paper's closed form is for exactly 3 points, this instance has " +
                 std::to_string(data.num_points());
    return out;
  }
  PlaneFrame f1, f2;
  if (!make_frame(data.pose1, &f1, &out.reason) || !make_frame(data.pose2, &f2, &out.reason)) {
    return out;
  }
  const auto& m1 = f1.planar;
  const auto& m2 = f2.planar;

  // Step 2, Eq. 10 (SL over pose 2: see paper.h).
  const double sx1 = m1.row(0).sum(), sy1 = m1.row(1).sum();
  const double sx2 = m2.row(0).sum(), sy2 = m2.row(1).sum();
  double ct = 0.0, sl = 0.0;
  for (int i = 0; i < 3; ++i) {
    ct += m1(1, i) * m2(0, i) - m1(0, i) * m2(1, i);
    const auto& s = reading.sl_over_pose1 ? m1 : m2;
    sl += s(0, i) * s(0, i) + s(1, i) * s(1, i);
  }
  const double theta = (ct + (sy2 * sx1 - sx2 * sy1) / 3.0) / (sl - (sy2 * sy2 + sx2 * sx2) / 3.0);
  const double dx = (sx1 - sx2 + sy2 * theta) / 3.0;
  const double dy = (sy1 - sy2 - sx2 * theta) / 3.0;
  const Eigen::Vector2d shift(dx, dy);

  Eigen::Matrix2d linear, exact;  // the rotation parts of Eq. 6 and Eq. 5
  linear << 1.0, -theta, theta, 1.0;
  exact << std::cos(theta), -std::sin(theta), std::sin(theta), std::cos(theta);
  // Step 3: the linearised displacement of Eq. 6.
  const Eigen::Matrix2d& step3 = reading.exact_step3 ? exact : linear;
  const Eigen::Matrix<double, 2, 3> moved = (step3 * m2).colwise() + shift;
  // Step 4: midpoints.
  const Eigen::Matrix<double, 2, 3> mid = 0.5 * (m1 + moved);
  // Step 5: the exact inverse of Eq. 5.
  const Eigen::Matrix2d step5_inverse =
      reading.linear_step5 ? Eigen::Matrix2d(linear.inverse()) : Eigen::Matrix2d(exact.transpose());
  const Eigen::Matrix<double, 2, 3> back = step5_inverse * (mid.colwise() - shift);
  // Step 6.
  out.correction.pose1 = to_space(f1, mid);
  out.correction.pose2 = to_space(f2, back);
  // The two corrected triangles are congruent (Step 5 is an exact rigid motion), so this fit
  // is exact; it expresses the paper's displacement as a 3-D rotation and translation.
  out.correction.motion = fit_rigid_transform(out.correction.pose1, out.correction.pose2);
  out.theta = theta;
  out.dx = dx;
  out.dy = dy;
  out.ok = true;
  return out;
}

}  // namespace kinbench::rigid
