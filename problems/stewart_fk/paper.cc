#include "problems/stewart_fk/paper.h"

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <unsupported/Eigen/Polynomials>

namespace kinbench::stewart {
namespace {

// ΔF_i as a TriPoly (see paper.h), for planar a_i, b_i.
TriPoly delta_f(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double k) {
  const double ax = a(0), ay = a(1), bx = b(0), by = b(1);
  TriPoly f;
  f.at(0, 0, 0) = -(ax * bx + ay * by) + k;
  f.at(0, 0, 1) = 2.0 * (ax * by - ay * bx);
  f.at(0, 0, 2) = (ax * bx + ay * by) + k;
  f.at(2, 0, 0) = -(ax * bx - ay * by) + k;
  f.at(1, 1, 0) = -2.0 * (ax * by + ay * bx);
  f.at(0, 2, 0) = (ax * bx - ay * by) + k;
  return f;
}

double det3(const Eigen::Matrix3d& m) { return m.determinant(); }

}  // namespace

namespace {

PaperSolution solve_once(const Data& in) {
  PaperSolution out;
  // The method needs a_1 = b_1 = 0: shift both frames (and shift the pose back at the end).
  Data d = in;
  const Eigen::Vector3d a1 = in.base.col(0), b1 = in.platform.col(0);
  d.base.colwise() -= a1;
  d.platform.colwise() -= b1;
  const auto& a = d.base;
  const auto& b = d.platform;
  const auto& L = d.lengths;

  // Rows (legs 2..7, index 1..6): the constant part [−a_x −a_y b_x b_y] and ΔF.
  Eigen::Matrix<double, 6, 4> A;
  std::array<TriPoly, 6> f;
  for (int i = 1; i < 7; ++i) {
    A.row(i - 1) << -a(0, i), -a(1, i), b(0, i), b(1, i);
    const double k =
        0.5 * (a.col(i).squaredNorm() + b.col(i).squaredNorm() - L(i) * L(i) + L(0) * L(0));
    f[i - 1] = delta_f(a.col(i), b.col(i), k);
  }
  // Eq. 31 solves legs 2..5 for (p_x, p_y, q_x, q_y): their 4×4 block must be regular. It is
  // singular for special geometries (e.g. two of those legs with parallel joint vectors).
  {
    const Eigen::Matrix4d block = A.topRows<4>();
    const double size = block.cwiseAbs().maxCoeff();
    if (!(std::abs(block.determinant()) > 1e-10 * std::pow(size, 4))) {
      out.reason = "the 4x4 block of legs 2-5 (Eq. 13, 31) is singular for this geometry";
      return out;
    }
  }
  // Φ1, Φ2 (Eq. 15–16): det M = Σ_r F_r Cof(r, 5), the cofactors constant.
  auto phi_of_row = [&](int extra) {
    Eigen::Matrix<double, 5, 4> rows;
    rows.topRows<4>() = A.topRows<4>();
    rows.row(4) = A.row(extra);
    TriPoly phi;
    for (int r = 0; r < 5; ++r) {
      Eigen::Matrix4d minor;
      for (int i = 0, k = 0; i < 5; ++i) {
        if (i != r) minor.row(k++) = rows.row(i);
      }
      const double cofactor = ((r + 4) % 2 == 0 ? 1.0 : -1.0) * minor.determinant();
      phi += f[r < 4 ? r : extra].scaled(cofactor);
    }
    return phi;
  };
  const TriPoly phi1 = phi_of_row(4), phi2 = phi_of_row(5);

  // Φ3 (Eq. 18–20): last row m = [c1 − c2c3, c2 + c1c3, −c1 − c2c3, −c2 + c1c3, 0].
  std::array<TriPoly, 4> m;
  m[0].at(1, 0, 0) = 1, m[0].at(0, 1, 1) = -1;
  m[1].at(0, 1, 0) = 1, m[1].at(1, 0, 1) = 1;
  m[2].at(1, 0, 0) = -1, m[2].at(0, 1, 1) = -1;
  m[3].at(0, 1, 0) = -1, m[3].at(1, 0, 1) = 1;
  std::array<std::array<TriPoly::Term, 125>, 4> f_terms, m_terms;
  std::array<int, 4> nf{}, nm{};
  for (int k = 0; k < 4; ++k) {
    nf[k] = f[k].terms(f_terms[k]);
    nm[k] = m[k].terms(m_terms[k]);
  }
  TriPoly phi3;
  for (int r = 0; r < 4; ++r) {
    // Cof(r, 5) = (−1)^(r+5) det(rows ≠ r of A, then m): expand that minor along m.
    Eigen::Matrix<double, 3, 4> rest;
    for (int i = 0, k = 0; i < 4; ++i) {
      if (i != r) rest.row(k++) = A.row(i);
    }
    const double sign_r = ((r + 4) % 2 == 0) ? 1.0 : -1.0;
    for (int j = 0; j < 4; ++j) {
      Eigen::Matrix3d minor3;
      for (int col = 0, k = 0; col < 4; ++col) {
        if (col != j) minor3.col(k++) = rest.col(col);
      }
      const double sign_j = ((3 + j) % 2 == 0) ? 1.0 : -1.0;
      phi3.add_product(f_terms[r].data(), nf[r], m_terms[j].data(), nm[j],
                       sign_r * sign_j * det3(minor3));
    }
  }

  // The coefficients named in Eq. 16 and 20–21.
  auto g = [](const TriPoly& phi) {
    return std::array<UPoly, 4>{phi.in_c3(0, 0), UPoly{phi.at(2, 0, 0)}, UPoly{phi.at(1, 1, 0)},
                                UPoly{phi.at(0, 2, 0)}};
  };
  const auto g1 = g(phi1), g2 = g(phi2);  // {G, g4, g5, g6}
  const UPoly T1 = phi3.in_c3(1, 0), T2 = phi3.in_c3(0, 1);
  std::array<UPoly, 4> T3;
  for (int j = 0; j < 4; ++j) T3[j] = phi3.in_c3(3 - j, j);

  // N (Eq. 22): only its first column holds c1 and c2 (G1 c1, G2 c1, G1 c2, G2 c2,
  // T1 c1 + T2 c2), so expanding det N along it gives Φ3' = U1 c1 + U2 c2 (Eq. 24) with
  //   U1 = G1 K1 + G2 K2 + T1 K5,   U2 = G1 K3 + G2 K4 + T2 K5,
  // K_r the cofactors of that column (polynomials in c3 from the other four columns).
  const UPoly zero{0.0};
  // Rows 1–4 of those columns are constants (g_i4..g_i6), row 5 the linear T3j: a cofactor
  // K_r (r < 5) expands along the T3 row into 3×3 constant determinants; K_5 is constant.
  Eigen::Matrix4d G;
  G << g1[1].a[0], g1[2].a[0], g1[3].a[0], 0.0,  //
      g2[1].a[0], g2[2].a[0], g2[3].a[0], 0.0,   //
      0.0, g1[1].a[0], g1[2].a[0], g1[3].a[0],   //
      0.0, g2[1].a[0], g2[2].a[0], g2[3].a[0];
  std::array<UPoly, 5> K;
  for (int r = 0; r < 4; ++r) {
    Eigen::Matrix<double, 3, 4> rows;
    for (int i = 0, k = 0; i < 4; ++i) {
      if (i != r) rows.row(k++) = G.row(i);
    }
    UPoly cofactor{0.0};
    for (int col = 0; col < 4; ++col) {
      Eigen::Matrix3d m3;
      for (int c = 0, k = 0; c < 4; ++c) {
        if (c != col) m3.col(k++) = rows.col(c);
      }
      const double sign = ((3 + col) % 2 == 0) ? 1.0 : -1.0;  // T3 row is row 4 of the minor
      cofactor = cofactor + T3[col] * UPoly{sign * m3.determinant()};
    }
    K[r] = (r % 2 == 0) ? cofactor : -cofactor;
  }
  K[4] = UPoly{G.determinant()};  // (−1)^(4+0) = +1
  const UPoly U1 = g1[0] * K[0] + g2[0] * K[1] + T1 * K[4];
  const UPoly U2 = g1[0] * K[2] + g2[0] * K[3] + T2 * K[4];

  // Q (Eq. 26–28).
  const std::array<std::array<UPoly, 4>, 4> Q = {{{g1[0], g1[1], g1[2], g1[3]},
                                                  {g2[0], g2[1], g2[2], g2[3]},
                                                  {zero, U1, U2, zero},
                                                  {zero, zero, U1, U2}}};
  UPoly s = determinant<4>(Q);
  s.size = 9;
  out.polynomial.assign(s.a.begin(), s.a.end());
  double biggest = 0.0;
  for (double v : out.polynomial) biggest = std::max(biggest, std::abs(v));
  if (!(std::abs(s.a[8]) > 1e-12 * biggest)) {
    out.reason =
        "the leading coefficient of the degree-8 polynomial vanishes (a rotation near "
        "180 degrees, where the Cayley vector is infinite, or a special geometry)";
    return out;
  }

  std::array<double, 9> coefficients;
  std::copy(s.a.begin(), s.a.end(), coefficients.begin());
  out.roots = polynomial_roots(coefficients);
  if (out.roots.empty()) {
    out.reason = "the QR iteration for the roots of Eq. 28 did not converge";
    return out;
  }

  const double l1sq = L(0) * L(0);
  for (const auto& root : out.roots) {
    if (std::abs(root.imag()) > 1e-8 * (1.0 + std::abs(root))) continue;
    double c3 = root.real();
    for (int it = 0; it < 3; ++it) {  // Newton polish on Eq. 28
      const double dv = s.derivative(c3);
      if (dv == 0.0) break;
      c3 -= s(c3) / dv;
    }
    // Eq. 29 with the first unknown set to 1: (c1², c1c2, c2²).
    Eigen::Matrix3d m29;
    m29 << g1[1].a[0], g1[2].a[0], g1[3].a[0], g2[1].a[0], g2[2].a[0], g2[3].a[0], U1(c3), U2(c3),
        0.0;
    const Eigen::Vector3d rhs(-g1[0](c3), -g2[0](c3), 0.0);
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(m29);
    if (!lu.isInvertible()) continue;
    const Eigen::Vector3d sq = lu.solve(rhs);
    const double scale = 1.0 + std::abs(sq(0)) + std::abs(sq(2));
    if (sq(0) < -1e-9 * scale || sq(2) < -1e-9 * scale) continue;  // complex c1 or c2 (Sec. 3.5)
    std::vector<Eigen::Vector3d> cs;
    const bool c12_zero = std::abs(sq(0)) <= 1e-12 * scale && std::abs(sq(2)) <= 1e-12 * scale;
    if (c12_zero) {
      // Sec. 3.5: a real solution with c1 = c2 = 0 makes c3 a triple root.
      int multiplicity = 0;
      for (const auto& other : out.roots) {
        if (std::abs(other - root) <= 1e-5 * (1.0 + std::abs(root))) ++multiplicity;
      }
      if (multiplicity < 3) continue;
      cs.push_back({0.0, 0.0, c3});
    } else if (sq(0) > 1e-12 * scale) {  // Eq. 30
      const double c1 = std::sqrt(sq(0));
      cs.push_back({c1, sq(1) / c1, c3});
    } else {
      cs.push_back({0.0, std::sqrt(std::max(0.0, sq(2))), c3});
    }
    for (const Eigen::Vector3d& c : cs) {
      // Eq. 31: (p_x, p_y, q_x, q_y) from legs 2..5 with F at c.
      const double delta = 1.0 + c.squaredNorm();
      Eigen::Vector4d F;
      for (int r = 0; r < 4; ++r) {  // ΔF's six monomials (delta_f)
        const TriPoly& q = f[r];
        F(r) =
            (q.at(0, 0, 0) + c(2) * (q.at(0, 0, 1) + c(2) * q.at(0, 0, 2)) +
             c(0) * (c(0) * q.at(2, 0, 0) + c(1) * q.at(1, 1, 0)) + c(1) * c(1) * q.at(0, 2, 0)) /
            delta;
      }
      const Eigen::Vector4d u = A.topRows<4>().fullPivLu().solve(-F);
      const double px = u(0), py = u(1), qx = u(2), qy = u(3);
      double pz;
      if (c12_zero) {
        pz = std::sqrt(std::max(0.0, l1sq - px * px - py * py));  // Sec. 3.5 via Eq. 33
      } else if (c(0) != 0.0) {                                   // Eq. 32 with Eq. 11 and 12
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
      out.candidates.push_back({p, cc, std::abs(p.squaredNorm() - l1sq)});
    }
  }
  if (out.candidates.empty()) {
    out.reason = "no real candidate pose: every real root gave complex c1 or c2";
    return out;
  }
  const auto best = std::min_element(
      out.candidates.begin(), out.candidates.end(),
      [](const Candidate& x, const Candidate& y) { return x.eq33_residual < y.eq33_residual; });
  // Back to the caller's frames: p' = p + R b_1 − a_1  =>  p = p' − R b_1 + a_1.
  out.c = best->c;
  out.R = cayley_rotation(best->c);
  out.p = best->p - out.R * b1 + a1;
  for (auto& cand : out.candidates) cand.p = cand.p - cayley_rotation(cand.c) * b1 + a1;
  out.ok = true;
  return out;
}

Eigen::Vector3d cayley_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return std::tan(aa.angle() / 2.0) * aa.axis();
}

std::vector<std::complex<double>> companion_roots(const std::array<double, 9>& s) {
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

}  // namespace

std::vector<std::complex<double>> polynomial_roots(const std::array<double, 9>& s,
                                                   bool force_companion) {
  if (force_companion) return companion_roots(s);
  using C = std::complex<double>;
  // Start: a circle of radius |s0/s8|^(1/8) (the geometric mean of the moduli), rotated off
  // the real axis so that no start is real or symmetric.
  const double radius = std::pow(std::abs(s[0] / s[8]), 1.0 / 8.0);
  const double r0 = (std::isfinite(radius) && radius > 0.0) ? radius : 1.0;
  std::array<C, 8> z;
  for (int k = 0; k < 8; ++k) z[k] = std::polar(r0, 2.0 * M_PI * k / 8.0 + 0.4);
  // 1/w as conj(w)/|w|², which the compiler inlines (std::complex division is a library call
  // that guards against overflow the dimensionless roots here do not approach).
  auto inverse = [](C w) { return std::conj(w) / std::norm(w); };
  for (int sweep = 0; sweep < 100; ++sweep) {
    double largest_step = 0.0;
    for (int k = 0; k < 8; ++k) {
      C p = s[8], dp = 0.0;
      for (int i = 7; i >= 0; --i) {
        dp = dp * z[k] + p;
        p = p * z[k] + s[i];
      }
      if (p == 0.0) continue;  // an exact root
      const C ratio = p * inverse(dp);
      C sum = 0.0;
      for (int j = 0; j < 8; ++j) {
        if (j != k) sum += inverse(z[k] - z[j]);
      }
      const C step = ratio * inverse(1.0 - ratio * sum);
      z[k] -= step;
      largest_step = std::max(largest_step, std::norm(step) / (1.0 + std::norm(z[k])));
    }
    if (!(largest_step <= 1e-30)) continue;  // relative step below 1e-15
    // Converged: conjugate pairs are exact conjugates in exact arithmetic; real roots keep a
    // rounding-size imaginary part, which the caller's real test removes.
    return std::vector<C>(z.begin(), z.end());
  }
  return companion_roots(s);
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
    l7 -= D * epsilon / (D_eps - D);  // Eq. 36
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
