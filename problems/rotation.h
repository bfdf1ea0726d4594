// Rotation matrix <-> rotation vector (axis × angle) in double, for decoding and encoding
// answers; the residual models rotate with rotate_by_rotation_vector (geometry.h).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace kinbench {

inline Eigen::Matrix3d rotation_matrix(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (!(angle > 0.0)) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// The rotation vector of a proper rotation, angle in [0, π].
inline Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

// The Cayley (Gibbs) vector tan(θ/2)·axis of a proper rotation: infinite at a half turn.
inline Eigen::Vector3d cayley_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return std::tan(aa.angle() / 2.0) * aa.axis();
}

}  // namespace kinbench
