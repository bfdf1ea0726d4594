#include "problems/stewart_fk/paper.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <complex>
#include <unsupported/Eigen/Polynomials>

#include "problems/rotation.h"

namespace kinbench::stewart {
namespace {

// ΔF_i (paper.h) by its six monomials, in this order.
enum Monomial { k1, kC3, kC3C3, kC1C1, kC1C2, kC2C2 };
using Quadric = Eigen::Matrix<double, 6, 1>;

Quadric delta_f(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double k) {
  const double ax = a(0), ay = a(1), bx = b(0), by = b(1);
  Quadric f;
  f(k1) = -(ax * bx + ay * by) + k;
  f(kC3) = 2.0 * (ax * by - ay * bx);
  f(kC3C3) = (ax * bx + ay * by) + k;
  f(kC1C1) = -(ax * bx - ay * by) + k;
  f(kC1C2) = -2.0 * (ax * by + ay * bx);
  f(kC2C2) = (ax * bx - ay * by) + k;
  return f;
}

// Newton's method on the six equations the elimination solves (legs 2..7 against leg 1, in
// the shifted frame a_1 = b_1 = 0), in p and a rotation increment ω (R ← exp(ω×) R):
//   r_i = |p + R b_i − a_i|² − |p|² − (L_i² − L_1²)
//       = 2 pᵀ(R b_i − a_i) + |R b_i − a_i|² − L_i² + L_1²,
//   ∂r_i/∂p = 2 (R b_i − a_i)ᵀ,   ∂r_i/∂ω = 2 ((R b_i) × (p − a_i))ᵀ.
// The elimination's rounding is not backward stable: on some instances whose leg Jacobian is
// well conditioned its pose misses the legs by up to 3e-7 of the size (2000 seeded random
// geometries; problems/stewart_fk/tests/stewart_fk_test.cc names three). Newton's method on the
// same equations converges to the same root, so the method's answer is unchanged, only computed to
// rounding: it stops as soon as |r| is at rounding level (most instances: no step at all).
int polish(const Eigen::Matrix<double, 3, 7>& a, const Eigen::Matrix<double, 3, 7>& b,
           const Eigen::Matrix<double, 7, 1>& L, Eigen::Vector3d& p, Eigen::Matrix3d& R,
           bool* converged) {
  const double scale = L.mean();
  *converged = false;
  for (int steps = 0;; ++steps) {
    Eigen::Matrix<double, 6, 1> r;
    std::array<Eigen::Vector3d, 6> rb;
    for (int i = 1; i < 7; ++i) {
      rb[i - 1] = R * b.col(i);
      const Eigen::Vector3d v = rb[i - 1] - a.col(i);
      r(i - 1) = 2.0 * p.dot(v) + v.squaredNorm() - L(i) * L(i) + L(0) * L(0);
    }
    // Rounding level of r: a few ulps of its terms (lengths² ~ scale²).
    *converged = r.cwiseAbs().maxCoeff() <= 1e-14 * scale * scale;
    if (steps == kMaxPolishSteps || *converged) return steps;
    Eigen::Matrix<double, 6, 6> J;
    for (int i = 1; i < 7; ++i) {
      J.row(i - 1) << 2.0 * (rb[i - 1] - a.col(i)).transpose(),
          2.0 * rb[i - 1].cross(p - a.col(i)).transpose();
    }
    const Eigen::Matrix<double, 6, 1> step = J.partialPivLu().solve(-r);
    if (!step.allFinite()) return steps;
    p += step.head<3>();
    const Eigen::Vector3d w = step.tail<3>();
    R = rotation_matrix(w) * R;
  }
}

// The data in the method's frame: a_1 = b_1 = 0 (both frames shifted), lengths in units of
// their mean (the coefficients of Eq. 28 are products of dozens of lengths, which overflow, or
// underflow, double at scales like 1e9, or 1e-9).
// Only the geometry and lengths are copied (not Data's name and source strings, which would
// put heap allocations in the timed path).
struct Geometry {
  Eigen::Matrix<double, 3, 7> base, platform;
  Eigen::Matrix<double, 7, 1> lengths;
};

struct Normalized {
  Geometry d;
  Eigen::Vector3d a1, b1;  // the shifts, undone at the end
  double unit;             // the mean length
};

Normalized normalized(const Data& in) {
  Normalized n{
      {in.base, in.platform, in.lengths}, in.base.col(0), in.platform.col(0), in.lengths.mean()};
  n.d.base.colwise() -= n.a1;
  n.d.platform.colwise() -= n.b1;
  n.d.base /= n.unit;
  n.d.platform /= n.unit;
  n.d.lengths /= n.unit;
  return n;
}

// Eq. 13, rows for legs 2..7 (index 1..6): the constant part [−a_x −a_y b_x b_y] and ΔF.
struct LegRows {
  Eigen::Matrix<double, 6, 4> A;
  Eigen::Matrix<double, 6, 6> f;  // row i − 1: ΔF_i's monomial coefficients
};

LegRows leg_rows(const Geometry& d) {
  const auto& a = d.base;
  const auto& b = d.platform;
  const auto& L = d.lengths;
  LegRows rows;
  for (int i = 1; i < 7; ++i) {
    rows.A.row(i - 1) << -a(0, i), -a(1, i), b(0, i), b(1, i);
    const double k =
        0.5 * (a.col(i).squaredNorm() + b.col(i).squaredNorm() - L(i) * L(i) + L(0) * L(0));
    rows.f.row(i - 1) = delta_f(a.col(i), b.col(i), k).transpose();
  }
  return rows;
}

// What the elimination (Eq. 15–28) leaves for the back substitution (Eq. 29–33).
// Eq. 16: Φ_i = G_i(c3) + g_i4 c1² + g_i5 c1c2 + g_i6 c2².
struct Phi {
  Poly<3> G;
  double g4, g5, g6;
};

struct Elimination {
  double det_b = 0.0;
  Eigen::Matrix4d B_inv;  // legs 2..5's block of Eq. 31
  Phi g1, g2;             // Eq. 16
  Poly<4> U1, U2;         // Eq. 24: Φ3' = U1 c1 + U2 c2
  Poly<9> s;              // Eq. 28: degree 8 in c3
};

// Φ3's coefficients as polynomials in c3 (Eq. 18–21): T1 c1 + T2 c2 + Σ_j T3j c1^(3−j) c2^j.
struct Phi3 {
  Poly<4> T1, T2;
  std::array<Poly<2>, 4> T3;
};

Phi3 phi3_terms(const Eigen::Matrix4d& B_inv, double det_b, const Eigen::Matrix<double, 6, 6>& f) {
  // Φ3 (Eq. 18–20): the 5×5 of B's rows and ΔF, with last row m = [m_0..m_3, 0],
  //   m = [c1 − c2c3, c2 + c1c3, −c1 − c2c3, −c2 + c1c3].
  // Expanding along the ΔF column and then along m gives
  //   Φ3 = Σ_r (−1)^(r+4) ΔF_r (−1)^(3−r) Σ_j m_j Cof_B(r, j) = −det B Σ_j m_j H_j,
  // H = B⁻¹ ΔF_(2..5). Writing m_j = α_j c1 + β_j c2 (α, β linear in c3):
  //   Σ_j α_j H_j = (H_0 − H_2) + c3 (H_1 + H_3) =: P0 + c3 P1,
  //   Σ_j β_j H_j = (H_1 − H_3) − c3 (H_0 + H_2) =: Q0 + c3 Q1,
  // and Φ3 = −det B (c1 (P0 + c3 P1) + c2 (Q0 + c3 Q1)), each P, Q a quadric in ΔF's monomials.
  const Eigen::Matrix<double, 4, 6> H = B_inv * f.topRows<4>();
  const Quadric P0 = -det_b * (H.row(0) - H.row(2)).transpose();
  const Quadric P1 = -det_b * (H.row(1) + H.row(3)).transpose();
  const Quadric Q0 = -det_b * (H.row(1) - H.row(3)).transpose();
  const Quadric Q1 = det_b * (H.row(0) + H.row(2)).transpose();
  auto quadratic_part = [](const Quadric& q0, const Quadric& q1) {  // (q0 + c3 q1)'s 1, c3, c3²
    return Poly<4>{{q0(k1), q0(kC3) + q1(k1), q0(kC3C3) + q1(kC3), q1(kC3C3)}};
  };
  auto linear = [](const Quadric& q0, const Quadric& q1, Monomial m) {
    return Poly<2>{{q0(m), q1(m)}};
  };
  return {quadratic_part(P0, P1),
          quadratic_part(Q0, Q1),
          {
              linear(P0, P1, kC1C1),
              linear(P0, P1, kC1C2) + linear(Q0, Q1, kC1C1),
              linear(P0, P1, kC2C2) + linear(Q0, Q1, kC1C2),
              linear(Q0, Q1, kC2C2),
          }};
}

// The cofactors K_1..K_5 of the first column of N (Eq. 22): its rows 1–4 in the other
// columns are constants (g_i4..g_i6), row 5 the linear T3j, so a cofactor K_r (r < 5) expands
// along the T3 row into 3×3 constant determinants; K_5 is constant (returned in `k5`).
std::array<Poly<2>, 4> first_column_cofactors(const Phi& g1, const Phi& g2,
                                              const std::array<Poly<2>, 4>& T3, double* k5) {
  Eigen::Matrix4d G;
  G << g1.g4, g1.g5, g1.g6, 0.0,  //
      g2.g4, g2.g5, g2.g6, 0.0,   //
      0.0, g1.g4, g1.g5, g1.g6,   //
      0.0, g2.g4, g2.g5, g2.g6;
  std::array<Poly<2>, 4> K;
  for (int r = 0; r < 4; ++r) {
    Eigen::Matrix<double, 3, 4> rows;
    for (int i = 0, k = 0; i < 4; ++i) {
      if (i != r) rows.row(k++) = G.row(i);
    }
    Poly<2> cofactor;
    for (int col = 0; col < 4; ++col) {
      Eigen::Matrix3d m3;
      for (int c = 0, k = 0; c < 4; ++c) {
        if (c != col) m3.col(k++) = rows.col(c);
      }
      const double sign = ((3 + col) % 2 == 0) ? 1.0 : -1.0;  // T3 row is row 4 of the minor
      cofactor = cofactor + T3[col] * (sign * m3.determinant());
    }
    K[r] = (r % 2 == 0) ? cofactor : -cofactor;
  }
  *k5 = G.determinant();  // (−1)^(4+0) = +1
  return K;
}

// Eq. 15–28 on the rows of Eq. 13. False, with `reason`, when legs 2..5's block is singular.
// Flattened: the polynomial products are small fixed loops, which must be inlined to unroll
// (GCC's unit-wide inlining limits otherwise decide differently from build to build).
[[gnu::flatten]] bool eliminate(const LegRows& rows, Elimination* e, std::string* reason) {
  const auto& A = rows.A;
  const auto& f = rows.f;
  // Eq. 31 solves legs 2..5 for (p_x, p_y, q_x, q_y): their 4×4 block B must be regular. It is
  // singular for special geometries (e.g. two of those legs with parallel joint vectors).
  const Eigen::Matrix4d B = A.topRows<4>();
  // Every cofactor the elimination needs is one of B's: Cof_B(r, j) = det B · (B⁻¹)(j, r).
  // Both from one LU with partial pivoting. The inverse by substitution on the rows of the
  // permuted identity: Eigen's PartialPivLU::inverse() goes through its blocked triangular
  // solvers, a tenth of the solve at 4×4; its cofactor-based Matrix4d::inverse() is fast but
  // less accurate (StewartRandom's 1000 geometries: the selected pose needed the Newton polish
  // 418 times, against 324 with this LU).
  const Eigen::PartialPivLU<Eigen::Matrix4d> lu(B);
  const double det_b = lu.determinant();
  const double biggest = B.cwiseAbs().maxCoeff();
  if (!(std::abs(det_b) > 1e-10 * (biggest * biggest) * (biggest * biggest))) {
    *reason = "the 4x4 block of legs 2-5 (Eq. 13, 31) is singular for this geometry";
    return false;
  }
  e->det_b = det_b;
  const Eigen::Matrix4d& LU = lu.matrixLU();
  Eigen::Matrix4d& Y = e->B_inv;
  Y = lu.permutationP() * Eigen::Matrix4d::Identity();
  for (int i = 1; i < 4; ++i) {  // L (unit lower) Y = P
    for (int k = 0; k < i; ++k) Y.row(i) -= LU(i, k) * Y.row(k);
  }
  for (int i = 3; i >= 0; --i) {  // U B⁻¹ = Y
    for (int k = i + 1; k < 4; ++k) Y.row(i) -= LU(i, k) * Y.row(k);
    Y.row(i) /= LU(i, i);
  }

  // Φ1, Φ2 (Eq. 15–16): det M_6 = Σ_r ΔF_r Cof(r, 5), expanded along the ΔF column. With B's
  // rows first and leg 6 (or 7) last, those cofactors are det B · [−a_6ᵀ B⁻¹, 1], so
  //   Φ = det B · (ΔF_6 − Σ_r (a_6ᵀ B⁻¹)_r ΔF_r).
  const Eigen::Matrix<double, 2, 4> X = A.bottomRows<2>() * e->B_inv;
  const Eigen::Matrix<double, 2, 6> phi12 =
      det_b * (f.bottomRows<2>() - X * f.topRows<4>());  // rows: Φ1, Φ2
  const Phi3 phi3 = phi3_terms(e->B_inv, det_b, f);

  // The coefficients named in Eq. 16: Φ_i = G_i(c3) + g_i4 c1² + g_i5 c1c2 + g_i6 c2².
  auto g = [&](int i) {
    return Phi{{{phi12(i, k1), phi12(i, kC3), phi12(i, kC3C3)}},
               phi12(i, kC1C1),
               phi12(i, kC1C2),
               phi12(i, kC2C2)};
  };
  e->g1 = g(0);
  e->g2 = g(1);
  const auto& g1 = e->g1;
  const auto& g2 = e->g2;

  // N (Eq. 22): only its first column holds c1 and c2 (G1 c1, G2 c1, G1 c2, G2 c2,
  // T1 c1 + T2 c2), so expanding det N along it gives Φ3' = U1 c1 + U2 c2 (Eq. 24) with
  //   U1 = G1 K1 + G2 K2 + T1 K5,   U2 = G1 K3 + G2 K4 + T2 K5,
  // K_r the cofactors of that column (polynomials in c3 from the other four columns).
  double k5;
  const std::array<Poly<2>, 4> K = first_column_cofactors(g1, g2, phi3.T3, &k5);
  e->U1 = g1.G * K[0] + g2.G * K[1] + phi3.T1 * k5;
  e->U2 = g1.G * K[2] + g2.G * K[3] + phi3.T2 * k5;

  // Q (Eq. 26–28), rows [G1 g14 g15 g16], [G2 g24 g25 g26], [0 U1 U2 0], [0 0 U1 U2]:
  // expanded along its first column,
  //   det Q = G1 (g24 U2² − g25 U1U2 + g26 U1²) − G2 (g14 U2² − g15 U1U2 + g16 U1²).
  const Poly<7> U11 = e->U1 * e->U1, U12 = e->U1 * e->U2, U22 = e->U2 * e->U2;
  auto minor = [&](const Phi& gi) { return U22 * gi.g4 - U12 * gi.g5 + U11 * gi.g6; };
  e->s = g1.G * minor(g2) - g2.G * minor(g1);
  return true;
}

// The largest |‖p + R b_i − a_i‖² − L_i²| over the seven legs (normalised frame). For a candidate
// of the back-substitution, legs 2..7 hold relative to leg 1 (Eq. 8), so every leg's value is
// | |p|² − L_1² |, Eq. 33's residual; for the c1 = c2 = 0 candidate of Sec. 3.5, whose p_z comes
// from Eq. 33, it measures how well legs 2..7 fit instead: one score for both.
double seven_leg_residual(const Geometry& d, const Eigen::Vector3d& p, const Eigen::Matrix3d& R) {
  double worst = 0.0;
  for (int i = 0; i < 7; ++i) {
    const double sq = (p + R * d.platform.col(i) - d.base.col(i)).squaredNorm();
    worst = std::max(worst, std::abs(sq - d.lengths(i) * d.lengths(i)));
  }
  return worst;
}

// Newton's method on legs 1..6, r_i = |p + R b_i − a_i|² − L_i² (a square system; ∂r_i/∂p =
// 2 v_iᵀ, ∂r_i/∂ω = 2 ((R b_i) × (p − a_i))ᵀ for R ← exp(ω×) R): the equations Sec. 3.5's pose
// is built from (c3 from G1, legs 1..6; p_x, p_y from legs 2..5, p_z from leg 1), which, unlike
// the six of `polish`, contain p_z at c1 = c2 = 0. At a pure rotation about z it computes that
// pose to rounding; near one, where the three roots are still within the tolerance but Eq. 30–32
// divide by a c1 or c2 of the tilt's size and lose the pose, it reaches the pose that the exact
// arithmetic of Sec. 3 would give. Measured on exact lengths, tilts of 1e-10 to 3e-2 rad about a
// horizontal axis, 1000 poses each (problems/stewart_fk/tests/stewart_fk_test.cc,
// NearPureYawTiltsAreRecovered): every pose to 1e-8 of the mean length (worst 9.2e-9). Returns
// whether the six legs are met to rounding; only then are p and R replaced.
bool polish_six_legs(const Geometry& d, Eigen::Vector3d& p, Eigen::Matrix3d& R) {
  const auto& a = d.base;
  const auto& b = d.platform;
  const auto& L = d.lengths;
  Eigen::Vector3d p1 = p;
  Eigen::Matrix3d R1 = R;
  for (int steps = 0;; ++steps) {
    Eigen::Matrix<double, 6, 1> r;
    Eigen::Matrix<double, 6, 6> J;
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector3d rb = R1 * b.col(i), v = p1 + rb - a.col(i);
      r(i) = v.squaredNorm() - L(i) * L(i);
      J.row(i) << 2.0 * v.transpose(), 2.0 * rb.cross(p1 - a.col(i)).transpose();
    }
    // Lengths are in units of their mean here: rounding of r is a few ulps.
    if (r.cwiseAbs().maxCoeff() <= 1e-14) {
      p = p1, R = R1;
      return true;
    }
    if (steps == 8) return false;
    const Eigen::Matrix<double, 6, 1> step = J.partialPivLu().solve(-r);
    if (!step.allFinite()) return false;
    p1 += step.head<3>();
    R1 = rotation_matrix(Eigen::Vector3d(step.tail<3>())) * R1;
  }
}

// Eq. 31: (p_x, p_y, q_x, q_y) from legs 2..5 with F at c.
[[gnu::always_inline]] inline Eigen::Vector4d eq31(const Elimination& e, const LegRows& rows,
                                                   const Eigen::Vector3d& c) {
  const double delta = 1.0 + c.squaredNorm();
  const Quadric monomials(1.0, c(2), c(2) * c(2), c(0) * c(0), c(0) * c(1), c(1) * c(1));
  const Eigen::Vector4d F = rows.f.topRows<4>() * monomials / delta;
  return -e.B_inv * F;
}

// Eq. 29–33 at one real root c3 of Eq. 28: (c1², c1c2, c2²), then c and the position; the
// candidate (mirror member above the base) is appended to `out`. A root that gives c1 = c2 = 0
// is left to triple_root_candidates (Sec. 3.5).
[[gnu::always_inline]] inline void candidates_at_root(const Elimination& e, const LegRows& rows,
                                                      double l1sq, std::complex<double> root,
                                                      std::vector<Candidate>* out) {
  const auto& g1 = e.g1;
  const auto& g2 = e.g2;
  // The root finder ends with two Newton steps on all roots (polynomial_roots), so a real
  // root is accurate to rounding relative to itself; its rounding-size imaginary part is
  // dropped.
  const double c3 = root.real();
  // Eq. 29 with the first unknown set to 1: (c1², c1c2, c2²).
  Eigen::Matrix3d m29;
  m29 << g1.g4, g1.g5, g1.g6, g2.g4, g2.g5, g2.g6, e.U1(c3), e.U2(c3), 0.0;
  const Eigen::Vector3d rhs(-g1.G(c3), -g2.G(c3), 0.0);
  // Cramer's rule by cross products of the rows; singular relative to Hadamard's bound.
  const Eigen::Vector3d r0 = m29.row(0), r1 = m29.row(1), r2 = m29.row(2);
  const Eigen::Vector3d x12 = r1.cross(r2), x20 = r2.cross(r0);
  const double det29 = r0.dot(x12);
  // |det| > 1e-12 |r0| |r1| |r2|, squared (no square roots).
  if (!(det29 * det29 > 1e-24 * r0.squaredNorm() * r1.squaredNorm() * r2.squaredNorm())) return;
  const Eigen::Vector3d sq = (rhs(0) * x12 + rhs(1) * x20) / det29;  // rhs(2) = 0
  const double scale = 1.0 + std::abs(sq(0)) + std::abs(sq(2));
  if (sq(0) < -1e-9 * scale || sq(2) < -1e-9 * scale) return;  // complex c1 or c2 (Sec. 3.5)
  // c1 = c2 = 0: Eq. 32 cannot give p_z; Sec. 3.5's branch (triple_root_candidates) does.
  if (std::abs(sq(0)) <= 1e-12 * scale && std::abs(sq(2)) <= 1e-12 * scale) return;
  Eigen::Vector3d c;
  if (sq(0) > 1e-12 * scale) {  // Eq. 30
    const double c1 = std::sqrt(sq(0));
    c = {c1, sq(1) / c1, c3};
  } else {
    c = {0.0, std::sqrt(std::max(0.0, sq(2))), c3};
  }
  const Eigen::Vector4d u = eq31(e, rows, c);
  const double px = u(0), py = u(1), qx = u(2), qy = u(3);
  double pz;
  if (c(0) != 0.0) {  // Eq. 32 with Eq. 11 and 12
    const double sum = (c(2) * px - py + c(2) * qx + qy) / c(0);
    const double diff = -c(1) * px + c(0) * py - c(1) * qx + c(0) * qy;
    pz = 0.5 * (sum + diff);
  } else {  // Eq. 10 and 12
    const double sum = (px + c(2) * py - qx + c(2) * qy) / c(1);
    const double diff = -c(1) * px + c(0) * py - c(1) * qx + c(0) * qy;
    pz = 0.5 * (sum + diff);
  }
  // The mirror pair: keep the member above the base.
  Eigen::Vector3d p(px, py, pz), cc = c;
  if (pz < 0.0) {
    p(2) = -pz;
    cc(0) = -c(0), cc(1) = -c(1);
  }
  out->push_back({p, cc, std::abs(p.squaredNorm() - l1sq), false});
}

// Sec. 3.5's branch: "if c1 = c2 = 0 is a real solution, c3 is a triple root" of Eq. 28. In
// floating point a triple root splits into three simple roots about (ε κ)^(1/3) apart (measured:
// 4e-6 to 5e-5 on seeded geometries), one real and a complex pair or three real ones, none of
// which gives c1 = c2 = 0 or a usable p_z (Eq. 32 divides by c1 or c2): before this branch,
// `paper` selected a wrong candidate for every pure rotation about z but 0° (issue 27, item 12).
// Three roots within kTripleRootCluster of each other and of the real axis are taken as one
// triple root. Distances are chordal, |a − b| / √((1 + |a|²)(1 + |b|²)): for real Cayley
// parameters c3 = tan(θ/2) that is |sin((θa − θb)/2)|, a distance between rotation angles, where
// |a − b| / (1 + |a|) is not (near a half turn the three roots lie 1.3 apart at c3 ≈ 90, 2e-4 of
// the angle), and c3 = ±∞ is one point. Of several such triples the tightest is taken first. The
// triple's mean (accurate to (ε κ)^(2/3): the first-order terms of the three cube roots cancel)
// is refined by Newton's method on s'' (a triple root of s is a simple root of s'') and then on
// G1 (below); then c = (0, 0, c3), (p_x, p_y) from Eq. 31, p_z ≥ 0 from Eq. 33, and Newton's
// method on legs 1..6 (polish_six_legs). The candidate is scored by the seven legs
// (seven_leg_residual), the score of every candidate. On measured lengths the three roots lie
// farther apart (about linearly in the sensor's error: 2.5e-4 to 8e-3 for an error of 1e-4 of the
// mean length); within the tolerance the candidate is still offered, and the score decides.
constexpr double kTripleRootCluster = 1e-2;

// The roots within the tolerance of the real axis (chordally), by real part, each with 1 + |z|²
// for the chordal distances (compared squared and multiplied out: no division where nothing is
// near).
struct NearRealRoots {
  std::array<double, 8> x, y, q;  // real part, imaginary part, 1 + |z|²
  int m = 0;
};

// The screen, on every solve: whether three consecutive near-real roots (cyclically: c3 = ±∞ is
// one point, a half turn) have both gaps within the tolerance. Where not (Table 1), nothing
// more is computed. Inlined, with plain arrays of the parts and each gap computed once: as a
// function with arrays of std::complex it cost 537 instructions on Table 1 (2 % of
// `core/paper_solve`).
[[gnu::always_inline]] inline bool triple_root_possible(
    const std::vector<std::complex<double>>& roots, NearRealRoots* r) {
  constexpr double tol2 = kTripleRootCluster * kTripleRootCluster;
  int m = 0;
  for (const auto& root : roots) {
    const double x = root.real(), y = root.imag(), x2 = x * x, y2 = y * y;
    const double q_root = 1.0 + x2 + y2;
    if (!(y2 <= tol2 * q_root * (1.0 + x2)) || m == 8) continue;
    int i = m++;
    for (; i > 0 && r->x[i - 1] > x; --i) {
      r->x[i] = r->x[i - 1], r->y[i] = r->y[i - 1], r->q[i] = r->q[i - 1];
    }
    r->x[i] = x, r->y[i] = y, r->q[i] = q_root;
  }
  r->m = m;
  if (m < 3) return false;
  const auto near = [&](int a, int b) {
    const double dx = r->x[a] - r->x[b], dy = r->y[a] - r->y[b];
    return dx * dx + dy * dy <= tol2 * r->q[a] * r->q[b];
  };
  const bool first_gap = near(0, 1);
  bool previous_gap = first_gap;
  for (int i = 1; i < m; ++i) {
    const bool gap = near(i, i + 1 < m ? i + 1 : 0);
    if (previous_gap && gap) return true;
    previous_gap = gap;
  }
  return previous_gap && first_gap;
}

// Sec. 3.5's candidates from the near-real roots that passed the screen.
[[gnu::noinline]] void triple_root_candidates(const Elimination& e, const LegRows& rows,
                                              const Geometry& d, const NearRealRoots& r,
                                              std::vector<Candidate>* out) {
  constexpr double tol2 = kTripleRootCluster * kTripleRootCluster;
  const int m = r.m;
  std::array<std::complex<double>, 8> z;
  std::array<double, 8> qz;
  for (int i = 0; i < m; ++i) z[i] = {r.x[i], r.y[i]}, qz[i] = r.q[i];
  const auto chordal2 = [&](int a, int b) { return std::norm(z[a] - z[b]) / (qz[a] * qz[b]); };
  std::array<bool, 8> used{};
  for (;;) {
    // The tightest three consecutive roots, cyclically.
    std::array<int, 8> idx;
    int n = 0;
    for (int i = 0; i < m; ++i) {
      if (!used[i]) idx[n++] = i;
    }
    if (n < 3) return;
    int best = -1;
    double best_spread = tol2;
    for (int k = 0; k < (n == 3 ? 1 : n); ++k) {
      const int a = idx[k], b = idx[(k + 1) % n], c = idx[(k + 2) % n];
      const double spread = std::max({chordal2(a, b), chordal2(b, c), chordal2(a, c)});
      if (spread <= best_spread) best = k, best_spread = spread;
    }
    if (best < 0) return;
    const std::array<int, 3> three = {idx[best], idx[(best + 1) % n], idx[(best + 2) % n]};
    for (int i : three) used[i] = true;
    // Their mean, in −1/z where all three are beyond ±1 (a cluster may straddle ±∞).
    bool far = true;
    for (int i : three) far = far && std::abs(z[i].real()) > 1.0;
    std::complex<double> mean = 0.0;
    for (int i : three) mean += (far ? -1.0 / z[i] : z[i]) / 3.0;
    if (far) {
      if (mean == 0.0) continue;  // a half turn: c3 infinite (paper_solve turns the frame)
      mean = -1.0 / mean;
    }
    const double centre = mean.real();
    const auto in_cluster = [&](double c) {
      const double dc = c - centre;
      return dc * dc <= tol2 * (1.0 + c * c) * (1.0 + centre * centre);
    };
    double c3 = centre;
    for (int step = 0; step < 3; ++step) {  // Newton's method on s''
      double d2 = 0.0, d3 = 0.0;            // s''(c3) and s'''(c3), by Horner's rule
      for (int k = 8; k >= 2; --k) {
        d3 = d3 * c3 + d2;
        d2 = d2 * c3 + k * (k - 1) * e.s.a[k];
      }
      if (!(d3 != 0.0)) break;
      const double next = c3 - d2 / d3;
      if (!in_cluster(next)) break;  // left the cluster: keep the last
      c3 = next;
    }
    // At c1 = c2 = 0, Eq. 16 is G1(c3) = 0 and G2(c3) = 0: the triple root is their common root,
    // a simple root of the quadratic G1 (legs 1..6), which Newton's method gives to rounding
    // (measured on 1000 constructed poses: the pose to 5e-12 of the mean length, against 2e-10
    // from s'' alone).
    const Poly<3>& G1 = e.g1.G;
    for (int step = 0; step < 3; ++step) {
      const double slope = G1.a[1] + 2.0 * G1.a[2] * c3;
      if (!(slope != 0.0)) break;
      const double next = c3 - G1(c3) / slope;
      if (!in_cluster(next)) break;  // a double root of G1: keep the last
      c3 = next;
    }
    const Eigen::Vector3d c(0.0, 0.0, c3);
    const Eigen::Vector4d u = eq31(e, rows, c);
    const double l1sq = d.lengths(0) * d.lengths(0);
    const double pz = std::sqrt(std::max(0.0, l1sq - u(0) * u(0) - u(1) * u(1)));  // Eq. 33
    Eigen::Vector3d p(u(0), u(1), pz);
    Eigen::Matrix3d R = cayley_rotation(c);
    polish_six_legs(d, p, R);
    const Eigen::Quaterniond q(R);
    out->push_back({p, q.vec() / q.w(), seven_leg_residual(d, p, R), true});
  }
}

PaperSolution solve_once(const Data& in) {
  PaperSolution out;
  const Normalized n = normalized(in);
  const auto& L = n.d.lengths;
  const LegRows rows = leg_rows(n.d);
  Elimination e;
  if (!eliminate(rows, &e, &out.reason)) return out;
  std::copy(e.s.a.begin(), e.s.a.end(), out.polynomial.begin());
  double biggest = 0.0;
  for (double v : out.polynomial) biggest = std::max(biggest, std::abs(v));
  if (!(std::abs(e.s.a[8]) > 1e-12 * biggest)) {
    out.reason =
        "the leading coefficient of the degree-8 polynomial vanishes (a rotation near "
        "180 degrees, where the Cayley vector is infinite, or a special geometry)";
    return out;
  }

  out.roots = polynomial_roots(out.polynomial);
  if (out.roots.empty()) {
    out.reason = "the QR iteration for the roots of Eq. 28 did not converge";
    return out;
  }
  const double l1sq = L(0) * L(0);
  out.candidates.reserve(8);  // at most one per root
  for (const auto& root : out.roots) {
    // Real: |Im| <= 1e-8 (1 + |root|), with |root| bounded by |Re| + |Im| (std::abs of a
    // complex goes through hypot, a tenth of the whole solve for eight roots).
    if (std::abs(root.imag()) > 1e-8 * (1.0 + std::abs(root.real()) + std::abs(root.imag()))) {
      continue;
    }
    candidates_at_root(e, rows, l1sq, root, &out.candidates);
  }
  if (NearRealRoots near_real; triple_root_possible(out.roots, &near_real)) {
    triple_root_candidates(e, rows, n.d, near_real, &out.candidates);
  }
  if (out.candidates.empty()) {
    out.reason = "no real candidate pose: every real root gave complex c1 or c2";
    return out;
  }
  const auto best = std::min_element(out.candidates.begin(), out.candidates.end(),
                                     [](const Candidate& x, const Candidate& y) {
                                       return x.selection_residual < y.selection_residual;
                                     });
  Eigen::Vector3d p = best->p;
  Eigen::Matrix3d R = cayley_rotation(best->c);
  out.triple_root = best->triple_root;
  // The polish's equations (legs 2..7 against leg 1) do not contain p_z at c1 = c2 = 0: its
  // Jacobian is singular there, so the Sec. 3.5 pose is not refined by it.
  if (!best->triple_root) {
    bool converged;
    out.polish_steps = polish(n.d.base, n.d.platform, L, p, R, &converged);
    // Not converged in kMaxPolishSteps: measured only near a pure rotation about z (12 of
    // 10,000 poses with tilts of 1e-10 to 3e-2 rad; none of 8,000 seeded poses with exact or
    // noisy lengths), where the six equations lose p_z. Newton's method on legs 1..6 finishes.
    if (!converged) out.six_leg_polish = polish_six_legs(n.d, p, R);
  }
  // Back to the caller's frames: p' = p + R b_1 − a_1  =>  p = p' − R b_1 + a_1.
  const Eigen::Quaterniond q(R);
  out.c = q.vec() / q.w();
  out.R = R;
  out.p = n.unit * p - out.R * n.b1 + n.a1;
  for (auto& cand : out.candidates) {
    cand.p = n.unit * cand.p - cayley_rotation(cand.c) * n.b1 + n.a1;
    cand.selection_residual *= n.unit * n.unit;
  }
  out.ok = true;
  return out;
}

// Not inlined into polynomial_roots's flattened fast path.
[[gnu::noinline]] std::vector<std::complex<double>> companion_roots(
    const std::array<double, 9>& s) {
  const Eigen::Matrix<double, 9, 1> coeffs(s.data());
  Eigen::internal::companion<double, 8> companion(coeffs);
  companion.balance();
  // The (balanced) companion matrix is already upper Hessenberg: go straight to the real Schur
  // form, then read the eigenvalues off its 1×1 and 2×2 diagonal blocks.
  using Matrix8d = Eigen::Matrix<double, 8, 8>;
  Eigen::RealSchur<Matrix8d> schur;
  schur.computeFromHessenberg(Matrix8d(companion.denseMatrix()), Matrix8d::Identity(), false);
  std::vector<std::complex<double>> roots;
  if (schur.info() != Eigen::Success) return roots;
  const Matrix8d& T = schur.matrixT();
  for (int i = 0; i < 8;) {
    if (i == 7 || T(i + 1, i) == 0.0) {
      roots.emplace_back(T(i, i), 0.0);
      ++i;
    } else {  // eigenvalues of [[t11, t12], [t21, t22]]: mid ± sqrt(half² + t12 t21)
      const double t11 = T(i, i), t12 = T(i, i + 1), t21 = T(i + 1, i), t22 = T(i + 1, i + 1);
      const double mid = 0.5 * (t11 + t22), half = 0.5 * (t11 - t22);
      const double disc = half * half + t12 * t21;
      if (disc >= 0.0) {
        roots.emplace_back(mid + std::sqrt(disc), 0.0);
        roots.emplace_back(mid - std::sqrt(disc), 0.0);
      } else {
        roots.emplace_back(mid, std::sqrt(-disc));
        roots.emplace_back(mid, -std::sqrt(-disc));
      }
      i += 2;
    }
  }
  return roots;
}

// The pieces of polynomial_roots's fast path; it is flattened, so they are inlined into it.
using C = std::complex<double>;
using A8 = Eigen::Array<double, 8, 1>;

// Starts (Bini 1996): the upper convex hull of the points (i, log|s_i|) splits the roots
// into groups by modulus. A hull edge from i to j says that j − i roots have moduli near
// (|s_i| / |s_j|)^(1/(j−i)); they start evenly on that circle, turned off the real axis (and
// from group to group) so that no start is real or symmetric.
// The hull's vertices, increasing, into `hull`; returns their number.
inline int upper_hull(const std::array<double, 9>& logs, std::array<int, 9>& hull) {
  int nh = 0;
  for (int i = 0; i < 9; ++i) {
    if (!std::isfinite(logs[i])) continue;
    // Pop while the last hull point lies on or below the chord from the one before it to i.
    while (nh >= 2 && (logs[hull[nh - 1]] - logs[hull[nh - 2]]) * (i - hull[nh - 2]) <=
                          (logs[i] - logs[hull[nh - 2]]) * (hull[nh - 1] - hull[nh - 2])) {
      --nh;
    }
    hull[nh++] = i;
  }
  return nh;
}

// The eight starts from the hull (upper_hull) of the points (i, log|s_i|).
inline std::array<C, 8> starts(const std::array<double, 9>& s) {
  std::array<double, 9> logs;
  for (int i = 0; i < 9; ++i) {
    logs[i] = s[i] != 0.0 ? std::log(std::abs(s[i])) : -std::numeric_limits<double>::infinity();
  }
  std::array<int, 9> hull;
  const int nh = upper_hull(logs, hull);
  std::array<C, 8> z;
  int placed = 0;
  if (hull[0] > 0) {  // s_0 = 0: zero roots (a start at 0 is returned at once below)
    for (; placed < hull[0]; ++placed) z[placed] = 0.0;
  }
  // The angles 2πm/n + 2πe/8 + 0.4 as rotations: the group's first start by the tabulated
  // unit vector of 2πe/8 + 0.4, the next ones by repeated turns through 2π/n (no sincos).
  static const std::array<C, 8> kGroupStart = [] {
    std::array<C, 8> t;
    for (int e = 0; e < 8; ++e) t[e] = std::polar(1.0, 2.0 * M_PI * e / 8.0 + 0.4);
    return t;
  }();
  static const std::array<C, 9> kTurn = [] {
    std::array<C, 9> t;
    for (int n = 1; n <= 8; ++n) t[n] = std::polar(1.0, 2.0 * M_PI / n);
    return t;
  }();
  for (int e = 0; e + 1 < nh; ++e) {
    const int n = hull[e + 1] - hull[e];
    const double ratio = std::abs(s[hull[e]] / s[hull[e + 1]]);
    const double radius = n == 1   ? ratio
                          : n == 2 ? std::sqrt(ratio)
                                   : std::exp((logs[hull[e]] - logs[hull[e + 1]]) / n);
    double x = radius * kGroupStart[e].real(), y = radius * kGroupStart[e].imag();
    const double tc = kTurn[n].real(), ts = kTurn[n].imag();
    for (int m = 0; m < n; ++m, ++placed) {
      z[placed] = C(x, y);
      const double nx = x * tc - y * ts;
      y = x * ts + y * tc, x = nx;
    }
  }
  return z;
}

// p(z_k) and p'(z_k) with real arithmetic only (the coefficients are real): divide p by the
// real quadratic D(t) = (t − z)(t − z̄) = t² − r t − q, r = 2x, q = −|z|² (Bairstow's
// recurrence b_i = s_i + r b_(i+1) + q b_(i+2)), p(t) = Q(t) D(t) + b_1 (t − r) + b_0, so
//   p(z) = b_1 (z − r) + b_0 = (b_0 − x b_1) + i y b_1,
//   p'(z) = Q(z) D'(z) + b_1 = 2iy Q(z) + b_1,
// and Q(z) the same way from Q's division by D (c_i = b_i + r c_(i+1) + q c_(i+2)):
//   Q(z) = (c_2 − x c_3) + i y c_3,  p'(z) = (b_1 − 2y² c_3) + 2iy (c_2 − x c_3).
// Half the operations of complex Horner for p and p'. At y = 0 this is two successive
// divisions by t − x, as stable as Horner's rule.
inline void evaluate(const std::array<double, 9>& s, const A8& re, const A8& im, A8& pr, A8& pi,
                     A8& dr, A8& di) {
  const A8 r = 2.0 * re, q = -(re * re + im * im);
  A8 b2 = A8::Constant(s[8]), b1 = s[7] + r * s[8];  // b_8, b_7
  A8 c2 = b2, c1 = b1 + r * b2;                      // c_8, c_7
  for (int i = 6; i >= 2; --i) {  // b_i and c_i; afterwards b1 = b_2, c1 = c_2, c2 = c_3
    const A8 b = s[i] + r * b1 + q * b2;
    b2 = b1, b1 = b;
    const A8 c = b + r * c1 + q * c2;
    c2 = c1, c1 = c;
  }
  const A8 bb1 = s[1] + r * b1 + q * b2;   // b_1
  const A8 bb0 = s[0] + r * bb1 + q * b1;  // b_0
  pr = bb0 - re * bb1, pi = im * bb1;
  dr = bb1 - 2.0 * im * im * c2, di = 2.0 * im * (c1 - re * c2);
}

// Σ_j 1 / (z_k − z_j): one reciprocal per pair k < j, the 28 pairs' divisions in packets
// of their own (the division unit's throughput bounds the sweep), stored antisymmetrically
// in W and summed along rows.
inline void reciprocal_sums(const A8& re, const A8& im, A8& sr, A8& si) {
  static constexpr std::array<int, 28> kPairK = {0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 2,
                                                 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 5, 5, 6};
  static constexpr std::array<int, 28> kPairJ = {1, 2, 3, 4, 5, 6, 7, 2, 3, 4, 5, 6, 7, 3,
                                                 4, 5, 6, 7, 4, 5, 6, 7, 5, 6, 7, 6, 7, 7};
  Eigen::Array<double, 28, 1> ur, ui;
  for (int m = 0; m < 28; ++m) {
    ur[m] = re[kPairK[m]] - re[kPairJ[m]], ui[m] = im[kPairK[m]] - im[kPairJ[m]];
  }
  const Eigen::Array<double, 28, 1> inv = (ur * ur + ui * ui).inverse();
  const Eigen::Array<double, 28, 1> wr_pair = ur * inv, wi_pair = -ui * inv;
  Eigen::Array<double, 8, 8> wr, wi;  // column j, row k: 1 / (z_k − z_j)
  for (int k = 0; k < 8; ++k) wr(k, k) = 0.0, wi(k, k) = 0.0;
  for (int m = 0; m < 28; ++m) {
    const int k = kPairK[m], j = kPairJ[m];
    wr(k, j) = wr_pair[m], wi(k, j) = wi_pair[m];
    wr(j, k) = -wr_pair[m], wi(j, k) = -wi_pair[m];
  }
  sr = wr.rowwise().sum(), si = wi.rowwise().sum();
}

// One Aberth sweep over the roots not yet frozen (`done`), `remaining` of them.
inline void aberth_sweep(const std::array<double, 9>& s, A8& re, A8& im, std::array<bool, 8>& done,
                         std::array<double, 8>& previous_step2, int& remaining) {
  A8 pr, pi, dr, di, sr, si;
  evaluate(s, re, im, pr, pi, dr, di);
  reciprocal_sums(re, im, sr, si);

  // Aberth's correction (p/p') / (1 − (p/p') Σ) written as one division: p / (p' − p Σ).
  const A8 er = dr - (pr * sr - pi * si), ei = di - (pr * si + pi * sr);
  const A8 en = (er * er + ei * ei).inverse();
  const A8 str = (pr * er + pi * ei) * en, sti = (pi * er - pr * ei) * en;
  // Frozen when the step is below 1e-10 of the root, or when it is below 1e-4 and the last
  // two steps show the cubic convergence of a simple root, h_n ≈ K h_(n−1)³ with K h_n³ =
  // h_n⁴ / h_(n−1)³ below 1e-13 of the root (compared squared: h_n⁸ / h_(n−1)⁶). That saves
  // the sweep that would only confirm convergence, but the error left is then h_n² times the
  // other roots' errors rather than K h_n³ (Table 1: 2e-12 for −1.8996), so every root takes
  // Newton steps after the last sweep (quadratic: that error squared, newton_steps). Linear
  // convergence (a multiple root: h_n ≈ ρ h_(n−1)) gives ρ⁴ h_(n−1), not small, so such roots
  // stop only at 1e-10. A NaN step (coinciding iterates) freezes too; the result is then not
  // finite and the companion matrix answers instead (polynomial_roots).
  // Frozen roots keep their value; an exact root (p = 0) takes no step and is frozen.
  for (int k = 0; k < 8; ++k) {
    if (done[k]) continue;
    const bool exact = pr[k] == 0.0 && pi[k] == 0.0;
    const double h2 = exact ? 0.0 : str[k] * str[k] + sti[k] * sti[k];
    if (!exact) re[k] -= str[k], im[k] -= sti[k];
    const double z2 = 1.0 + re[k] * re[k] + im[k] * im[k], p2 = previous_step2[k];
    const double h4 = h2 * h2;
    if (!(h2 > 1e-20 * z2) ||
        (h2 < 1e-8 * z2 && p2 < 1e-2 * z2 && h4 * h4 < 1e-26 * z2 * p2 * p2 * p2)) {
      done[k] = true, --remaining;
    }
    previous_step2[k] = h2;
  }
}

// Two Newton steps z − p/p' on all eight (an exact root, p = 0, stays). The sweeps' tests
// are relative to 1 + |z|, so a root near 0 may be frozen with an error of 1e-8 that is large
// beside the root: one step leaves K e² (K ≈ 1/separation: 1.7e-14 for c3 = −4.6e-4 among
// roots 6e-3 apart, seed 3007 of the default suite), the second rounding relative to the
// root itself.
inline void newton_steps(const std::array<double, 9>& s, A8& re, A8& im) {
  for (int pass = 0; pass < 2; ++pass) {
    A8 pr, pi, dr, di;
    evaluate(s, re, im, pr, pi, dr, di);
    const A8 dn = (dr * dr + di * di).inverse();
    const auto moves = pr != 0.0 || pi != 0.0;
    re -= moves.select((pr * dr + pi * di) * dn, 0.0);
    im -= moves.select((pi * dr - pr * di) * dn, 0.0);
  }
}

}  // namespace

