// Exact polynomial arithmetic for the elimination of Lee & Shim (2001): univariate
// polynomials in c3 and dense trivariate ones in (c1, c2, c3). Coefficients are built by
// multiplying and adding the matrix entries' polynomials, never by sampling and fitting.
#pragma once

#include <algorithm>
#include <array>
#include <vector>

namespace kinbench::stewart {

// a_0 + a_1 x + ... (ascending coefficients).
struct UPoly {
  std::vector<double> a;

  UPoly() = default;
  UPoly(std::initializer_list<double> c) : a(c) {}
  static UPoly constant(double v) { return UPoly{v}; }

  int degree() const { return static_cast<int>(a.size()) - 1; }
  double operator()(double x) const {
    double v = 0.0;
    for (auto it = a.rbegin(); it != a.rend(); ++it) v = v * x + *it;
    return v;
  }
  double derivative(double x) const {
    double v = 0.0;
    for (int k = degree(); k >= 1; --k) v = v * x + k * a[k];
    return v;
  }
  friend UPoly operator+(const UPoly& p, const UPoly& q) {
    UPoly r;
    r.a.assign(std::max(p.a.size(), q.a.size()), 0.0);
    for (size_t i = 0; i < p.a.size(); ++i) r.a[i] += p.a[i];
    for (size_t i = 0; i < q.a.size(); ++i) r.a[i] += q.a[i];
    return r;
  }
  friend UPoly operator-(const UPoly& p) {
    UPoly r = p;
    for (double& v : r.a) v = -v;
    return r;
  }
  friend UPoly operator-(const UPoly& p, const UPoly& q) { return p + (-q); }
  friend UPoly operator*(const UPoly& p, const UPoly& q) {
    UPoly r;
    if (p.a.empty() || q.a.empty()) return r;
    r.a.assign(p.a.size() + q.a.size() - 1, 0.0);
    for (size_t i = 0; i < p.a.size(); ++i) {
      for (size_t j = 0; j < q.a.size(); ++j) r.a[i + j] += p.a[i] * q.a[j];
    }
    return r;
  }
};

// Determinant of a small square matrix of polynomials by Laplace expansion along the first
// row: exact in the polynomial ring (no division), n! products for n <= 5.
inline UPoly determinant(const std::vector<std::vector<UPoly>>& m) {
  const size_t n = m.size();
  if (n == 1) return m[0][0];
  UPoly det{0.0};
  for (size_t j = 0; j < n; ++j) {
    if (m[0][j].a.empty() ||
        std::all_of(m[0][j].a.begin(), m[0][j].a.end(), [](double v) { return v == 0.0; })) {
      continue;
    }
    std::vector<std::vector<UPoly>> minor(n - 1);
    for (size_t i = 1; i < n; ++i) {
      for (size_t k = 0; k < n; ++k) {
        if (k != j) minor[i - 1].push_back(m[i][k]);
      }
    }
    const UPoly term = m[0][j] * determinant(minor);
    det = (j % 2 == 0) ? det + term : det - term;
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
  // Product; the caller guarantees the result stays within the degree bound.
  friend TriPoly operator*(const TriPoly& p, const TriPoly& q) {
    TriPoly r;
    for (int i = 0; i <= kMax; ++i)
      for (int j = 0; j <= kMax; ++j)
        for (int l = 0; l <= kMax; ++l) {
          const double v = p.at(i, j, l);
          if (v == 0.0) continue;
          for (int i2 = 0; i + i2 <= kMax; ++i2)
            for (int j2 = 0; j + j2 <= kMax; ++j2)
              for (int l2 = 0; l + l2 <= kMax; ++l2)
                r.at(i + i2, j + j2, l + l2) += v * q.at(i2, j2, l2);
        }
    return r;
  }
  // The coefficient of c1^i c2^j as a polynomial in c3.
  UPoly in_c3(int i, int j) const {
    UPoly r;
    for (int l = 0; l <= kMax; ++l) r.a.push_back(at(i, j, l));
    while (r.a.size() > 1 && r.a.back() == 0.0) r.a.pop_back();
    return r;
  }
};

}  // namespace kinbench::stewart
