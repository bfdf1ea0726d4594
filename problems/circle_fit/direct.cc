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

  // Step 1: the 2×2 scatter of the points between, perpendicular to the chord, in (e1, e2).
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (int i = 1; i + 1 < n; ++i) {
    const Eigen::Vector3d d = data.points.col(i) - f.mid;
    const Eigen::Vector2d p(d.dot(f.e1), d.dot(f.e2));
    scatter += p * p.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  const Eigen::Vector2d lambda = eig.eigenvalues();  // ascending
  if (!(lambda(1) - lambda(0) > 1e-12 * lambda(1))) {
    fit.reason =
        "the points between are spread evenly around the chord: no plane through it fits "
        "them better than another";
    return fit;
  }
  const Eigen::Vector2d w = eig.eigenvectors().col(0);
  const Eigen::Vector3d normal = (w(0) * f.e1 + w(1) * f.e2).normalized();
  f.e1 = normal;
  f.e2 = f.u.cross(normal);

  // Step 2: s by linear least squares in the plane.
  double num = 0.0, den = 0.0;
  const double h2 = f.half_chord * f.half_chord;
  for (int i = 1; i + 1 < n; ++i) {
    const Eigen::Vector3d d = data.points.col(i) - f.mid;
    const double x = d.dot(f.u), y = d.dot(f.e2);
    num += y * (x * x + y * y - h2);
    den += 2.0 * y * y;
  }
  if (!(den > 1e-24 * f.scale * f.scale * (n - 2))) {
    fit.reason = "every point between lies on the chord line";
    return fit;
  }
  fit.s = num / den;
  fit.frame = f;
  fit.circle = {f.mid + fit.s * f.e2, normal, std::sqrt(h2 + fit.s * fit.s)};
  fit.ok = true;
  return fit;
}

}  // namespace kinbench::circle
