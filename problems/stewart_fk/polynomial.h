// Exact polynomial arithmetic for the elimination of Lee & Shim (2001): univariate
// polynomials in c3. Coefficients are built by multiplying and adding the matrix entries'
// polynomials, never by sampling and fitting.
#pragma once

#include <algorithm>
#include <array>

namespace kinbench::stewart {

// a_0 + a_1 x + ... + a_d x^d, with a fixed capacity so that the elimination's arithmetic
// never touches the heap (every polynomial it forms has degree <= 8).
struct UPoly {
  static constexpr int kCapacity = 9;
  std::array<double, kCapacity> a{};
  int size = 1;  // number of coefficients held: degree + 1

  UPoly() = default;
  UPoly(std::initializer_list<double> c) : size(static_cast<int>(c.size())) {
    std::copy(c.begin(), c.end(), a.begin());
  }

  int degree() const { return size - 1; }
  bool is_zero() const {
    for (int i = 0; i < size; ++i) {
      if (a[i] != 0.0) return false;
    }
    return true;
  }
  double operator()(double x) const {
    double v = 0.0;
    for (int i = size - 1; i >= 0; --i) v = v * x + a[i];
    return v;
  }
  double derivative(double x) const {
    double v = 0.0;
    for (int k = size - 1; k >= 1; --k) v = v * x + k * a[k];
    return v;
  }
  friend UPoly operator+(const UPoly& p, const UPoly& q) {
    UPoly r;
    r.size = std::max(p.size, q.size);
    for (int i = 0; i < p.size; ++i) r.a[i] += p.a[i];
    for (int i = 0; i < q.size; ++i) r.a[i] += q.a[i];
    return r;
  }
  friend UPoly operator-(const UPoly& p) {
    UPoly r = p;
    for (int i = 0; i < r.size; ++i) r.a[i] = -r.a[i];
    return r;
  }
  friend UPoly operator-(const UPoly& p, const UPoly& q) { return p + (-q); }
  friend UPoly operator*(const UPoly& p, const UPoly& q) {
    UPoly r;
    r.size = std::min(kCapacity, p.size + q.size - 1);
    for (int i = 0; i < p.size; ++i) {
      if (p.a[i] == 0.0) continue;
      for (int j = 0; j < q.size; ++j) {
        // The elimination's degree bounds (paper.h) keep i + j below the capacity; a term
        // beyond it would be a bug, and is caught by the tests' reproduction of Eq. 28.
        if (i + j < kCapacity) r.a[i + j] += p.a[i] * q.a[j];
      }
    }
    return r;
  }
};

}  // namespace kinbench::stewart
