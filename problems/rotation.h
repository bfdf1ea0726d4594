// Rotation matrix <-> rotation vector (axis × angle) in double, for decoding and encoding
// answers; the residual models rotate with rotate_by_rotation_vector (geometry.h).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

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

}  // namespace kinbench
