#include "problems/stewart_fk/search.h"

#include <Eigen/Dense>
#include <cmath>

#include "problems/rotation.h"

namespace kinbench::stewart {

std::vector<Eigen::Quaterniond> rotation_covering(int n) {
  // Alexa (2022), Algorithm 1: φ = √2 and ψ the real root of ψ⁴ = ψ + 4.
  const double phi = std::sqrt(2.0), psi = 1.533751168755204288118041;
  std::vector<Eigen::Quaterniond> q;
  q.reserve(n);
  for (int i = 0; i < n; ++i) {
    const double s = i + 0.5, r = std::sqrt(s / n), R = std::sqrt(1.0 - s / n);
    const double alpha = 2.0 * M_PI * s / phi, beta = 2.0 * M_PI * s / psi;
    q.emplace_back(R * std::cos(beta), r * std::sin(alpha), r * std::cos(alpha),
                   R * std::sin(beta));
  }
  return q;
}

Eigen::Vector3d position_for(const Data& data, const Eigen::Matrix3d& R) {
  const auto& a = data.base;
  const auto& b = data.platform;
  const auto& L = data.lengths;
  const Eigen::Vector3d d1 = R * b.col(0) - a.col(0);
  Eigen::Matrix<double, 6, 3> A;
  Eigen::Matrix<double, 6, 1> rhs;
  for (int i = 1; i < 7; ++i) {
    const Eigen::Vector3d di = R * b.col(i) - a.col(i);
    A.row(i - 1) = 2.0 * (di - d1).transpose();
    rhs(i - 1) = L(i) * L(i) - L(0) * L(0) - di.squaredNorm() + d1.squaredNorm();
  }
  Eigen::Vector3d p = A.completeOrthogonalDecomposition().solve(rhs);
  // Leg 1 as a vector, q = p + R b_1 − a_1: its height from its length, above the base.
  const Eigen::Vector3d q = p + d1;
  const double z2 = L(0) * L(0) - q(0) * q(0) - q(1) * q(1);
  p(2) = (z2 > 0.0 ? std::sqrt(z2) : 0.0) - d1(2);
  return p;
}

namespace {

double cost(const Eigen::Matrix<double, 3, 7>& a, const Eigen::Matrix<double, 3, 7>& b,
            const Eigen::Matrix<double, 7, 1>& L, const Eigen::Vector3d& p,
            const Eigen::Matrix3d& R) {
  double c = 0.0;
  for (int i = 0; i < 7; ++i) {
    const double e = (p + R * b.col(i) - a.col(i)).norm() - L(i);
    c += e * e;
  }
  return c;
}

}  // namespace

Descent descend(const Data& data, Eigen::Vector3d p, Eigen::Matrix3d R, int max_iterations) {
  // In units of the mean length, so that the tolerances below are relative.
  const double unit = length_scale(data);
  const Eigen::Matrix<double, 3, 7> a = data.base / unit, b = data.platform / unit;
  const Eigen::Matrix<double, 7, 1> L = data.lengths / unit;
  p /= unit;
  Descent out;
  double c = cost(a, b, L, p, R);
  double lambda = -1.0;  // set from the first JᵀJ
  for (out.iterations = 0; out.iterations < max_iterations && std::isfinite(c);) {
    Eigen::Matrix<double, 7, 6> J;
    Eigen::Matrix<double, 7, 1> e;
    for (int i = 0; i < 7; ++i) {
      const Eigen::Vector3d rb = R * b.col(i), v = p + rb - a.col(i);
      const double n = v.norm();
      e(i) = n - L(i);
      const Eigen::Vector3d unit_v = n > 0.0 ? Eigen::Vector3d(v / n) : Eigen::Vector3d::Zero();
      J.row(i) << unit_v.transpose(), rb.cross(unit_v).transpose();
    }
    const Eigen::Matrix<double, 6, 6> H = J.transpose() * J;
    const Eigen::Matrix<double, 6, 1> g = J.transpose() * e;
    const double size = std::max(H.diagonal().maxCoeff(), 1e-300);
    if (lambda < 0.0) lambda = 1e-4 * size;
    if (c == 0.0 || g.norm() <= 1e-15 * (1.0 + std::sqrt(c))) {
      out.converged = true;
      break;
    }
    bool stepped = false;
    while (!stepped) {
      Eigen::Matrix<double, 6, 6> damped = H;
      damped.diagonal().array() += lambda;
      const Eigen::Matrix<double, 6, 1> step = damped.ldlt().solve(-g);
      if (!step.allFinite()) break;
      const Eigen::Vector3d p_trial = p + step.head<3>();
      const Eigen::Matrix3d R_trial = rotation_matrix(step.tail<3>()) * R;
      const double c_trial = cost(a, b, L, p_trial, R_trial);
      if (c_trial < c) {
        const bool small = step.norm() <= 1e-12 * (1.0 + p.norm()) || c - c_trial <= 1e-15 * c;
        p = p_trial, R = R_trial, c = c_trial;
        lambda = std::max(lambda / 3.0, 1e-15 * size);
        stepped = true;
        ++out.iterations;
        if (small) out.converged = true;
      } else {
        lambda *= 4.0;
        // No step lowers the cost, even one of the gradient's direction at rounding length: a
        // minimum to rounding.
        if (lambda > 1e16 * size) break;
      }
    }
    if (!stepped) {
      out.converged = true;
      break;
    }
    if (out.converged) break;
  }
  out.p = unit * p;
  out.R = R;
  out.objective = unit * unit * c;
  return out;
}

}  // namespace kinbench::stewart
