// Kim, Choi, Chung, Seo, Hong, "An Efficient Approach to Circular Curve Fitting of Articulated
// Manipulators Using Least Squares": the sphere fit of Sec. 2 and the two circular
// interpolations of Sec. 3.
//
// Sphere (Eq. 1–27). x² + y² + z² + a x + b y + c z + d = 0 through start P1 and end Pn
// (Eq. 2–3) and least squares over the points between (Eq. 4–8), stacked into the 6×4 system
// A [a b c d]ᵀ = b of Eq. 9–12 (rows: start; the four normal equations; end) and solved with
// the left pseudoinverse A⁺ = (AᵀA)⁻¹Aᵀ (Eq. 22–23). Centre (−a/2, −b/2, −c/2) and radius
// √((a² + b² + c²)/4 − d) (Eq. 26–27).
//
// Algorithm II (Sec. 3.2, Eq. 56–69): the plane through start, end and the sphere's centre cut
// with the sphere: a great circle. Algorithm I (Sec. 3.1, Eq. 28–55): each point between moved
// along the sphere's normal onto the sphere (the nearer root of Eq. 52); the projected points
// joined are the path, not a circle.
//
// What the method does, measured rather than hidden (problems/circle_fit/tests/circle_fit_test.cc,
// CirclePaper):
// * The endpoints are two rows of a least-squares system, not constraints: the sphere, and so
//   the circle, miss start and end whenever the system is inconsistent (`endpoint_error`).
// * Points on one circle are coplanar and lie on infinitely many spheres: A is rank deficient
//   for every exact circle and ill-conditioned for every nearly planar arc. `condition` is
//   A's 2-norm condition number; above kSingularCondition the method returns `failed`.
// * The stacked rows carry different powers of the length unit (start/end rows ~ L², normal
//   equations ~ L³), so in raw coordinates the fitted sphere depends on the units and the origin.
//   kinbench therefore assembles the system in coordinates centred on the points' centroid
//   and divided by their RMS radius — the published equations, in dimensionless form — so
//   that the same data in mm or m give the same circle. Solver `paper:raw` runs the system in
//   the data's own units, exactly as printed, to show the dependence.
// * Algorithm II's circle passes through the sphere's centre (a great circle), and its plane
//   through start and end; when the sphere misses start and end, so does the circle: the path
//   (circle.h) still starts and ends exactly at them, so it jumps by `endpoint_error` there.
//
// Printed misprints, read as their only consistent meaning: Eq. 46 has (z_i + c) for
// (2 z_i + c); Eq. 47 has (c x_i − a x_i) for (c x_i − a z_i), as Eq. 50 confirms; Eq. 49 has
// "− a" for "− q". Eq. 59–62 write the plane with its x coefficient set to 1, which fails for a
// plane parallel to the x axis; the cross product (S − C) × (E − C) gives the same plane
// without that division. Eq. 65–69 sample the circle by x = t for plotting (and fail where the
// circle's tangent is normal to x); kinbench samples it by angle (circle.h).
#pragma once

#include <Eigen/Core>
#include <string>

#include "problems/circle_fit/circle.h"

namespace kinbench::circle {

// Above this condition number of A the sphere system counts as numerically singular.
inline constexpr double kSingularCondition = 1e12;

struct SphereFit {
  bool ok = false;
  std::string reason;
  Eigen::Vector4d coefficients = Eigen::Vector4d::Zero();  // a, b, c, d (in the fit's frame)
  Eigen::Vector3d center = Eigen::Vector3d::Zero();        // data units
  double radius = 0.0;
  double condition = 0.0;
};

enum class Frame { kNormalized, kRaw };

SphereFit paper_sphere(const Data& data, Frame frame = Frame::kNormalized);

struct PaperCircle {
  bool ok = false;
  std::string reason;
  SphereFit sphere;
  Circle circle;
};

// Algorithm II.
PaperCircle paper_circle(const Data& data, Frame frame = Frame::kNormalized);

struct PaperProjection {
  bool ok = false;
  std::string reason;
  SphereFit sphere;
  Eigen::Matrix3Xd projected;  // the points between, moved onto the sphere (Eq. 48–55)
};

// Algorithm I.
PaperProjection paper_projection(const Data& data);

}  // namespace kinbench::circle
