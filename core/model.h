// The residual-model contract: every problem formulation is written once, templated on the
// scalar, and every backend solves that same code.
//
// A formulation is a plain struct:
//
//   struct LineFit {                        // fit y = a x + b through (x_i, y_i)
//     std::vector<double> xs, ys;
//     int num_parameters() const { return 2; }
//     int num_residuals() const { return static_cast<int>(xs.size()); }
//     template <class T> bool residuals(const T* p, T* r) const {
//       for (size_t i = 0; i < xs.size(); ++i) r[i] = p[0] * xs[i] + p[1] - ys[i];
//       return true;
//     }
//     // Optional members, found by the concepts below:
//     //   int num_equalities() const;
//     //   template <class T> bool equalities(const T* p, T* h) const;      // h(p) = 0
//     //   void initial_guess(double* p) const;                            // default: zeros
//     //   void bounds(double* lower, double* upper) const;                // default: none
//   };
//
//   std::unique_ptr<AnyProblem> p = make_problem("line", LineFit{...});   // core/model_problem.h
//
// The problem minimised is  min ½‖r(x)‖²  subject to  h(x) = 0  (and bounds).
//
// `T` is `double`, `ceres::Jet<double, N>` (first derivatives) or
// `ceres::Jet<ceres::Jet<double, N>, N>` (second derivatives), so a model must use only
// operations Ceres's Jet supports (arithmetic, sqrt, sin, cos, ...). A nested Jet does not mix
// with a bare double (`x * 2.0` and `T(2.0)` do not compile for it): write constants and data
// as `lift<T>(2.0)`, and branch on `value_of(x)`.
//
// Ceres' Jet is core's number type for automatic differentiation, nothing more: core sees no
// Ceres problem, cost function or solver. The Jet evaluators below are the only derivatives:
// no backend differentiates by hand or by finite differences, and no residual is re-written for
// a backend (the Ceres backend's cost functions call them too, solvers/ceres_bridge.h).
#pragma once

#include <ceres/jet.h>

#include <algorithm>
#include <array>
#include <concepts>
#include <memory>
#include <new>
#include <vector>

#include "core/blocks.h"

namespace kinbench {

// A double as any scalar type, nested Jets included (their constructor from a scalar is
// explicit, one level at a time).
template <class T>
struct ScalarLift {
  static T make(double v) { return T(v); }
};
template <class T, int N>
struct ScalarLift<ceres::Jet<T, N>> {
  static ceres::Jet<T, N> make(double v) { return ceres::Jet<T, N>(ScalarLift<T>::make(v)); }
};
template <class T>
T lift(double v) {
  return ScalarLift<T>::make(v);
}

// The double part of any scalar.
inline double value_of(double x) { return x; }
template <class T, int N>
double value_of(const ceres::Jet<T, N>& x) {
  return value_of(x.a);
}

template <class M>
concept DenseResidualModel = requires(const M& m, const double* x, double* r) {
  { m.template residuals<double>(x, r) } -> std::same_as<bool>;
};

// A model gives its residuals either as one function of all parameters (`residuals`) or as
// residual blocks over parameter blocks (core/blocks.h), never both.
template <class M>
concept ResidualModel = requires(const M& m) {
  { m.num_parameters() } -> std::convertible_to<int>;
  { m.num_residuals() } -> std::convertible_to<int>;
}
&&(DenseResidualModel<M> != HasResidualBlocks<M>);

template <class M>
concept HasEqualities = requires(const M& m) {
  { m.num_equalities() } -> std::convertible_to<int>;
}
&&(requires(const M& m, const double* x, double* h) {
  { m.template equalities<double>(x, h) } -> std::same_as<bool>;
} ||
   HasEqualityBlocks<M>);

template <class M>
concept HasInitialGuess = requires(const M& m, double* x) {
  m.initial_guess(x);
};

template <class M>
concept HasBounds = requires(const M& m, double* lo, double* hi) {
  m.bounds(lo, hi);
};

// Optional: sizes known at compile time, `static constexpr int kNumParameters` (and
// `kNumResiduals`), equal to what num_parameters() (and num_residuals()) return. The Jacobians
// are then one pass of Jets of exactly that many parameters (first_order_stride), what Ceres'
// AutoDiffCostFunction does and its authors recommend where the sizes are known, instead of
// stride-8 sweeps (issue 15).
template <class M>
concept HasStaticParameters = requires {
  { M::kNumParameters } -> std::convertible_to<int>;
};

template <class M>
concept HasStaticSizes = HasStaticParameters<M> && requires {
  { M::kNumResiduals } -> std::convertible_to<int>;
};

// How many derivative directions one Jet pass carries. 8 keeps a nested Jet (81 doubles per
// scalar) small while covering the reduced formulations of small problems in few passes.
inline constexpr int kJetStride = 8;

// The stride of a model's Jets: its own parameter count where it is known at compile time and
// at most kJetStride (a circle's 2 parameters: Jet<Jet<double, 2>, 2>, 9 doubles a scalar,
// where stride 8 carried 81 and cost 38 µs against 0.77 µs a Hessian; issue 15), else
// kJetStride.
template <class M>
constexpr int jet_stride() {
  if constexpr (HasStaticParameters<M>) {
    return M::kNumParameters < kJetStride ? M::kNumParameters : kJetStride;
  } else {
    return kJetStride;
  }
}

// The stride of a model's first derivatives: all its parameters in one pass where their number
// is static, else kJetStride (a Jacobian pass costs its stride per operation, nested Jets its
// square: jet_stride stays small for those).
template <class M>
constexpr int first_order_stride() {
  if constexpr (HasStaticParameters<M>) {
    return M::kNumParameters;
  } else {
    return kJetStride;
  }
}

// Scratch of `size` values of T: on the stack up to 2 KiB (only `size` of them constructed), as
// Ceres' own automatic differentiation keeps its Jets, else on the heap.
template <class T>
class ScratchArray {
 public:
  explicit ScratchArray(int size) : size_(size) {
    if (size_ > kFixed) {
      heap_.resize(size_);
      data_ = heap_.data();
    } else {
      std::uninitialized_value_construct_n(reinterpret_cast<T*>(fixed_), size_);
      data_ = std::launder(reinterpret_cast<T*>(fixed_));
    }
  }
  ~ScratchArray() {
    if (heap_.empty()) std::destroy_n(data_, size_);
  }
  ScratchArray(const ScratchArray&) = delete;
  ScratchArray& operator=(const ScratchArray&) = delete;
  T* data() { return data_; }

