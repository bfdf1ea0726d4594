// Exact polynomial arithmetic for the elimination of Lee & Shim (2001): univariate
// polynomials in c3. Coefficients are built by multiplying and adding the matrix entries'
// polynomials, never by sampling and fitting.
#pragma once

#include <algorithm>
#include <array>

namespace kinbench::stewart {

// a_0 + a_1 x + ... + a_(N−1) x^(N−1). The number of coefficients is part of the type, so
// the degree bounds of the elimination (paper.cc: G_i quadratic, T3j linear, U_i cubic, the
// result of degree 8) are checked by the compiler, and every product and sum is a loop of
// known length that the compiler unrolls (no heap, no branches on sizes).
template <int N>
struct Poly {
  static_assert(N >= 1);
  std::array<double, N> a{};

  double operator()(double x) const {
    double v = a[N - 1];
    for (int i = N - 2; i >= 0; --i) v = v * x + a[i];
    return v;
  }
};

template <int N, int M>
Poly<std::max(N, M)> operator+(const Poly<N>& p, const Poly<M>& q) {
  Poly<std::max(N, M)> r;
  for (int i = 0; i < N; ++i) r.a[i] = p.a[i];
  for (int i = 0; i < M; ++i) r.a[i] += q.a[i];
  return r;
}
template <int N>
Poly<N> operator-(const Poly<N>& p) {
  Poly<N> r;
  for (int i = 0; i < N; ++i) r.a[i] = -p.a[i];
  return r;
}
template <int N, int M>
Poly<std::max(N, M)> operator-(const Poly<N>& p, const Poly<M>& q) {
  return p + (-q);
}
template <int N, int M>
Poly<N + M - 1> operator*(const Poly<N>& p, const Poly<M>& q) {
  Poly<N + M - 1> r;
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < M; ++j) r.a[i + j] += p.a[i] * q.a[j];
  }
  return r;
}
template <int N>
Poly<N> operator*(const Poly<N>& p, double c) {
  Poly<N> r;
  for (int i = 0; i < N; ++i) r.a[i] = p.a[i] * c;
  return r;
}

}  // namespace kinbench::stewart
