#include "problems/rigid_correction/kabsch.h"

#include <Eigen/LU>
#include <Eigen/SVD>

namespace kinbench::rigid {

RigidTransform fit_rigid_transform(const Eigen::Matrix3Xd& P, const Eigen::Matrix3Xd& Q) {
  const Eigen::Vector3d cp = P.rowwise().mean(), cq = Q.rowwise().mean();
  // H = Σ (pᵢ − cp)(qᵢ − cq)ᵀ, one point at a time: no centred copies of P and Q.
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < P.cols(); ++i) {
    H.noalias() += (P.col(i) - cp) * (Q.col(i) - cq).transpose();
  }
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

void kabsch_correction(const Data& data, Correction* out) {
  out->motion = fit_rigid_transform(data.pose1, data.pose2);
  const auto& [R, t, rank] = out->motion;
  // Coefficient-wise products of a 3 × 3 and a 3 × n (inner size 3): Eigen evaluates them
  // lazily, straight into the poses.
  out->pose2.noalias() = 0.5 * (((R * data.pose1).colwise() + t) + data.pose2);
  out->pose1.noalias() = R.transpose() * (out->pose2.colwise() - t);
}

Correction kabsch_correction(const Data& data) {
  Correction c;
  c.pose1.resize(3, data.num_points());
  c.pose2.resize(3, data.num_points());
  kabsch_correction(data, &c);
  return c;
}

}  // namespace kinbench::rigid
