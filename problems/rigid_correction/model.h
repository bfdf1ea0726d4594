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
//   measured; equalities: the 3n − 6 shape coordinates of body_shape() equal in both poses,
//   which hold exactly for the rigid pairs (Suh's NLLS). Ceres cannot take it (it has no
//   equality constraints).
// * ReducedFormulation — variables: rotation vector w, translation t, corrected pose-1 points
//   (6 + 3n); residuals: Y1 − X1 and R(w) Y1 + t − X2. Rigid by construction.
//
// Both have the same optimum, the one kabsch_correction() computes in closed form.
// * MotionFormulation — the motion alone (6), the points eliminated: the verdict's polish.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "core/blocks.h"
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

// The three anchor points of the constrained formulation, from the measured pose 1: a
// farthest from the centroid, b farthest from a, c farthest from the line ab. `height` is c's
// distance from that line: the anchor frame is defined only when it is positive (the points
// are not all on one line).
struct Anchors {
  std::array<int, 3> index{};
  double height = 0.0;
};
Anchors choose_anchors(const Eigen::Matrix3Xd& pose1);

// The shape of a body, invariant under proper rigid motions and determining the body up to
// one: the squared distances |ab|², |ac|², |bc|² of the anchors, then for every other point its
// three coordinates in the anchor frame (origin a, e1 along ab, e3 normal to the plane abc,
// e2 = e3 × e1). 3n − 6 smooth functions of the 3n coordinates wherever the anchors are not
// collinear.
//
// Two bodies with the same shape are congruent by a *proper* motion: the distances make the
// anchor triangles congruent, both frames are right-handed (c has a positive e2 coordinate in
// each, by construction), and the motion taking frame 1 to frame 2 takes every other point to
// its partner because its coordinates agree. Conversely a proper motion moves the frames with
// the points and keeps every coordinate. Distances alone (|pa|, |pb|, |pc| for every other
// point p) would also admit p's mirror image in the anchor plane.
// The anchor frame of one pose: the anchor triangle's squared sides, its origin a and the
// orthonormal e1, e2, e3.
template <class T>
struct AnchorFrame {
  T sides[3];  // |ab|², |ac|², |bc|²
  const T* a;
  T e1[3], e2[3], e3[3];

  AnchorFrame(const T* y, const std::array<int, 3>& anchors)
      : AnchorFrame(y + 3 * anchors[0], y + 3 * anchors[1], y + 3 * anchors[2]) {}
  AnchorFrame(const T* a_, const T* b, const T* c) : a(a_) {
    using std::sqrt;
    T ab[3], ac[3], bc[3];
    for (int k = 0; k < 3; ++k) {
      ab[k] = b[k] - a[k];
      ac[k] = c[k] - a[k];
      bc[k] = c[k] - b[k];
    }
    sides[0] = dot3(ab, ab);
    sides[1] = dot3(ac, ac);
    sides[2] = dot3(bc, bc);
    T m[3];
    cross3(ab, ac, m);
    const T inv_ab = lift<T>(1.0) / sqrt(sides[0]);
    const T inv_m = lift<T>(1.0) / sqrt(dot3(m, m));
    for (int k = 0; k < 3; ++k) {
      e1[k] = ab[k] * inv_ab;
      e3[k] = m[k] * inv_m;
    }
    cross3(e3, e1, e2);
  }

  // The coordinates of point p in this frame.
  void coordinates(const T* p, T* out) const {
    T d[3];
    for (int k = 0; k < 3; ++k) d[k] = p[k] - a[k];
    out[0] = dot3(d, e1);
    out[1] = dot3(d, e2);
    out[2] = dot3(d, e3);
  }
};

// The shape of a body (3n − 6 values of its 3n coordinates y), as described above.
template <class T>
void body_shape(const T* y, int n, const std::array<int, 3>& anchors, T* g) {
  const AnchorFrame<T> f(y, anchors);
  for (int k = 0; k < 3; ++k) g[k] = f.sides[k];
  int out = 3;
  for (int i = 0; i < n; ++i) {
    if (i == anchors[0] || i == anchors[1] || i == anchors[2]) continue;
    f.coordinates(y + 3 * i, g + out);
    out += 3;
  }
}

// Suh's formulation: all corrected points, subject to "pose 2 is pose 1 moved rigidly".
// Declared as blocks (core/blocks.h): parameter block i is corrected point i of pose 1,
// block n + i the same point in pose 2; one residual block per point and pose; the equalities
// in one block for the anchor triangle and one per other point (its coordinates in both anchor
// frames), so that the Jacobians and the Lagrangian Hessian have O(n) entries.
struct ConstrainedFormulation {
  int n = 0;
  std::vector<double> x1, x2;  // normalised measured points
  std::array<int, 3> anchors{};

  int num_parameters() const { return 6 * n; }
  int num_residuals() const { return 6 * n; }
  int num_equalities() const { return 3 * n - 6; }
  std::vector<int> parameter_block_sizes() const { return std::vector<int>(2 * n, 3); }

