// circle_fit: the circle through the exact start S and end E that best fits the points between.
//
//   min Σ_i dist(Q_i, circle)²  over circles through S and E,
//   dist² = z² + (ρ − R)²   (z: height of Q over the circle's plane, ρ: distance from its axis)
//
// Every circle through S and E has its centre on the bisector plane of the chord SE and its
// plane through the chord, so two numbers fix it. With M = (S + E)/2, u = (E − S)/|E − S|,
// h = |E − S|/2 and an orthonormal basis e1, e2 of the plane ⊥ u (e2 = u × e1):
//   n(φ) = cos φ e1 + sin φ e2   (plane normal),   v(φ) = u × n(φ)   (in-plane bisector),
//   C = M + s v(φ),   R = √(h² + s²).
//
// Both formulations are normalised: lengths divided by L (data_scale()), origin at M.
// Each point between contributes two residuals, z and ρ − R, so ½‖r‖² = ½ Σ dist² / L² and the
// residual is smooth even where the distance is zero (a noise-free arc), and (see
// point_residuals) on the circle's axis.
//
// * ReducedFormulation — x = [φ, s/L]: the circle passes through S and E by construction.
// * ConstrainedFormulation — x = [C/L (3), n (3), R/L]: five equalities put S and E on the
//   circle ((S − C)·n = (E − C)·n = 0, |S − C|² = |E − C|² = R²) and keep |n| = 1. Ceres
//   cannot take it.
// Both start from the direct fit (direct.h), expressed in their parameters.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "problems/geometry.h"

namespace kinbench::circle {

// The chord frame of an instance and the normalised points between.
struct ChordFrame {
  Eigen::Vector3d mid, u, e1, e2;
  double half_chord = 0.0;  // h, data units
  double scale = 1.0;       // L
};

namespace detail {

// z and ρ − R for point q (normalised, relative to M) and a circle (centre c, unit normal n,
// radius R), all in the same normalised units.
template <class T>
void point_residuals(const T* q, const T* c, const T* n, const T& R, T* r) {
  using std::sqrt;
  T d[3];
  for (int k = 0; k < 3; ++k) d[k] = q[k] - c[k];
  const T z = dot3(d, n);
  T w[3];
  for (int k = 0; k < 3; ++k) w[k] = d[k] - z * n[k];
  r[0] = z;
  // ρ = |w| has no derivative at ρ = 0 (a point on the circle's axis); the 1e-24 (in units of
  // L², i.e. ρ resolved to 1e-12 L) keeps the residual differentiable there and moves it by
  // less than 1e-24 / ρ elsewhere.
  r[1] = sqrt(dot3(w, w) + lift<T>(1e-24)) - R;
}

// The reduced families' frame at angle phi: the plane's unit normal n = cos φ e1 + sin φ e2
// and the bisector's direction v = u × n in that plane.
template <class T>
void plane_frame(const T& phi, const std::array<double, 3>& e1, const std::array<double, 3>& e2,
                 T* n, T* v) {
  using std::cos;
  using std::sin;
  const T cp = cos(phi), sp = sin(phi);
  for (int k = 0; k < 3; ++k) {
    n[k] = cp * lift<T>(e1[k]) + sp * lift<T>(e2[k]);
    v[k] = cp * lift<T>(e2[k]) - sp * lift<T>(e1[k]);  // u × n
  }
}

}  // namespace detail

struct ReducedFormulation {
  std::vector<std::array<double, 3>> between;  // normalised points between
  std::array<double, 3> e1, e2;
  double eta = 0.0;  // h / L
  double phi0 = 0.0, sigma0 = 0.0;

  static constexpr int kNumParameters = 2;  // Ceres: AutoDiffCostFunction<F, DYNAMIC, 2>
  int num_parameters() const { return kNumParameters; }
  int num_residuals() const { return 2 * static_cast<int>(between.size()); }

  // z = q·n (the centre s v lies in the plane), and ρ − R in the cancellation-free form
  // (ρ² − R²)/(ρ + R) with ρ² − R² = |q|² − η² − 2 s (q·v) − z²: the s² of ρ² and R² cancel
  // exactly on paper, not in rounding, so that shallow arcs (large s, ρ ≈ R) keep their digits.
  template <class T>
  bool residuals(const T* x, T* r) const {
    using std::cos;
    using std::sin;
    using std::sqrt;
    T n[3], v[3];
    detail::plane_frame(x[0], e1, e2, n, v);
    const T& s = x[1];
    const T R = sqrt(lift<T>(eta * eta) + s * s);
    for (size_t i = 0; i < between.size(); ++i) {
      const T q[3] = {lift<T>(between[i][0]), lift<T>(between[i][1]), lift<T>(between[i][2])};
      const T z = dot3(q, n);
      const T qv = dot3(q, v);
      T w[3];
      for (int k = 0; k < 3; ++k) w[k] = q[k] - s * v[k] - z * n[k];
      // As in point_residuals, 1e-24 keeps ρ differentiable on the circle's axis.
      const T rho = sqrt(dot3(w, w) + lift<T>(1e-24));
      const T difference = dot3(q, q) - lift<T>(eta * eta) - lift<T>(2.0) * s * qv - z * z;
      r[2 * i] = z;
      r[2 * i + 1] = difference / (rho + R);
    }
    return true;
  }