 private:
  static constexpr int kFixed = std::max<int>(1, 2048 / sizeof(T));
  alignas(T) unsigned char fixed_[kFixed * sizeof(T)];
  std::vector<T> heap_;
  int size_;
  T* data_;
};

// Value and dense row-major Jacobian (m x n) of f: R^n -> R^m, where f is any callable
// `template <class T> bool f(const T* x, T* y)`. `jacobian` may be null. S directions a pass.
template <int S = kJetStride, class F>
bool evaluate_jacobian(const F& f, int n, int m, const double* x, double* value, double* jacobian) {
  static_assert(S >= 1);
  if (jacobian == nullptr || n == 0) {
    if (!f(x, value)) return false;
    if (jacobian == nullptr) return true;
  }
  using J = ceres::Jet<double, S>;
  ScratchArray<J> xs(n), ys(m);
  J *xj = xs.data(), *yj = ys.data();
  for (int start = 0; start < n; start += S) {
    const int width = std::min(S, n - start);
    for (int i = 0; i < n; ++i) xj[i] = J(x[i]);
    for (int k = 0; k < width; ++k) xj[start + k].v[k] = 1.0;
    if (!f(xj, yj)) return false;
    for (int r = 0; r < m; ++r) {
      if (start == 0) value[r] = yj[r].a;
      for (int k = 0; k < width; ++k) jacobian[r * n + start + k] = yj[r].v[k];
    }
  }
  return true;
}

// Dense row-major Hessian (n x n) of the scalar L(x) = sigma * ½‖r(x)‖² + Σ_j lambda_j h_j(x),
// by forward-over-forward Jets: exact second derivatives of the same templated code.
// `residuals` and `equalities` are callables as in evaluate_jacobian; m_r and m_h their sizes.
// S directions a pass (both levels).
template <int S = kJetStride, class R, class H>
bool evaluate_lagrangian_hessian(const R& residuals, const H& equalities, int n, int m_r, int m_h,
                                 const double* x, double sigma, const double* lambda,
                                 double* hessian) {
  static_assert(S >= 1);
  using I = ceres::Jet<double, S>;
  using O = ceres::Jet<I, S>;
  std::vector<O> xo(n), ro(m_r), ho(m_h);
  for (int a0 = 0; a0 < n; a0 += S) {
    const int wa = std::min(S, n - a0);
    for (int b0 = 0; b0 <= a0; b0 += S) {
      const int wb = std::min(S, n - b0);
      for (int i = 0; i < n; ++i) {
        I value(x[i]);
        if (i >= a0 && i < a0 + wa) value.v[i - a0] = 1.0;
        xo[i] = O(value);
        if (i >= b0 && i < b0 + wb) xo[i].v[i - b0] = I(1.0);
      }
      if (!residuals(xo.data(), ro.data())) return false;
      if (m_h > 0 && !equalities(xo.data(), ho.data())) return false;
      O lagrangian(I(0.0));
      for (int k = 0; k < m_r; ++k) lagrangian += lift<O>(0.5 * sigma) * ro[k] * ro[k];
      for (int j = 0; j < m_h; ++j) lagrangian += lift<O>(lambda[j]) * ho[j];
      for (int q = 0; q < wb; ++q) {
        for (int p = 0; p < wa; ++p) {
          const double d2 = lagrangian.v[q].v[p];
          hessian[(a0 + p) * n + (b0 + q)] = d2;
          hessian[(b0 + q) * n + (a0 + p)] = d2;
        }
      }
    }
  }
  return true;
}

}  // namespace kinbench
