// Exact polynomial arithmetic for the elimination of Lee & Shim (2001): univariate
// polynomials in c3 and dense trivariate ones in (c1, c2, c3). Coefficients are built by
// multiplying and adding the matrix entries' polynomials, never by sampling and fitting.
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

// Determinant of an N×N matrix of polynomials by Laplace expansion along the rows: exact in the
// polynomial ring (no division), N! products, no allocation.
template <int N>
UPoly determinant(const std::array<std::array<UPoly, N>, N>& m, int row = 0,
                  unsigned used_columns = 0) {
  if (row == N) return UPoly{1.0};
  UPoly det{0.0};
  int sign_index = 0;  // position of the column among the unused ones
  for (int j = 0; j < N; ++j) {
    if (used_columns & (1u << j)) continue;
    if (!m[row][j].is_zero()) {
      const UPoly term = m[row][j] * determinant<N>(m, row + 1, used_columns | (1u << j));
      det = (sign_index % 2 == 0) ? det + term : det - term;
    }
    ++sign_index;
  }
  return det;
}

// Dense polynomial in (c1, c2, c3) with every exponent at most 4: the degree bound of every
// product formed in the elimination (quadratic × quadratic).
struct TriPoly {
  static constexpr int kMax = 4;
  std::array<double, (kMax + 1) * (kMax + 1) * (kMax + 1)> k{};

  double& at(int i, int j, int l) { return k[(i * (kMax + 1) + j) * (kMax + 1) + l]; }
  double at(int i, int j, int l) const { return k[(i * (kMax + 1) + j) * (kMax + 1) + l]; }

  TriPoly& operator+=(const TriPoly& o) {
    for (size_t n = 0; n < k.size(); ++n) k[n] += o.k[n];
    return *this;
  }
  TriPoly scaled(double s) const {
    TriPoly r = *this;
    for (double& v : r.k) v *= s;
    return r;
  }
  struct Term {
    int i, j, l;
    double v;
  };
  // The nonzero terms (the elimination's factors have at most six).
  int terms(std::array<Term, 125>& out) const {
    int n = 0;
    for (int i = 0; i <= kMax; ++i)
      for (int j = 0; j <= kMax; ++j)
        for (int l = 0; l <= kMax; ++l)
          if (const double v = at(i, j, l); v != 0.0) out[n++] = {i, j, l, v};
    return n;
  }

  // *this += w · p · q, for p and q given by their terms(); the caller guarantees the product
  // stays within the degree bound (quadratic × quadratic).
  void add_product(const Term* p, int np, const Term* q, int nq, double w) {
    for (int a = 0; a < np; ++a) {
      for (int b = 0; b < nq; ++b) {
        at(p[a].i + q[b].i, p[a].j + q[b].j, p[a].l + q[b].l) += w * p[a].v * q[b].v;
      }
    }
  }

  // The coefficient of c1^i c2^j as a polynomial in c3.
  UPoly in_c3(int i, int j) const {
    UPoly r;
    r.size = kMax + 1;
    for (int l = 0; l <= kMax; ++l) r.a[l] = at(i, j, l);
    while (r.size > 1 && r.a[r.size - 1] == 0.0) --r.size;
    return r;
  }
};

}  // namespace kinbench::stewart
