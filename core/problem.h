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
#include <ceres/problem.h>

#include <algorithm>
#include <array>
#include <concepts>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <string_view>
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
  int num_residuals = 0;
  // Declared residual blocks (core/blocks.h): the sparse structure below is not dense.
  bool has_blocks = false;
  std::int64_t jacobian_nonzeros = 0;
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
    return {num_equalities() > 0, has_bounds(), num_parameters(),   num_equalities(),
            num_residuals(),      has_blocks(), jacobian_nonzeros()};
  }

  virtual std::vector<double> initial_guess() const = 0;
  virtual bool has_bounds() const = 0;
  // +-infinity where a parameter is unbounded.
  virtual std::vector<double> lower_bounds() const = 0;
  virtual std::vector<double> upper_bounds() const = 0;

  // --- Dense evaluation ----------------------------------------------------------------------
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

  // --- Sparse evaluation (issue 16) ----------------------------------------------------------
  // What every backend that can use sparsity calls. A formulation with residual blocks
  // (core/blocks.h) evaluates each block with Jets over its own parameters; one without is a
  // single dense block, and these describe its dense matrices in row-major order.
  virtual bool has_blocks() const { return false; }
  // Where the parameter blocks start in x: num_parameter_blocks() + 1 offsets, 0 to n.
  virtual const std::vector<int>& parameter_block_offsets() const;
  int num_parameter_blocks() const {
    return static_cast<int>(parameter_block_offsets().size()) - 1;
  }
  // Nonzeros of the residual Jacobian and of the equality Jacobian, and an upper bound of those
  // of the Lagrangian Hessian's lower triangle: counted, not built.
  virtual std::int64_t jacobian_nonzeros() const;
  virtual std::int64_t equality_jacobian_nonzeros() const;
  virtual std::int64_t hessian_nonzeros_bound() const;
  // The structures, built on first use (once, thread-safe) and kept with the problem. The
  // Hessian's is its lower triangle (rows[k] >= cols[k]), each entry once.
  const Triplets& jacobian_structure() const;
  const Triplets& equality_jacobian_structure() const;
  const Triplets& hessian_structure() const;
  // r(x) and, when `values` is not null, the Jacobian's entries in jacobian_structure() order.
  virtual bool evaluate_sparse(const double* x, double* residuals, double* values) const;
  // h(x) and, when `values` is not null, its Jacobian's entries (equality_jacobian_structure).
  virtual bool equalities_sparse(const double* x, double* h, double* values) const;
  // The Lagrangian Hessian's entries (hessian_structure() order).
  virtual bool lagrangian_hessian_sparse(const double* x, double sigma, const double* lambda,
                                         double* values) const;
  // ½‖r(x)‖² and its gradient Jᵀr, in O(jacobian_nonzeros()).
  virtual bool cost_and_gradient(const double* x, double* cost, double* gradient) const;
  // Adds r(x) to a Ceres problem on the parameters `x` (which must outlive it): one residual
  // block per declared block, on the parameter blocks at parameter_block_offsets(); else
  // new_cost_function() on all of x.
  virtual void add_residual_blocks(ceres::Problem* problem, double* x) const;
  // Which parameter blocks each residual block reads: block k reads ids[starts[k]] to
  // ids[starts[k + 1] - 1] (CSR). Without declared blocks, one block reads block 0.
  struct BlockGraph {
    std::vector<int> starts, ids;
  };
  virtual BlockGraph residual_block_graph() const { return {{0, 1}, {0}}; }

 protected:
  enum class Matrix { kJacobian, kEqualityJacobian, kHessian };
  // Builds a structure (called once per matrix). The default is dense.
  virtual void build_structure(Matrix which, Triplets* out) const;

 private:
  mutable std::once_flag built_[3];
  mutable Triplets structure_[3];
  mutable std::once_flag offsets_built_;
  mutable std::vector<int> dense_offsets_;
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
    if constexpr (HasResidualBlocks<Model>) check_blocks();
  }

  // The Jets' stride of every dense evaluation (jet_stride).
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
    if constexpr (HasResidualBlocks<Model>) {
      // Block by block: the dense matrix of a block model is its sparse one scattered.
      const int n = num_parameters();
      std::fill(hessian, hessian + static_cast<std::size_t>(n) * n, 0.0);
      return block_hessians(x, sigma, lambda, [&](int row, int col, double v) {
        hessian[static_cast<std::size_t>(row) * n + col] += v;
        if (row != col) hessian[static_cast<std::size_t>(col) * n + row] += v;
      });
    } else {
      return evaluate_lagrangian_hessian<kStride>(residual_fn(), equality_fn(), num_parameters(),
                                                  num_residuals(), num_equalities(), x, sigma,
                                                  lambda, hessian);
    }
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
    auto* cost = new ceres::DynamicAutoDiffCostFunction<CeresAdapter, 8>(new CeresAdapter{this});
    cost->AddParameterBlock(num_parameters());
    cost->SetNumResiduals(num_residuals());
    return cost;
  }

  // --- Sparse evaluation: the declared blocks, or the dense defaults ------------------------
  bool has_blocks() const override { return HasResidualBlocks<Model>; }
  const std::vector<int>& parameter_block_offsets() const override {
    if constexpr (HasResidualBlocks<Model>) {
      return offsets_;
    } else {
      return AnyProblem::parameter_block_offsets();
    }
  }
  std::int64_t jacobian_nonzeros() const override {
    if constexpr (HasResidualBlocks<Model>) return counts_[0];
    return AnyProblem::jacobian_nonzeros();
  }
  std::int64_t equality_jacobian_nonzeros() const override {
    if constexpr (HasResidualBlocks<Model>) return counts_[1];
    return AnyProblem::equality_jacobian_nonzeros();
  }
  std::int64_t hessian_nonzeros_bound() const override {
    if constexpr (HasResidualBlocks<Model>) return counts_[2];
    return AnyProblem::hessian_nonzeros_bound();
  }

  bool evaluate_sparse(const double* x, double* r, double* values) const override {
    if constexpr (HasResidualBlocks<Model>) {
      return sparse_values(x, r, values, [&](auto&& visit) { for_residual_blocks(visit); });
    } else {
      return AnyProblem::evaluate_sparse(x, r, values);
    }
  }
  bool equalities_sparse(const double* x, double* h, double* values) const override {
    if constexpr (HasResidualBlocks<Model>) {
      return sparse_values(x, h, values, [&](auto&& visit) { for_equality_blocks(visit); });
    } else {
      return AnyProblem::equalities_sparse(x, h, values);
    }
  }
  bool lagrangian_hessian_sparse(const double* x, double sigma, const double* lambda,
                                 double* values) const override {
    if constexpr (HasResidualBlocks<Model>) {
      const Triplets& h = hessian_structure();  // also builds hessian_slots_
      std::fill(values, values + h.size(), 0.0);
      const int* slot = hessian_slots_.data();
      return block_hessians(x, sigma, lambda, [&](int, int, double v) { values[*slot++] += v; });
    } else {
      return AnyProblem::lagrangian_hessian_sparse(x, sigma, lambda, values);
    }
  }
  bool cost_and_gradient(const double* x, double* cost, double* gradient) const override {
    if constexpr (HasResidualBlocks<Model>) {
      std::fill(gradient, gradient + num_parameters(), 0.0);
      double sum = 0.0;
      bool ok = true;
      for_residual_blocks([&](const auto& f, const int* ids, int) {
        using F = std::decay_t<decltype(f)>;
        constexpr int L = F::kNumLocal, R = F::kNumResiduals;
        if (!ok) return;
        double out[R], jac[R * L];
        int cols[L];
        if (!(ok = block_jacobian(f, x, offsets_.data(), ids, out, jac))) return;
        block_columns<F>(offsets_.data(), ids, cols);
        for (int r = 0; r < R; ++r) {
          sum += out[r] * out[r];
          for (int l = 0; l < L; ++l) gradient[cols[l]] += out[r] * jac[r * L + l];
        }
      });
      *cost = 0.5 * sum;
      return ok;
    } else {
      return AnyProblem::cost_and_gradient(x, cost, gradient);
    }
  }
  void add_residual_blocks(ceres::Problem* problem, double* x) const override {
    if constexpr (HasResidualBlocks<Model>) {
      for_residual_blocks([&](const auto& f, const int* ids, int) {
        using F = std::decay_t<decltype(f)>;
        add_ceres_block(problem, new F(f), x, ids, std::make_index_sequence<F::kNumBlocks>{});
      });
    } else {
      AnyProblem::add_residual_blocks(problem, x);
    }
  }
  BlockGraph residual_block_graph() const override {
    if constexpr (HasResidualBlocks<Model>) {
      BlockGraph g;
      g.starts.push_back(0);
      for_residual_blocks([&](const auto& f, const int* ids, int) {
        using F = std::decay_t<decltype(f)>;
        g.ids.insert(g.ids.end(), ids, ids + F::kNumBlocks);
        g.starts.push_back(static_cast<int>(g.ids.size()));
      });
      return g;
    } else {
      return AnyProblem::residual_block_graph();
    }
  }

 protected:
  void build_structure(Matrix which, Triplets* out) const override {
    if constexpr (HasResidualBlocks<Model>) {
      if (which == Matrix::kHessian) return build_hessian_structure(out);
      auto add = [&](const auto& f, const int* ids, int row) {
        using F = std::decay_t<decltype(f)>;
        int cols[F::kNumLocal];
        block_columns<F>(offsets_.data(), ids, cols);
        for (int r = 0; r < F::kNumResiduals; ++r) {
          for (int l = 0; l < F::kNumLocal; ++l) {
            out->rows.push_back(row + r);
            out->cols.push_back(cols[l]);
          }
        }
      };
      const std::int64_t nnz = which == Matrix::kJacobian ? counts_[0] : counts_[1];
      out->rows.reserve(nnz);
      out->cols.reserve(nnz);
      if (which == Matrix::kJacobian) {
        for_residual_blocks(add);
      } else {
        for_equality_blocks(add);
      }
    } else {
      AnyProblem::build_structure(which, out);
    }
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
    const ModelProblem* problem;
    template <class T>
    bool operator()(T const* const* parameters, T* residuals) const {
      return problem->dense_residuals(parameters[0], residuals);
    }
  };
  // r(x) of the whole model, for any scalar: its residuals(), or its blocks in order.
  template <class T>
  bool dense_residuals(const T* x, T* r) const {
    if constexpr (HasResidualBlocks<Model>) {
      bool ok = true;
      for_residual_blocks([&](const auto& f, const int* ids, int row) {
        if (ok) ok = call_block(f, x, ids, r + row);
      });
      return ok;
    } else {
      return model_.residuals(x, r);
    }
  }
  template <class T>
  bool dense_equalities(const T* x, T* h) const {
    if constexpr (HasEqualityBlocks<Model>) {
      bool ok = true;
      for_equality_blocks([&](const auto& f, const int* ids, int row) {
        if (ok) ok = call_block(f, x, ids, h + row);
      });
      return ok;
    } else if constexpr (HasEqualities<Model>) {
      return model_.equalities(x, h);
    } else {
      (void)x, (void)h;
      return true;
    }
  }

  auto residual_fn() const {
    return [self = this](const auto* x, auto* r) { return self->dense_residuals(x, r); };
  }
  auto equality_fn() const {
    return [self = this](const auto* x, auto* h) { return self->dense_equalities(x, h); };
  }
  std::pair<std::vector<double>, std::vector<double>> bounds() const {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    std::vector<double> lo(num_parameters(), -kInf), hi(num_parameters(), kInf);
    if constexpr (HasBounds<Model>) model_.bounds(lo.data(), hi.data());
    return {lo, hi};
  }

  // --- Blocks ---------------------------------------------------------------------------------
  // visit(functor, parameter block ids, first row) for every residual (equality) block, in
  // the model's order.
  template <class Visit>
  void for_residual_blocks(Visit&& visit) const {
    visit_blocks([&](auto&& add) { model_.residual_blocks(add); }, visit);
  }
  template <class Visit>
  void for_equality_blocks(Visit&& visit) const {
    if constexpr (HasEqualityBlocks<Model>) {
      visit_blocks([&](auto&& add) { model_.equality_blocks(add); }, visit);
    } else {
      (void)visit;
    }
  }
  // The model's `add` calls of one enumeration, as visit(functor, ids, first row).
  template <class Enumerate, class Visit>
  static void visit_blocks(Enumerate&& enumerate, Visit& visit) {
    int row = 0;
    enumerate([&](const auto& f, auto... ids) {
      using F = std::decay_t<decltype(f)>;
      static_assert(BlockFunctor<F>, "a block's functor derives from kinbench::Block");
      static_assert(sizeof...(ids) == F::kNumBlocks, "one parameter block id per block size");
      const int b[] = {static_cast<int>(ids)...};
      visit(f, b, row);
      row += F::kNumResiduals;
    });
  }

  template <class F, class T, std::size_t... I>
  bool call_block(const F& f, const T* x, const int* ids, T* out, std::index_sequence<I...>) const {
    return f((x + offsets_[ids[I]])..., out);
  }
  template <class F, class T>
  bool call_block(const F& f, const T* x, const int* ids, T* out) const {
    return call_block(f, x, ids, out, std::make_index_sequence<F::kNumBlocks>{});
  }
  template <class F, std::size_t... I>
  void add_ceres_block(ceres::Problem* problem, F* f, double* x, const int* ids,
                       std::index_sequence<I...>) const {
    problem->AddResidualBlock(new typename F::template CostFunction<F>(f), nullptr,
                              (x + offsets_[ids[I]])...);
  }

  // Values (and Jacobian entries, block by block in structure order) of residual or equality
  // blocks; `blocks(visit)` enumerates them.
  template <class Blocks>
  bool sparse_values(const double* x, double* out, double* values, Blocks&& blocks) const {
    bool ok = true;
    std::int64_t at = 0;
    blocks([&](const auto& f, const int* ids, int row) {
      using F = std::decay_t<decltype(f)>;
      if (!ok) return;
      if (values == nullptr) {
        ok = call_block(f, x, ids, out + row);
      } else {
        ok = block_jacobian(f, x, offsets_.data(), ids, out + row, values + at);
        at += F::kNumResiduals * F::kNumLocal;
      }
    });
    return ok;
  }

  // Each block's Hessian of sigma ½‖r_b‖² (residual blocks) or Σ λ_j h_j (equality blocks),
  // by nested Jets over its own parameters, passed entry by entry to `emit(row, col, value)`
  // for the lower triangle (row >= col) in a fixed order: residual blocks, then equality
  // blocks, local entries (p, q ≤ p) row by row. emit is called for every entry, zero or not,
  // so that the order matches hessian_slots_.
  template <class Emit>
  bool block_hessians(const double* x, double sigma, const double* lambda, Emit&& emit) const {
    bool ok = true;
    auto one = [&](const auto& f, const int* ids, int row, bool residual) {
      using F = std::decay_t<decltype(f)>;
      constexpr int L = F::kNumLocal, R = F::kNumResiduals;
      constexpr int S = L <= 16 ? L : kJetStride;
      double local[L], hessian[L * L];
      int cols[L];
      block_columns<F>(offsets_.data(), ids, cols);
      for (int l = 0; l < L; ++l) local[l] = x[cols[l]];
      const bool skip = !ok || (residual ? sigma == 0.0 : lambda == nullptr);
      if (!skip) {
        auto fn = [&f](const auto* y, auto* o) { return call_block_local(f, y, o); };
        auto none = [](const auto*, auto*) { return true; };
        ok = residual
                 ? evaluate_lagrangian_hessian<S>(fn, none, L, R, 0, local, sigma, nullptr, hessian)
                 : evaluate_lagrangian_hessian<S>(none, fn, L, 0, R, local, 0.0, lambda + row,
                                                  hessian);
      }
      for (int p = 0; p < L; ++p) {
        for (int q = 0; q <= p; ++q) {
          emit(std::max(cols[p], cols[q]), std::min(cols[p], cols[q]),
               skip || !ok ? 0.0 : hessian[p * L + q]);
        }
      }
    };
    for_residual_blocks([&](const auto& f, const int* ids, int row) { one(f, ids, row, true); });
    for_equality_blocks([&](const auto& f, const int* ids, int row) { one(f, ids, row, false); });
    return ok;
  }

  // The Hessian's lower triangle, each entry once, and where each block's entries go.
  void build_hessian_structure(Triplets* out) const {
    const std::int64_t n = num_parameters();
    std::vector<std::int64_t> keys;
    keys.reserve(counts_[2]);
    block_entries([&](int row, int col) { keys.push_back(row * n + col); });
    std::vector<std::int64_t> unique = keys;
    std::sort(unique.begin(), unique.end());
    unique.erase(std::unique(unique.begin(), unique.end()), unique.end());
    out->rows.resize(unique.size());
    out->cols.resize(unique.size());
    for (std::size_t k = 0; k < unique.size(); ++k) {
      out->rows[k] = static_cast<int>(unique[k] / n);
      out->cols[k] = static_cast<int>(unique[k] % n);
    }
    hessian_slots_.resize(keys.size());
    for (std::size_t k = 0; k < keys.size(); ++k) {
      hessian_slots_[k] = static_cast<int>(std::lower_bound(unique.begin(), unique.end(), keys[k]) -
                                           unique.begin());
    }
  }
  // The (row, col) of every block's lower-triangle entry, in block_hessians' order.
  template <class Emit>
  void block_entries(Emit&& emit) const {
    auto one = [&](const auto& f, const int* ids, int) {
      using F = std::decay_t<decltype(f)>;
      constexpr int L = F::kNumLocal;
      int cols[L];
      block_columns<F>(offsets_.data(), ids, cols);
      for (int p = 0; p < L; ++p) {
        for (int q = 0; q <= p; ++q) emit(std::max(cols[p], cols[q]), std::min(cols[p], cols[q]));
      }
    };
    for_residual_blocks(one);
    for_equality_blocks(one);
  }

  // The declared blocks agree with the model's sizes; counts the nonzeros.
  void check_blocks() {
    const std::vector<int> sizes = model_.parameter_block_sizes();
    offsets_.assign(1, 0);
    for (int s : sizes) {
      if (s < 1) throw std::logic_error(name_ + ": a parameter block of size " + std::to_string(s));
      offsets_.push_back(offsets_.back() + s);
    }
    if (offsets_.back() != num_parameters()) {
      throw std::logic_error(name_ + ": the parameter blocks' sizes do not add up to " +
                             std::to_string(num_parameters()) + " parameters");
    }
    const int num_blocks = static_cast<int>(sizes.size());
    int rows[2] = {0, 0};
    auto check = [&](int which) {
      return [&, which](const auto& f, const int* ids, int row) {
        using F = std::decay_t<decltype(f)>;
        for (int b = 0; b < F::kNumBlocks; ++b) {
          if (ids[b] < 0 || ids[b] >= num_blocks || sizes[ids[b]] != F::kSizes[b]) {
            throw std::logic_error(name_ + ": a block reads parameter block " +
                                   std::to_string(ids[b]) + ", which is not of its size");
          }
          for (int c = 0; c < b; ++c) {
            if (ids[c] == ids[b]) {
              throw std::logic_error(name_ + ": a block reads parameter block " +
                                     std::to_string(ids[b]) + " twice");
            }
          }
        }
        rows[which] = row + F::kNumResiduals;
        counts_[which] += static_cast<std::int64_t>(F::kNumResiduals) * F::kNumLocal;
        counts_[2] += F::kNumLocal * (F::kNumLocal + 1) / 2;
      };
    };
    for_residual_blocks(check(0));
    for_equality_blocks(check(1));
    if (rows[0] != num_residuals() || rows[1] != num_equalities()) {
      throw std::logic_error(name_ + ": the blocks' rows do not add up to the model's " +
                             std::to_string(num_residuals()) + " residuals and " +
                             std::to_string(num_equalities()) + " equalities");
    }
  }

  std::string name_;
  Model model_;
  std::vector<int> offsets_;                // blocks only: where each parameter block starts
  std::int64_t counts_[3] = {0, 0, 0};      // blocks only: nonzeros (see jacobian_nonzeros)
  mutable std::vector<int> hessian_slots_;  // blocks only: block_hessians' entry → structure
};

template <ResidualModel Model>
std::unique_ptr<AnyProblem> make_problem(std::string name, Model model) {
  return std::make_unique<ModelProblem<Model>>(std::move(name), std::move(model));
}

}  // namespace kinbench
