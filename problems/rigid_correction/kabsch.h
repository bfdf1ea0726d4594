// The exact least-squares correction of a rigid body measured in two poses.
//
// For a rigid motion (R, t) the best corrected points are the midpoints
//   Y2_i = (R X1_i + t + X2_i) / 2,   Y1_i = Rᵀ (Y2_i − t),
// and then F0 = ½ Σ |R X1_i + t − X2_i|², so the optimum is the orthogonal Procrustes
// (Kabsch) fit: R = V diag(1, 1, det(V Uᵀ)) Uᵀ from the SVD U Σ Vᵀ of the cross-covariance
// H = Σ (X1_i − c1)(X2_i − c2)ᵀ, t = c2 − R c1. The determinant guard keeps R a proper
// rotation when the data are closer to a reflection.
#pragma once

#include <Eigen/Core>

#include "problems/rigid_correction/instances.h"

namespace kinbench::rigid {

struct RigidTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  // Numerical rank of the cross-covariance: 3 for a general body, 2 for a planar one, 1 for
  // collinear points, whose rotation about their line is free (the fit returns one of them).
  int rank = 3;
};

// argmin over proper rotations R and translations t of Σ |R P_i + t − Q_i|².
RigidTransform fit_rigid_transform(const Eigen::Matrix3Xd& P, const Eigen::Matrix3Xd& Q);

struct Correction {
  Eigen::Matrix3Xd pose1, pose2;  // corrected points
  RigidTransform motion;          // pose2 = R pose1 + t
};

// The exact optimum of min F0 for any n >= 3. When one pose is collinear, H has rank 1: the
// rotation about the line is free and F0 does not depend on it. Y2 = (R X1 + t + X2)/2 sees R
// only through R X1, Y1 = (X1 + Rᵀ(X2 − t))/2 only through Rᵀ X2: the corrected points of the
// pose *opposite* a collinear one are unique, and all of them are when both poses are collinear
// (their partners turn with the free rotation otherwise; every member of that family is
// optimal, and `rotation_unique` is false in the solution).
Correction kabsch_correction(const Data& data);
// The same into `out`, whose poses already have the data's size: no allocation, so that a
// timed call measures the method, not the heap (a first large malloc after the JSON and
// metrics of the previous call consolidated the heap inside the timing: 2.3× at 100 markers,
// issue 15's anchor kabsch_n100).
void kabsch_correction(const Data& data, Correction* out);

}  // namespace kinbench::rigid
