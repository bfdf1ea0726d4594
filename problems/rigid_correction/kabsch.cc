#include "problems/rigid_correction/kabsch.h"

#include <Eigen/LU>
#include <Eigen/SVD>

namespace kinbench::rigid {

RigidTransform fit_rigid_transform(const Eigen::Matrix3Xd& P, const Eigen::Matrix3Xd& Q) {
  const Eigen::Vector3d cp = P.rowwise().mean(), cq = Q.rowwise().mean();
  const Eigen::Matrix3d H = (P.colwise() - cp) * (Q.colwise() - cq).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  Eigen::Vector3d d(1.0, 1.0, (V * U.transpose()).determinant() < 0.0 ? -1.0 : 1.0);
  RigidTransform fit;
  fit.R = V * d.asDiagonal() * U.transpose();
  fit.t = cq - fit.R * cp;
  // Singular values below 1e-10 of the largest are rounding noise of an exactly planar or
  // collinear configuration (H is a product of centred coordinates, so relative size is
  // scale-free).
  const Eigen::Vector3d s = svd.singularValues();
  fit.rank = 0;
  for (int i = 0; i < 3; ++i) fit.rank += s(i) > 1e-10 * s(0) ? 1 : 0;
  return fit;
}

Correction kabsch_correction(const Data& data) {
  Correction c;
  c.motion = fit_rigid_transform(data.pose1, data.pose2);
  const auto& [R, t, rank] = c.motion;
  c.pose2 = 0.5 * (((R * data.pose1).colwise() + t) + data.pose2);
  c.pose1 = R.transpose() * (c.pose2.colwise() - t);
  return c;
}

}  // namespace kinbench::rigid
