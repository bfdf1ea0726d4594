// rigid_correction: correct the measured points of a rigid body in two poses as little as
// possible (least squares) so that the corrected points are one rigid body.
//
//   measured X1_i (pose 1), X2_i (pose 2), i = 1..n;  corrected Y1_i, Y2_i
//   min F0 = Σ_i |X1_i − Y1_i|² + |X2_i − Y2_i|²          (Choo 1983, Eq. 3)
//   s.t. |Y1_i − Y1_j| = |Y2_i − Y2_j|  for all i, j      (Eq. 2)
//
// Worked example (Choo 1983, Table 1 case 2 / Appendix II): the exact optimum has
// Σδ = Σ|X − Y| = 0.115532 (Sec. V); the paper's linearised closed form gives 0.115525.
//
// Both formulations work in normalised coordinates x = (X − c_k) / L, with c_k the centroid of
// the measured points of pose k and L = body_scale() (RMS radius of the body), so that every
// parameter is of order one and tolerances and thresholds are the same for a body measured in
// metres or in micrometres, at the origin or a kilometre away. Their residuals are
// therefore (corrected − measured) / L and ½‖r‖² = F0 / (2 L²).
//
// * ConstrainedFormulation — variables: all corrected points (6n); residuals: corrected −
//   measured; equalities: equal squared distances in both poses over a rigid set of pairs
//   (rigid_pairs()). Ceres cannot take it (it has no equality constraints).
// * ReducedFormulation — variables: rotation vector w, translation t, corrected pose-1 points
//   (6 + 3n); residuals: Y1 − X1 and R(w) Y1 + t − X2. Rigid by construction.
//
// Both have the same optimum, the one kabsch_correction() computes in closed form.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "problems/geometry.h"
#include "problems/rigid_correction/instances.h"

namespace kinbench::rigid {

// The similarities that normalise an instance: x = (X − center_k) / scale for pose k.
struct Normalization {
  Eigen::Vector3d center1, center2;
  double scale;

  static Normalization of(const Data& data);
  // Column-major flat array of normalised points: [x0 y0 z0 x1 ...].
  std::vector<double> flatten(const Eigen::Matrix3Xd& points, const Eigen::Vector3d& center) const;
  Eigen::Matrix3Xd unflatten(const double* x, int n, const Eigen::Vector3d& center) const;
};

// A non-redundant set of 3n − 6 point pairs whose distances make a generic body rigid: the
// triangle of three well-spread anchor points a, b, c (a farthest from the centroid, b farthest
// from a, c farthest from the line ab, all in the measured pose 1), and the distances from
// every other point to a, b and c. Two caveats, both inherent to distance constraints:
// * a point's distances to a, b, c fix it only up to its mirror image in the plane abc; the
//   mirror is far from the data, so a solver started at the data does not reach it;
// * a coplanar body with n >= 4 points can flex out of its plane to first order whatever
//   distances are chosen, so the equality Jacobian is rank deficient there (use `reduced`).
std::vector<std::array<int, 2>> rigid_pairs(const Eigen::Matrix3Xd& pose1);

struct ConstrainedFormulation {
  int n = 0;
  std::vector<double> x1, x2;  // normalised measured points
  std::vector<std::array<int, 2>> pairs;

  int num_parameters() const { return 6 * n; }
  int num_residuals() const { return 6 * n; }
  int num_equalities() const { return static_cast<int>(pairs.size()); }

  template <class T>
  bool residuals(const T* y, T* r) const {
    for (int i = 0; i < 3 * n; ++i) {
      r[i] = y[i] - lift<T>(x1[i]);
      r[3 * n + i] = y[3 * n + i] - lift<T>(x2[i]);
    }
    return true;
  }

  template <class T>
  bool equalities(const T* y, T* h) const {
    const T* y1 = y;
    const T* y2 = y + 3 * n;
    for (size_t k = 0; k < pairs.size(); ++k) {
      const auto [i, j] = pairs[k];
      T d1[3], d2[3];
      for (int c = 0; c < 3; ++c) {
        d1[c] = y1[3 * i + c] - y1[3 * j + c];
        d2[c] = y2[3 * i + c] - y2[3 * j + c];
      }
      h[k] = dot3(d1, d1) - dot3(d2, d2);
    }
    return true;
  }

  // The measured points: infeasible, but the closest point to start from.
  void initial_guess(double* y) const {
    std::copy(x1.begin(), x1.end(), y);
    std::copy(x2.begin(), x2.end(), y + 3 * n);
  }
};

struct ReducedFormulation {
  int n = 0;
  std::vector<double> x1, x2;

  int num_parameters() const { return 6 + 3 * n; }
  int num_residuals() const { return 6 * n; }

  // x = [w (3), t (3), y1 (3n)].
  template <class T>
  bool residuals(const T* x, T* r) const {
    const T* w = x;
    const T* t = x + 3;
    const T* y1 = x + 6;
    for (int i = 0; i < n; ++i) {
      T moved[3];
      rotate_by_rotation_vector(w, y1 + 3 * i, moved);
      for (int c = 0; c < 3; ++c) {
        r[3 * i + c] = y1[3 * i + c] - lift<T>(x1[3 * i + c]);
        r[3 * n + 3 * i + c] = moved[c] + t[c] - lift<T>(x2[3 * i + c]);
      }
    }
    return true;
  }

  // No rotation, the translation between the centroids, the measured pose-1 points.
  void initial_guess(double* x) const {
    for (int c = 0; c < 6; ++c) x[c] = 0.0;
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) x[3 + c] += (x2[3 * i + c] - x1[3 * i + c]) / n;
    }
    std::copy(x1.begin(), x1.end(), x + 6);
  }
};

}  // namespace kinbench::rigid
