// stewart_fk: the platform pose from seven measured lengths (six legs, one extra sensor).
//
//   r_i = |p + R b_i − a_i| − L_i,  i = 1..7        (Lee & Shim 2001, Eq. 1–2)
//
// Worked example (Table 1, with L_6 = 12.6806939873179, see paper.h): p = [1, 2, 10],
// c = [1, 2, 3] makes every r_i zero.
//
// Lengths are normalised by the mean measured length L̄ (p and the residuals in units of L̄),
// so one set of tolerances serves any platform size.
// * CayleyFormulation — x = [p/L̄, c]: the paper's parameters (Eq. 3–5); singular at 180°,
//   where |c| → ∞.
// * RotvecFormulation — x = [p/L̄, w], w the rotation vector (geometry.h): no 180° singularity.
// With seven lengths for six unknowns both are least squares: over noisy lengths they are a
// second kind of sensor correction, spreading the inconsistency over all seven legs.
#pragma once

#include <array>

#include "problems/geometry.h"

namespace kinbench::stewart {

// R(c) p for the Cayley vector c: R = (I − C)⁻¹(I + C) (Eq. 3–5).
template <class T>
void rotate_by_cayley(const T* c, const T* p, T* out) {
  const T c1 = c[0], c2 = c[1], c3 = c[2];
  const T one = lift<T>(1.0), two = lift<T>(2.0);
  const T inv = one / (one + c1 * c1 + c2 * c2 + c3 * c3);
  out[0] = ((one + c1 * c1 - c2 * c2 - c3 * c3) * p[0] + two * (c1 * c2 - c3) * p[1] +
            two * (c3 * c1 + c2) * p[2]) *
           inv;
  out[1] = (two * (c2 * c1 + c3) * p[0] + (one - c1 * c1 + c2 * c2 - c3 * c3) * p[1] +
            two * (c2 * c3 - c1) * p[2]) *
           inv;
  out[2] = (two * (c3 * c1 - c2) * p[0] + two * (c3 * c2 + c1) * p[1] +
            (one - c1 * c1 - c2 * c2 + c3 * c3) * p[2]) *
           inv;
}

struct Legs {
  std::array<std::array<double, 3>, 7> a, b;  // normalised joints
  std::array<double, 7> L;                    // normalised lengths
};

// kLegs = 7: the seven lengths (the backends' formulations); 6: the six legs alone (newton).
// The sizes are compile-time, so Ceres differentiates it with the fixed-size AutoDiff.
template <bool kCayley, int kLegs = 7>
struct PoseFormulation {
  static_assert(kLegs == 6 || kLegs == 7);
  static constexpr int kNumParameters = 6;
  static constexpr int kNumResiduals = kLegs;

  Legs legs;
  std::array<double, 6> x0{};

  int num_parameters() const { return kNumParameters; }
  int num_residuals() const { return kNumResiduals; }

  template <class T>
  bool residuals(const T* x, T* r) const {
    using std::sqrt;
    for (int i = 0; i < kLegs; ++i) {
      const T b[3] = {lift<T>(legs.b[i][0]), lift<T>(legs.b[i][1]), lift<T>(legs.b[i][2])};
      T rb[3];
      if constexpr (kCayley) {
        rotate_by_cayley(x + 3, b, rb);
      } else {
        rotate_by_rotation_vector(x + 3, b, rb);
      }
      T leg[3];
      for (int k = 0; k < 3; ++k) leg[k] = x[k] + rb[k] - lift<T>(legs.a[i][k]);
      r[i] = sqrt(dot3(leg, leg)) - lift<T>(legs.L[i]);
    }
    return true;
  }

  void initial_guess(double* x) const { std::copy(x0.begin(), x0.end(), x); }
};

using CayleyFormulation = PoseFormulation<true>;
using RotvecFormulation = PoseFormulation<false>;
using SixLegRotvecFormulation = PoseFormulation<false, 6>;

}  // namespace kinbench::stewart
