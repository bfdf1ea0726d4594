// Small scalar-generic 3-D helpers for residual models (double, Jet and nested Jet alike).
#pragma once

#include "core/model.h"

namespace kinbench {

template <class T>
T dot3(const T* a, const T* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

template <class T>
void cross3(const T* a, const T* b, T* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

// Rotates p by the rotation vector w (axis * angle, radians): Rodrigues' formula
//   R p = a p + b (w x p) + c (w . p) w,  a = cos θ, b = sin θ / θ, c = (1 - cos θ) / θ².
// For θ² < 1e-2 the three coefficients are their Taylor series in θ² through θ⁸, whose
// truncation error (< θ¹⁰/10! < 3e-17) is below double precision. Unlike a first-order
// small-angle branch this keeps first *and second* derivatives exact at and near θ = 0, which
// the exact Hessian of Ipopt relies on.
template <class T>
void rotate_by_rotation_vector(const T* w, const T* p, T* out) {
  const T theta2 = dot3(w, w);
  T a, b, c;
  if (value_of(theta2) < 1e-2) {
    const T t2 = theta2, t4 = t2 * t2, t6 = t4 * t2, t8 = t4 * t4;
    a = lift<T>(1.0) - t2 / lift<T>(2.0) + t4 / lift<T>(24.0) - t6 / lift<T>(720.0) +
        t8 / lift<T>(40320.0);
    b = lift<T>(1.0) - t2 / lift<T>(6.0) + t4 / lift<T>(120.0) - t6 / lift<T>(5040.0) +
        t8 / lift<T>(362880.0);
    c = lift<T>(0.5) - t2 / lift<T>(24.0) + t4 / lift<T>(720.0) - t6 / lift<T>(40320.0) +
        t8 / lift<T>(3628800.0);
  } else {
    using std::cos;
    using std::sin;
    using std::sqrt;
    const T theta = sqrt(theta2);
    a = cos(theta);
    b = sin(theta) / theta;
    c = (lift<T>(1.0) - a) / theta2;
  }
  T wxp[3];
  cross3(w, p, wxp);
  const T wp = dot3(w, p);
  for (int i = 0; i < 3; ++i) out[i] = a * p[i] + b * wxp[i] + c * wp * w[i];
}

}  // namespace kinbench
