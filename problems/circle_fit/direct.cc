#include "problems/circle_fit/direct.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>

namespace kinbench::circle {

ChordFrame chord_frame(const Data& data) {
  ChordFrame f;
  f.mid = 0.5 * (data.start() + data.end());
  f.u = (data.end() - data.start()).normalized();
  f.half_chord = 0.5 * (data.end() - data.start()).norm();
  f.e1 = f.u.unitOrthogonal();
  f.e2 = f.u.cross(f.e1);
  f.scale = data_scale(data);
  return f;
}

DirectFit direct_fit(const Data& data) {
  DirectFit fit;
  ChordFrame f = chord_frame(data);
  const int n = data.num_points();
  // Dimensionless coordinates relative to the chord's midpoint: the sums below are cubic in
  // the length unit and would overflow or underflow for extreme units otherwise.
  const double L = f.scale;
  auto local = [&](int i) { return Eigen::Vector3d((data.points.col(i) - f.mid) / L); };

  // Step 1: the 2×2 scatter of the points between, perpendicular to the chord, in (e1, e2).
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  Eigen::Vector2d farthest = Eigen::Vector2d::Zero();
  for (int i = 1; i + 1 < n; ++i) {
    const Eigen::Vector3d d = local(i);
    const Eigen::Vector2d p(d.dot(f.e1), d.dot(f.e2));
    scatter += p * p.transpose();
    if (p.squaredNorm() > farthest.squaredNorm()) farthest = p;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  const Eigen::Vector2d lambda = eig.eigenvalues();  // ascending
  Eigen::Vector2d w = eig.eigenvectors().col(0);
  if (!(lambda(1) - lambda(0) > 1e-12 * lambda(1))) {
    // Isotropic scatter: every plane through the chord fits equally well. Take the one through
    // the point between farthest from the chord line (deterministic, and exact for n = 3).
    w = Eigen::Vector2d(-farthest(1), farthest(0)).normalized();
  }
  const Eigen::Vector3d normal = (w(0) * f.e1 + w(1) * f.e2).normalized();
  f.e1 = normal;
  f.e2 = f.u.cross(normal);

  // Step 2: s by linear least squares in the plane (dimensionless: s / L).
  double num = 0.0, den = 0.0;
  const double eta = f.half_chord / L;
  for (int i = 1; i + 1 < n; ++i) {
    const Eigen::Vector3d d = local(i);
    const double x = d.dot(f.u), y = d.dot(f.e2);
    num += y * (x * x + y * y - eta * eta);
    den += 2.0 * y * y;
  }
  if (!(den > 1e-24 * (n - 2))) {
    fit.reason = "every point between lies on the chord line";
    return fit;
  }
  const double sigma = num / den;
  fit.s = sigma * L;
  fit.frame = f;
  fit.circle = {f.mid + fit.s * f.e2, normal, L * std::hypot(eta, sigma)};
  fit.ok = true;
  return fit;
}

}  // namespace kinbench::circle