  // Corrected − measured, for one point of one pose.
  struct Offset : Block<3, 3> {
    double measured[3];
    template <class T>
    bool operator()(const T* y, T* r) const {
      for (int c = 0; c < 3; ++c) r[c] = y[c] - lift<T>(measured[c]);
      return true;
    }
  };
  // The anchor triangles' squared sides equal in both poses (anchors a, b, c of pose 1, then
  // of pose 2).
  struct Sides : Block<3, 3, 3, 3, 3, 3, 3> {
    template <class T>
    bool operator()(const T* a1, const T* b1, const T* c1, const T* a2, const T* b2, const T* c2,
                    T* h) const {
      const AnchorFrame<T> f1(a1, b1, c1), f2(a2, b2, c2);
      for (int k = 0; k < 3; ++k) h[k] = f1.sides[k] - f2.sides[k];
      return true;
    }
  };
  // One other point's coordinates equal in both anchor frames.
  struct Coordinates : Block<3, 3, 3, 3, 3, 3, 3, 3, 3> {
    template <class T>
    bool operator()(const T* a1, const T* b1, const T* c1, const T* p1, const T* a2, const T* b2,
                    const T* c2, const T* p2, T* h) const {
      const AnchorFrame<T> f1(a1, b1, c1), f2(a2, b2, c2);
      T q1[3], q2[3];
      f1.coordinates(p1, q1);
      f2.coordinates(p2, q2);
      for (int k = 0; k < 3; ++k) h[k] = q1[k] - q2[k];
      return true;
    }
  };

  template <class Add>
  void residual_blocks(Add&& add) const {
    for (int pose = 0; pose < 2; ++pose) {
      const std::vector<double>& x = pose == 0 ? x1 : x2;
      for (int i = 0; i < n; ++i) {
        Offset o;
        for (int c = 0; c < 3; ++c) o.measured[c] = x[3 * i + c];
        add(o, pose * n + i);
      }
    }
  }
  // h = shape(Y1) − shape(Y2) = 0 (body_shape's order): the two corrected poses are one body.
  template <class Add>
  void equality_blocks(Add&& add) const {
    const auto [a, b, c] = anchors;
    add(Sides{}, a, b, c, n + a, n + b, n + c);
    for (int i = 0; i < n; ++i) {
      if (i == a || i == b || i == c) continue;
      add(Coordinates{}, a, b, c, i, n + a, n + b, n + c, n + i);
    }
  }

  // The measured points: infeasible, but the closest point to start from.
  void initial_guess(double* y) const {
    std::copy(x1.begin(), x1.end(), y);
    std::copy(x2.begin(), x2.end(), y + 3 * n);
  }
};

// The corrected points eliminated: for a motion (R, t) the best corrected points are the
// midpoints (kabsch.h), and F0 = ½ Σ |R X1_i + t − X2_i|². x = [w (3), t (3)] normalised as
// the other formulations (t in units of L between the centred poses); residuals
// (R x1_i + t − x2_i)/√2, so that F0 = L² ‖r‖². Six parameters for any n: the polish and the
// basin check of the verdict use it.
struct MotionFormulation {
  int n = 0;
  std::vector<double> x1, x2;

  int num_parameters() const { return 6; }
  int num_residuals() const { return 3 * n; }

  template <class T>
  bool residuals(const T* x, T* r) const {
    const T half = lift<T>(M_SQRT1_2);
    for (int i = 0; i < n; ++i) {
      const T p[3] = {lift<T>(x1[3 * i]), lift<T>(x1[3 * i + 1]), lift<T>(x1[3 * i + 2])};
      T moved[3];
      rotate_by_rotation_vector(x, p, moved);
      for (int c = 0; c < 3; ++c) {
        r[3 * i + c] = (moved[c] + x[3 + c] - lift<T>(x2[3 * i + c])) * half;
      }
    }
    return true;
  }
};

struct ReducedFormulation {
  int n = 0;
  std::vector<double> x1, x2;

  int num_parameters() const { return 6 + 3 * n; }
  int num_residuals() const { return 6 * n; }

  // x = [s w (3), s t (3), y1 (3n)] with s = motion_scale(): parameter block 0 is the motion
  // (w, t), block 1 + i the corrected pose-1 point i (core/blocks.h). The motion moves all n
  // points, so ½‖r‖²'s curvature in w and t grows like n against O(1) in each point; scaled by
  // √n it is O(1) in every parameter, and a method that is not affine invariant (L-BFGS)
  // needs as many iterations for 10⁵ markers as for 10³ (issue 16: 322 against 49 unscaled).
  double motion_scale() const { return std::sqrt(static_cast<double>(std::max(n, 1))); }
  std::vector<int> parameter_block_sizes() const {
    std::vector<int> sizes(1 + n, 3);
    sizes[0] = 6;
    return sizes;
  }
  // Marker i: y1_i − x1_i and R(w) y1_i + t − x2_i.
  struct Marker : Block<6, 6, 3> {
    double x1[3], x2[3];
    double inv_scale;  // 1 / motion_scale()
    template <class T>
    bool operator()(const T* motion, const T* y, T* r) const {
      const T s = lift<T>(inv_scale);
      const T w[3] = {motion[0] * s, motion[1] * s, motion[2] * s};
      T moved[3];
      rotate_by_rotation_vector(w, y, moved);
      for (int c = 0; c < 3; ++c) {
        r[c] = y[c] - lift<T>(x1[c]);
        r[3 + c] = moved[c] + motion[3 + c] * s - lift<T>(x2[c]);
      }
      return true;
    }
  };
  template <class Add>
  void residual_blocks(Add&& add) const {
    const double inv_scale = 1.0 / motion_scale();
    for (int i = 0; i < n; ++i) {
      Marker m;
      m.inv_scale = inv_scale;
      for (int c = 0; c < 3; ++c) m.x1[c] = x1[3 * i + c], m.x2[c] = x2[3 * i + c];
      add(m, 0, 1 + i);
    }
  }

  // No rotation, the translation between the centroids, the measured pose-1 points.
  void initial_guess(double* x) const {
    for (int c = 0; c < 6; ++c) x[c] = 0.0;
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) x[3 + c] += (x2[3 * i + c] - x1[3 * i + c]) / n;
    }
    for (int c = 3; c < 6; ++c) x[c] *= motion_scale();
    std::copy(x1.begin(), x1.end(), x + 6);
  }
};

}  // namespace kinbench::rigid
