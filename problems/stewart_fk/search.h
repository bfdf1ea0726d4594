// The global search behind stewart_fk's reference on measured lengths (problem.cc,
// compute_reference): where the seven lengths fit no pose exactly, no closed form certifies
// the optimum of Σ e_i², e_i = |p + R b_i − a_i| − L_i, and a multi-start must find it.
//
// The starts cover the rotation group: a super-Fibonacci spiral of unit quaternions (Alexa,
// "Super-Fibonacci Spirals: Fast, Low-Discrepancy Sampling of SO(3)", CVPR 2022), deterministic
// and of low discrepancy for any count, each rotation with the position that best fits the legs
// for it (position_for). From each start a Levenberg–Marquardt descent on the seven legs with
// their analytic Jacobian (descend), written here apart from the formulations the backends
// solve, so that the reference does not depend on the code it judges. The issue that asked for
// it (27, item 9): with 16 random starts within 108° of home, one measured-length instance of a
// hidden set kept a reference of 2.38e-4 while a pose 89° away gave 7.86e-5; every backend
// stopped at the weaker minimum and 60 rows were `ok` with a true gap of 2.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "problems/stewart_fk/instances.h"

namespace kinbench::stewart {

// The first n points of the super-Fibonacci spiral on S³, as unit quaternions (q and −q are
// one rotation; the spiral covers S³ uniformly, so its rotations cover SO(3) uniformly).
std::vector<Eigen::Quaterniond> rotation_covering(int n);

// The position that best fits the legs for the rotation R: legs 2..7 against leg 1 are linear
// in p, 2 pᵀ(d_i − d_1) = L_i² − L_1² − |d_i|² + |d_1|² with d_i = R b_i − a_i (least squares,
// complete orthogonal decomposition: near a rotation about z alone p_z drops out of them);
// then p_z so that leg 1 has its length with the platform above the base (p_z ≥ 0 relative to
// leg 1's joint), or 0 where it cannot.
Eigen::Vector3d position_for(const Data& data, const Eigen::Matrix3d& R);

struct Descent {
  Eigen::Vector3d p;
  Eigen::Matrix3d R;
  double objective = 0.0;  // Σ e_i², the data's units
  bool converged = false;  // stopped on a tolerance, not on the iteration cap
  int iterations = 0;
};

// Levenberg–Marquardt on e_i (i = 1..7) in p and a rotation increment ω (R ← exp(ω×) R):
// ∂e_i/∂p = v̂_iᵀ, ∂e_i/∂ω = ((R b_i) × v̂_i)ᵀ with v_i = p + R b_i − a_i. Converged when a step
// is below 1e-12 of the pose's size or no step lowers Σ e_i² by more than rounding.
Descent descend(const Data& data, Eigen::Vector3d p, Eigen::Matrix3d R, int max_iterations = 200);

}  // namespace kinbench::stewart
