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
//   std::unique_ptr<AnyProblem> p = make_problem("line", LineFit{...});
//
// The problem minimised is  min ½‖r(x)‖²  subject to  h(x) = 0  (and bounds).
//
// `T` is `double`, `ceres::Jet<double, N>` (first derivatives) or
// `ceres::Jet<ceres::Jet<double, N>, N>` (second derivatives), so a model must use only
// operations Ceres's Jet supports (arithmetic, sqrt, sin, cos, ...). A nested Jet does not mix
// with a bare double (`x * 2.0` and `T(2.0)` do not compile for it): write constants and data
// as `lift<T>(2.0)`, and branch on `value_of(x)`.
//
// `AnyProblem` is the double-only, type-erased view that backends see. Its derivatives come
// from one Jet evaluator (evaluate_jacobian / evaluate_lagrangian_hessian below): no backend
// ever differentiates by hand or by finite differences, and no residual is re-written for a
// backend. Ceres gets an AutoDiffCostFunction (a model with static sizes) or a
// DynamicAutoDiffCostFunction built on the same model, so it differentiates with its own
// machinery.
#pragma once

#include <ceres/autodiff_cost_function.h>
#include <ceres/dynamic_autodiff_cost_function.h>
#include <ceres/jet.h>

#include <concepts>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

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
concept ResidualModel = requires(const M& m, const double* x, double* r) {
  { m.num_parameters() } -> std::convertible_to<int>;
  { m.num_residuals() } -> std::convertible_to<int>;
  { m.template residuals<double>(x, r) } -> std::same_as<bool>;
};

template <class M>
concept HasEqualities = requires(const M& m, const double* x, double* h) {
  { m.num_equalities() } -> std::convertible_to<int>;
  { m.template equalities<double>(x, h) } -> std::same_as<bool>;
};

template <class M>
concept HasInitialGuess = requires(const M& m, double* x) {
  m.initial_guess(x);
};

template <class M>
concept HasBounds = requires(const M& m, double* lo, double* hi) {
  m.bounds(lo, hi);
};

