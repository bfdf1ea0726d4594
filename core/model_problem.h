// ModelProblem<Model>: the AnyProblem (core/any_problem.h) of a model (core/model.h), every
// evaluation built from the model's one templated code by Jets: the dense Jacobians and
// Lagrangian Hessian, and for a model with residual blocks (core/blocks.h) the sparse ones and
// one BlockFunction per block (a Jet pass over exactly the block's parameters).
//
//   std::unique_ptr<AnyProblem> p = make_problem("line", LineFit{...});
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/any_problem.h"
#include "core/blocks.h"
#include "core/model.h"

namespace kinbench {

// A block functor as a BlockFunction: value and Jacobians in one Jet pass over the block's own
// parameters (block_jacobian_at), what Ceres' AutoDiffCostFunction of the block's sizes does.
// Flattened (GCC, Clang): the functor's Jet arithmetic inlined into the pass, as Ceres' own
// AutoDifferentiate gets it (measured on rigid_correction's markers: not inlined otherwise).
#if defined(__GNUC__)
#define KINBENCH_FLATTEN __attribute__((flatten))
#else
#define KINBENCH_FLATTEN
#endif
template <class F>
class BlockFunctionOf final : public BlockFunction {
 public:
  BlockFunctionOf(const F& f, const int* ids) : BlockFunction(F::kNumResiduals), f_(f) {
    std::copy(ids, ids + F::kNumBlocks, ids_.begin());
  }
  std::span<const int> parameter_blocks() const override { return ids_; }
  KINBENCH_FLATTEN bool evaluate(double const* const* parameters, double* residuals,
                                 double** jacobians) const override {
    return block_jacobian_at(f_, parameters, residuals, jacobians);
  }

 private:
  F f_;
  std::array<int, F::kNumBlocks> ids_;
};
#undef KINBENCH_FLATTEN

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

  // The Jets' stride of the dense Hessian (jet_stride), and of the dense Jacobians: the whole
  // parameter vector in one pass where its size is static (as Ceres' AutoDiffCostFunction).
  static constexpr int kStride = jet_stride<Model>();
  static constexpr int kJacobianStride = first_order_stride<Model>();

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
    return evaluate_jacobian<kJacobianStride>(residual_fn(), num_parameters(), num_residuals(), x,
                                              r, jacobian);
  }
  bool equalities(const double* x, double* h, double* jacobian) const override {
    return evaluate_jacobian<kJacobianStride>(equality_fn(), num_parameters(), num_equalities(), x,
                                              h, jacobian);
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
  std::vector<std::unique_ptr<const BlockFunction>> residual_block_functions() const override {
    if constexpr (HasResidualBlocks<Model>) {
      std::vector<std::unique_ptr<const BlockFunction>> out;
      out.reserve(num_residual_blocks_);
      for_residual_blocks([&](const auto& f, const int* ids, int) {
        using F = std::decay_t<decltype(f)>;
        out.push_back(std::make_unique<BlockFunctionOf<F>>(f, ids));
      });
      return out;
    } else {
      return AnyProblem::residual_block_functions();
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
        num_residual_blocks_ += which == 0;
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
  std::size_t num_residual_blocks_ = 0;     // blocks only
  mutable std::vector<int> hessian_slots_;  // blocks only: block_hessians' entry → structure
};

template <ResidualModel Model>
std::unique_ptr<AnyProblem> make_problem(std::string name, Model model) {
  return std::make_unique<ModelProblem<Model>>(std::move(name), std::move(model));
}

}  // namespace kinbench
