// `direct`: a closed-form circle through the exact start S and end E, well posed for coplanar
// data (an exact circle) and for any sweep.
//
// Derivation (notation of model.h: M, u, h, e1, e2 the chord frame).
// 1. The plane. Planes through the chord have normals n ⊥ u. A point Q is at height n·(Q − M)
//    over such a plane, and n·(Q − M) = n·d⊥ with d⊥ the part of Q − M perpendicular to u.
//    Minimising Σ (n·d⊥_i)² over unit n ⊥ u is the smallest eigenvector of the 2×2 scatter
//    Σ d⊥ d⊥ᵀ expressed in (e1, e2): the plane through the chord that best fits the points
//    between in the orthogonal least-squares sense. It is unique unless the scatter is
//    isotropic (points spread evenly all round the chord), where every plane fits equally well
//    and the one through the point between farthest from the chord line is taken.
// 2. The centre. In that plane take coordinates x = (Q − M)·u, y = (Q − M)·v with v = u × n.
//    A circle through S = (−h, 0) and E = (h, 0) has its centre at (0, s) and radius
//    √(h² + s²), so a point on it satisfies x² + (y − s)² = h² + s², i.e. x² + y² − h² = 2 s y:
//    linear in s. Least squares over the points between (projected on the plane):
//        s = Σ y_i (x_i² + y_i² − h²) / (2 Σ y_i²),
//    defined unless every point between lies on the chord line (excluded: collinear data).
// For points on an exact circle through S and E both steps have zero residual, so the fit
// recovers the circle exactly (to rounding), whatever the sweep; S and E are on the circle by
// construction. It is the algebraic (Kåsa-type) fit restricted to circles through S and E: its
// residual x² + y² − h² − 2 s y equals (ρ² − R²) = (ρ − R)(ρ + R) in the plane, which weighs
// points by ρ + R; the geometric formulations remove that weighting and the plane's separate
// fit.
#pragma once

#include <string>

#include "problems/circle_fit/circle.h"
#include "problems/circle_fit/model.h"

namespace kinbench::circle {

ChordFrame chord_frame(const Data& data);

struct DirectFit {
  bool ok = false;
  std::string reason;
  ChordFrame frame;  // e1 = the fitted plane's normal, e2 = u × e1
  double s = 0.0;    // centre offset along v = e2 (data units)
  Circle circle;
};

DirectFit direct_fit(const Data& data);

}  // namespace kinbench::circle