  void initial_guess(double* x) const {
    x[0] = phi0;
    x[1] = sigma0;
  }
};

// The reduced family with ψ = atan(s/h) in place of s: x = [φ, ψ], ψ of period π. The circle
// of (φ, ψ) has curvature k = cos ψ / η (in units of 1/L) and k s = sin ψ; at ψ = ±π/2 it is
// the straight line through start and end (infinite radius), a finite point of this
// parametrisation where s/L = ∞ is none of the reduced one's. With a = q·u (along the chord)
// and b = q·v (along the bisector), ρ − R is written without R, multiplying (ρ² − R²)/(ρ + R)
// by k:
//   ρ − R = F / (1 + k ρ),   F = k (a² + b² − η²) − 2 b sin ψ,   k ρ = |(k a, k b − sin ψ)|,
// smooth in ψ everywhere (at the line F = −2b, 1 + kρ = 2: the residual is b, the distance from
// the chord's line in the plane); for cos ψ < 0 it is R − ρ of the same circle (s → −s through
// the line), whose square is the same. Used as the verdict's polish formulation and by the
// reference's refinements (issue 27, item 10): answers that approach the line are polished to
// it instead of running out of iterations along s → ∞.
struct LineSafeFormulation {
  std::vector<std::array<double, 3>> between;  // normalised points between
  std::array<double, 3> e1, e2, u;             // u = e1 × e2, the chord's direction
  double eta = 0.0;                            // h / L

  int num_parameters() const { return 2; }
  int num_residuals() const { return 2 * static_cast<int>(between.size()); }

  template <class T>
  bool residuals(const T* x, T* r) const {
    using std::cos;
    using std::sin;
    using std::sqrt;
    T n[3], v[3];
    detail::plane_frame(x[0], e1, e2, n, v);
    const T k = cos(x[1]) / lift<T>(eta), ss = sin(x[1]);
    for (size_t i = 0; i < between.size(); ++i) {
      const T q[3] = {lift<T>(between[i][0]), lift<T>(between[i][1]), lift<T>(between[i][2])};
      const T z = dot3(q, n);
      const T a = lift<T>(between[i][0] * u[0] + between[i][1] * u[1] + between[i][2] * u[2]);
      const T b = dot3(q, v);
      const T F = k * (a * a + b * b - lift<T>(eta * eta)) - lift<T>(2.0) * ss * b;
      const T ka = k * a, kb = k * b - ss;
      // As in point_residuals, 1e-24 keeps ρ differentiable on the circle's axis.
      const T k_rho = sqrt(ka * ka + kb * kb + lift<T>(1e-24));
      r[2 * i] = z;
      r[2 * i + 1] = F / (lift<T>(1.0) + k_rho);
    }
    return true;
  }
};

struct ConstrainedFormulation {
  std::vector<std::array<double, 3>> between;
  std::array<double, 3> start, end;  // normalised
  std::array<double, 7> x0{};

  static constexpr int kNumParameters = 7;
  int num_parameters() const { return kNumParameters; }
  int num_residuals() const { return 2 * static_cast<int>(between.size()); }
  int num_equalities() const { return 5; }

  template <class T>
  bool residuals(const T* x, T* r) const {
    for (size_t i = 0; i < between.size(); ++i) {
      const T q[3] = {lift<T>(between[i][0]), lift<T>(between[i][1]), lift<T>(between[i][2])};
      detail::point_residuals(q, x, x + 3, x[6], r + 2 * i);
    }
    return true;
  }

  template <class T>
  bool equalities(const T* x, T* h) const {
    const T* c = x;
    const T* n = x + 3;
    T ds[3], de[3];
    for (int k = 0; k < 3; ++k) {
      ds[k] = lift<T>(start[k]) - c[k];
      de[k] = lift<T>(end[k]) - c[k];
    }
    h[0] = dot3(ds, n);
    h[1] = dot3(de, n);
    h[2] = dot3(ds, ds) - x[6] * x[6];
    h[3] = dot3(de, de) - x[6] * x[6];
    h[4] = dot3(n, n) - lift<T>(1.0);
    return true;
  }

  void initial_guess(double* x) const { std::copy(x0.begin(), x0.end(), x); }
};

}  // namespace kinbench::circle