// Optional: sizes known at compile time, `static constexpr int kNumParameters` (and
// `kNumResiduals`), equal to what num_parameters() (and num_residuals()) return. Ceres then
// differentiates with AutoDiffCostFunction, Jets of exactly that many parameters (residuals
// ceres::DYNAMIC when only the parameters are fixed), as its authors recommend where the sizes
// are known, instead of the dynamic cost function's stride-8 sweeps (issue 15).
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
  std::vector<J> xj(n), yj(m);
  for (int start = 0; start < n; start += S) {
    const int width = std::min(S, n - start);
    for (int i = 0; i < n; ++i) xj[i] = J(x[i]);
    for (int k = 0; k < width; ++k) xj[start + k].v[k] = 1.0;
    if (!f(xj.data(), yj.data())) return false;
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

// What a backend needs to know to decide whether it can solve a formulation at all.
struct FormulationTraits {
  bool has_equalities = false;
  bool has_bounds = false;
  int num_parameters = 0;  // 0 when unknown (e.g. `kinbench list`, before any instance)
  int num_equalities = 0;
};

// The double-only, type-erased view of one formulation of one instance.
class AnyProblem {
 public:
  virtual ~AnyProblem() = default;

  virtual const std::string& name() const = 0;
  virtual int num_parameters() const = 0;
  virtual int num_residuals() const = 0;
  virtual int num_equalities() const = 0;
  FormulationTraits traits() const {
    return {num_equalities() > 0, has_bounds(), num_parameters(), num_equalities()};
  }

  virtual std::vector<double> initial_guess() const = 0;
  virtual bool has_bounds() const = 0;
  // +-infinity where a parameter is unbounded.
  virtual std::vector<double> lower_bounds() const = 0;
  virtual std::vector<double> upper_bounds() const = 0;

  // r(x) (num_residuals) and, when `jacobian` is not null, dr/dx (row-major).
  virtual bool evaluate(const double* x, double* residuals, double* jacobian) const = 0;
  // h(x) (num_equalities) and, when `jacobian` is not null, dh/dx (row-major).
  virtual bool equalities(const double* x, double* h, double* jacobian) const = 0;
  // Dense n x n Hessian of sigma * ½‖r‖² + Σ lambda_j h_j (see evaluate_lagrangian_hessian).
  virtual bool lagrangian_hessian(const double* x, double sigma, const double* lambda,
                                  double* hessian) const = 0;
  // A new ceres::CostFunction (the caller owns it) for r(x): DynamicAutoDiffCostFunction on
  // the model itself, one parameter block of num_parameters(). It refers to this problem's
  // model, so it must not outlive this AnyProblem.
  virtual ceres::CostFunction* new_cost_function() const = 0;

  // ½‖r(x)‖², or NaN when the model cannot be evaluated at x.
  double cost(const double* x) const;
};

template <ResidualModel Model>
class ModelProblem final : public AnyProblem {
 public:
  ModelProblem(std::string name, Model model) : name_(std::move(name)), model_(std::move(model)) {
    if constexpr (HasStaticParameters<Model>) {
      static_assert(Model::kNumParameters > 0);
      if (model_.num_parameters() != Model::kNumParameters) {
        throw std::logic_error(name_ + ": the model's kNumParameters is not its size");
      }
    }
    if constexpr (HasStaticSizes<Model>) {
      static_assert(Model::kNumResiduals > 0);
      if (model_.num_residuals() != Model::kNumResiduals) {
        throw std::logic_error(name_ + ": the model's kNumResiduals is not its size");
      }
    }
  }

  // The Jets' stride of every evaluation (jet_stride).
  static constexpr int kStride = jet_stride<Model>();

  const Model& model() const { return model_; }
  const std::string& name() const override { return name_; }
  int num_parameters() const override { return model_.num_parameters(); }
  int num_residuals() const override { return model_.num_residuals(); }
  int num_equalities() const override {
    if constexpr (HasEqualities<Model>) {
      return model_.num_equalities();
    } else {
      return 0;
    }
  }

  std::vector<double> initial_guess() const override {
    std::vector<double> x(num_parameters(), 0.0);
    if constexpr (HasInitialGuess<Model>) model_.initial_guess(x.data());
    return x;
  }
  bool has_bounds() const override { return HasBounds<Model>; }
  std::vector<double> lower_bounds() const override { return bounds().first; }
  std::vector<double> upper_bounds() const override { return bounds().second; }

  bool evaluate(const double* x, double* r, double* jacobian) const override {
    return evaluate_jacobian<kStride>(residual_fn(), num_parameters(), num_residuals(), x, r,
                                      jacobian);
  }
  bool equalities(const double* x, double* h, double* jacobian) const override {
    return evaluate_jacobian<kStride>(equality_fn(), num_parameters(), num_equalities(), x, h,
                                      jacobian);
  }
  bool lagrangian_hessian(const double* x, double sigma, const double* lambda,
                          double* hessian) const override {
    return evaluate_lagrangian_hessian<kStride>(residual_fn(), equality_fn(), num_parameters(),
                                                num_residuals(), num_equalities(), x, sigma, lambda,
                                                hessian);
  }

  ceres::CostFunction* new_cost_function() const override {
    if constexpr (HasStaticSizes<Model>) {
      return new ceres::AutoDiffCostFunction<StaticCeresAdapter, Model::kNumResiduals,
                                             Model::kNumParameters>(
          new StaticCeresAdapter{&model_});
    } else if constexpr (HasStaticParameters<Model>) {
      return new ceres::AutoDiffCostFunction<StaticCeresAdapter, ceres::DYNAMIC,
                                             Model::kNumParameters>(new StaticCeresAdapter{&model_},
                                                                    num_residuals());
    }
    // Ceres's own stride; its Jets never leave Ceres.
    auto* cost = new ceres::DynamicAutoDiffCostFunction<CeresAdapter, 8>(new CeresAdapter{&model_});
    cost->AddParameterBlock(num_parameters());
    cost->SetNumResiduals(num_residuals());
    return cost;
  }

 private:
  struct StaticCeresAdapter {
    const Model* model;
    template <class T>
    bool operator()(const T* x, T* residuals) const {
      return model->residuals(x, residuals);
    }
  };
  struct CeresAdapter {
    const Model* model;
    template <class T>
    bool operator()(T const* const* parameters, T* residuals) const {
      return model->residuals(parameters[0], residuals);
    }
  };

  auto residual_fn() const {
    return [this](const auto* x, auto* r) { return model_.residuals(x, r); };
  }
  auto equality_fn() const {
    return [model = &model_](const auto* x, auto* h) {
      if constexpr (HasEqualities<Model>) {
        return model->equalities(x, h);
      } else {
        (void)model, (void)x, (void)h;  // no equalities: clang would call the capture unused
        return true;
      }
    };
  }
  std::pair<std::vector<double>, std::vector<double>> bounds() const {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    std::vector<double> lo(num_parameters(), -kInf), hi(num_parameters(), kInf);
    if constexpr (HasBounds<Model>) model_.bounds(lo.data(), hi.data());
    return {lo, hi};
  }

  std::string name_;
  Model model_;
};

template <ResidualModel Model>
std::unique_ptr<AnyProblem> make_problem(std::string name, Model model) {
  return std::make_unique<ModelProblem<Model>>(std::move(name), std::move(model));
}

}  // namespace kinbench
