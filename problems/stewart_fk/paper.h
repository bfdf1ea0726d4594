// Lee & Shim (2001), "Real-Time Forward Kinematics of the 6-6 Stewart Platform with One Extra
// Linear Sensor": elimination to a degree-8 polynomial in c3, back-substitution and selection
// of the real pose (Sec. 3), and the correction of the sensor reading (Sec. 3.6).
//
// With the first joints at the origins (a_1 = b_1 = 0) and q = Rᵀp (Eq. 7), each of legs 2..7
// gives an equation linear in (p_x, p_y, q_x, q_y) (Eq. 8, 13):
//   −a_iᵀp + b_iᵀq + F_i(c) = 0,  F_i = −a_iᵀ R b_i + ½(|a_i|² + |b_i|² − L_i² + L_1²),
// and ΔF_i (Δ = 1 + |c|²) is a quadratic in c with monomials 1, c3, c3², c1², c1c2, c2².
// det M_6 = det M_7 = 0 (Eq. 15) give Φ1, Φ2 (Eq. 16); det M' = 0 with Eq. 17 as the last row
// gives Φ3 (Eq. 20); the 5×5 N of Eq. 22 gives Φ3' = U1 c1 + U2 c2 (Eq. 24); the 4×4 Q of
// Eq. 26 gives the degree-8 polynomial Σ s_i c3^i (Eq. 28). Every step is exact polynomial
// arithmetic on the matrix entries (polynomial.h).
//
// Roots: all eight, by the Aberth–Ehrlich iteration with the balanced companion matrix's
// eigenvalues as the fallback (polynomial_roots below), finished by two Newton steps on all
// eight. For each real root: (c1², c1c2, c2²) from Eq. 29, (c1, c2) from Eq. 30 (two signs),
// (p_x, p_y) from Eq. 31, p_z from Eq. 32; of each mirror pair (c, p) / (−c1, −c2, c3, p_x, p_y,
// −p_z) the one with p_z > 0 (platform above the base); then the candidate that best satisfies Eq.
// 33, |p|² = L_1². A solution with c1 = c2 = 0 (a pure rotation about z) makes c3 a triple root
// (Sec. 3.5), which rounding splits into three nearby roots: three roots that close are taken as
// one triple root, refined, with c = (0, 0, c3), (p_x, p_y) from Eq. 31 and p_z from Eq. 33,
// scored by the seven legs (paper.cc, triple_root_candidates). The selected pose is then refined
// by Newton's method on the same six equations, because the elimination's rounding is not
// backward stable for every geometry (paper.cc, polish).
//
// Misprints: Eq. 22 writes G_1 = g_1 + g_2 c_3 + g_3 c_3² for g_11 + g_12 c3 + g_13 c3²;
// Eq. 36's denominator prints D(L̄7) − D(L̄7) for D(L̄7') − D(L̄7) (Eq. 39 computes the latter).
// Table 1 prints L_6 = 17.2568826848884, a copy of L_4: the stated pose p = [1, 2, 10],
// c = [1, 2, 3] gives L_6 = 12.6806939873179 (problems/stewart_fk/tests/stewart_fk_test.cc).
#pragma once

#include <Eigen/Core>
#include <array>
#include <complex>
#include <string>
#include <vector>

#include "problems/stewart_fk/instances.h"
#include "problems/stewart_fk/polynomial.h"

namespace kinbench::stewart {

struct Candidate {
  Eigen::Vector3d p, c;
  // The largest | |p + R b_i − a_i|² − L_i² | over the seven legs: Eq. 33's | |p|² − L_1² | for
  // a candidate of the back-substitution (legs 2..7 hold relative to leg 1, so every leg has
  // that value), the fit of legs 2..7 for the c1 = c2 = 0 candidate of Sec. 3.5 (whose p_z is
  // taken from Eq. 33). The candidate with the smallest is selected.
  double selection_residual;
  bool triple_root = false;  // Sec. 3.5: c1 = c2 = 0 from a triple root of Eq. 28
};

struct PaperSolution {
  bool ok = false;
  std::string reason;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), c = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // R(c); also when c is infinite (half turn)
  int polish_steps = 0;      // Newton steps refining the selected pose (paper.cc: polish)
  bool triple_root = false;  // the selected pose is Sec. 3.5's c1 = c2 = 0 (rotation about z)
  // The polish on the six equations did not converge and Newton's method on legs 1..6 finished
  // it (near a pure rotation about z, where those equations lose p_z: paper.cc).
  bool six_leg_polish = false;
  double pre_rotation = 0.0;  // radians about z applied to the platform frame (see paper_solve)
  // s_0..s_8 of Eq. 28, lengths in units of their mean (zeros where the elimination failed); an
  // array, not a vector: one heap allocation less per solve.
  std::array<double, 9> polynomial{};
  std::vector<std::complex<double>> roots;  // all eight c3 roots
  std::vector<Candidate> candidates;        // real, p_z > 0 (in the data's frame), unpolished
};

// Newton steps on the elimination's own six equations refining the selected candidate: the
// elimination is not backward stable for every geometry (paper.cc, polish).
inline constexpr int kMaxPolishSteps = 2;

// All roots of Σ s_i x^i (degree 8, s_8 != 0). The fast path is the Aberth–Ehrlich
// simultaneous iteration (cubically convergent for simple roots), started on the circles of
// the Newton polygon of the coefficients (Bini 1996); if it has not converged in 100 sweeps
// (clustered or multiple roots converge only linearly), the eigenvalues of the balanced
// companion matrix are taken instead (Eigen's real Schur form). Both are tested to agree.
std::vector<std::complex<double>> polynomial_roots(const std::array<double, 9>& s,
                                                   bool force_companion = false);

// Forward kinematics from the seven lengths, no initial guess. When the leading coefficient
// of Eq. 28 vanishes (the relative rotation is a half turn, where c is infinite), the solve is
// repeated once with the platform frame turned by kPreRotation about z (b_i' = R_z b_i), which
// moves the rotation to be found, R R_zᵀ, away from the half turn; the pose is mapped back
// (R = R' R_z) and `pre_rotation` says so.
inline constexpr double kPreRotation = 1.0;
PaperSolution paper_solve(const Data& data);

struct CorrectedSolution {
  PaperSolution solution;
  double corrected_sensor_length = 0.0;
  int steps = 0;
  std::vector<double> history;  // L7 after each secant step
};

// Sec. 3.6: secant steps on L7 (Eq. 34–36) with perturbation epsilon until |D| <= tol·L1², or
// until a step would change L7 by at most tol·L7 (D at its rounding floor).
CorrectedSolution paper_corrected(const Data& data, double epsilon = 1e-3, double tol = 1e-12,
                                  int max_steps = 50);

// D(L7) of Eq. 34: |p̄|² − L_1² for the solution with the sensor reading L7.
double sensor_mismatch(const Data& data, double l7, PaperSolution* solution = nullptr);

}  // namespace kinbench::stewart