// Flattened so that the Eigen array expressions of a sweep are inlined into packets (the
// pieces above included).
[[gnu::flatten]] std::vector<std::complex<double>> polynomial_roots(const std::array<double, 9>& s,
                                                                    bool force_companion) {
  if (force_companion) return companion_roots(s);
  std::array<C, 8> z = starts(s);
  // Real and imaginary parts held apart, as Eigen arrays of the eight roots: every step below
  // runs on all eight at once in SIMD packets (std::complex's operators would guard against
  // overflow and NaN, which these dimensionless values never approach). Each sweep updates all
  // roots from the previous sweep's values (Jacobi order), so the eight Horner chains are
  // independent and run side by side. A converged root is frozen (aberth_sweep's test); the
  // others keep iterating against it.
  A8 re, im;
  for (int k = 0; k < 8; ++k) re[k] = z[k].real(), im[k] = z[k].imag();
  std::array<bool, 8> done{};
  std::array<double, 8> previous_step2{};  // no history: the freezing test needs two steps
  int remaining = 8;
  for (int sweep = 0; sweep < 100 && remaining > 0; ++sweep) {
    aberth_sweep(s, re, im, done, previous_step2, remaining);
  }
  if (remaining > 0) return companion_roots(s);
  newton_steps(s, re, im);
  if (!re.allFinite() || !im.allFinite()) return companion_roots(s);
  // Conjugate pairs are exact conjugates in exact arithmetic; real roots keep a rounding-size
  // imaginary part, which the caller's real test removes.
  for (int k = 0; k < 8; ++k) z[k] = C(re[k], im[k]);
  return std::vector<C>(z.begin(), z.end());
}

PaperSolution paper_solve(const Data& in) {
  PaperSolution first = solve_once(in);
  if (first.ok || first.reason.find("leading coefficient") == std::string::npos) return first;
  const Eigen::Matrix3d Rz =
      Eigen::AngleAxisd(kPreRotation, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Data turned = in;
  turned.platform = Rz * in.platform;
  PaperSolution out = solve_once(turned);
  out.pre_rotation = kPreRotation;
  if (!out.ok) {
    out.reason = first.reason + "; again after turning the platform frame: " + out.reason;
    return out;
  }
  // x = p + R' b' = p + R' R_z b: the caller's rotation is R' R_z.
  out.R = out.R * Rz;
  out.c = cayley_vector(out.R);
  for (auto& cand : out.candidates) cand.c = cayley_vector(cayley_rotation(cand.c) * Rz);
  return out;
}

double sensor_mismatch(const Data& data, double l7, PaperSolution* solution) {
  Data d = data;
  d.lengths(6) = l7;
  PaperSolution s = paper_solve(d);
  // Eq. 34–35 in the shifted frame, where |p'| is leg 1's length.
  const Eigen::Vector3d p_shifted = s.p + s.R * data.platform.col(0) - data.base.col(0);
  const double D = s.ok ? p_shifted.squaredNorm() - data.lengths(0) * data.lengths(0)
                        : std::numeric_limits<double>::quiet_NaN();
  if (solution) *solution = std::move(s);
  return D;
}

CorrectedSolution paper_corrected(const Data& data, double epsilon, double tol, int max_steps) {
  CorrectedSolution out;
  double l7 = data.lengths(6);
  const double l1sq = data.lengths(0) * data.lengths(0);
  for (out.steps = 0; out.steps <= max_steps; ++out.steps) {
    const double D = sensor_mismatch(data, l7, &out.solution);
    if (!out.solution.ok) return out;
    if (std::abs(D) <= tol * l1sq || out.steps == max_steps) break;
    const double D_eps = sensor_mismatch(data, l7 + epsilon);
    if (!std::isfinite(D_eps) || D_eps == D) {
      out.solution.ok = false;
      out.solution.reason = "the secant step of Eq. 36 is undefined (D does not change with L7)";
      return out;
    }
    const double step = D * epsilon / (D_eps - D);  // Eq. 36
    // A step below the resolution asked (tol of L7) means D is at its rounding floor: the
    // elimination and polish give the pose to about cond · ε, 1e-12 L_1² on some geometries
    // (seed 3007 of the default suite: exact lengths, D = 1.4e-12 L_1²), where further secant
    // steps only alternate between two values 4e-14 apart. L7 is then converged.
    if (std::abs(step) <= tol * std::abs(l7)) break;
    l7 -= step;
    out.history.push_back(l7);
  }
  out.corrected_sensor_length = l7;
  if (out.steps == max_steps) {
    out.solution.reason =
        "the sensor correction did not converge in " + std::to_string(max_steps) + " steps";
  }
  return out;
}

}  // namespace kinbench::stewart
