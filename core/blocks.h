// Residual blocks (issue 16): a formulation whose residuals and equalities are each a function
// of a few small parameter blocks declares them block by block, so that every backend sees
// the sparsity and the cost of a solve grows with the data, not with its square or cube.
//
// A block functor is Ceres' own cost functor with its sizes attached:
//
//   struct MarkerResidual : Block<6, 6, 3> {   // 6 residuals of a 6-block and a 3-block
//     double x1[3], x2[3];
//     template <class T> bool operator()(const T* motion, const T* y, T* r) const;
//   };
//
// and a formulation declares, beside num_parameters() and num_residuals():
//
//   std::vector<int> parameter_block_sizes() const;      // they partition x, in order
//   template <class Add> void residual_blocks(Add&& add) const {
//     for (int i = 0; i < n; ++i) add(MarkerResidual{...}, 0, 1 + i);  // blocks it reads
//   }
//   // optional, with num_equalities():
//   template <class Add> void equality_blocks(Add&& add) const;          // h rows, in order
//
// Residual (and equality) rows are the blocks' outputs in the order `add` is called. The
// functor is written once and evaluated with double, ceres::Jet and nested Jets as every model
// (core/model.h): ModelProblem (core/model_problem.h) builds from it the dense evaluation (for
// dense backends and small problems), the sparse Jacobians and Lagrangian Hessian (triplets, one
// Jet pass over each block's own parameters) and one BlockFunction per block, the same Jet pass
// (which the Ceres backend wraps as a cost function of exactly the block's sizes,
// solvers/ceres_bridge.h). A formulation that declares no blocks is one dense block, as before.
#pragma once

#include <ceres/jet.h>

#include <array>
#include <concepts>
#include <cstdint>
#include <utility>
#include <vector>

namespace kinbench {

// The sizes of a block functor: R outputs of parameter blocks of sizes `Sizes...`.
template <int R, int... Sizes>
struct Block {
  static_assert(R >= 1 && sizeof...(Sizes) >= 1 && ((Sizes >= 1) && ...));
  static constexpr int kNumResiduals = R;
  static constexpr int kNumBlocks = sizeof...(Sizes);
  static constexpr std::array<int, kNumBlocks> kSizes{Sizes...};
  static constexpr int kNumLocal = (Sizes + ...);  // the parameters one block reads
  static constexpr std::array<int, kNumBlocks> kOffsets = [] {
    std::array<int, kNumBlocks> o{};
    int at = 0;
    for (int i = 0; i < kNumBlocks; ++i) o[i] = at, at += kSizes[i];
    return o;
  }();
};

template <class F>
concept BlockFunctor = requires {
  { F::kNumResiduals } -> std::convertible_to<int>;
  { F::kNumBlocks } -> std::convertible_to<int>;
  { F::kNumLocal } -> std::convertible_to<int>;
};

// A visitor that accepts any block, to state the concepts below.
struct AnyBlockVisitor {
  template <class F, class... Ids>
  void operator()(const F&, Ids...) const {}
};

template <class M>
concept HasResidualBlocks = requires(const M& m, AnyBlockVisitor& add) {
  { m.parameter_block_sizes() } -> std::convertible_to<std::vector<int>>;
  m.residual_blocks(add);
};

template <class M>
concept HasEqualityBlocks = HasResidualBlocks<M> && requires(const M& m, AnyBlockVisitor& add) {
  m.equality_blocks(add);
};

// f(local + offset_0, local + offset_1, ..., out): a block functor on its parameters laid
// out contiguously (`local`, kNumLocal values).
template <class F, class T, std::size_t... I>
bool call_block_local(const F& f, const T* local, T* out, std::index_sequence<I...>) {
  return f((local + F::kOffsets[I])..., out);
}
template <class F, class T>
bool call_block_local(const F& f, const T* local, T* out) {
  return call_block_local(f, local, out, std::make_index_sequence<F::kNumBlocks>{});
}

// One block's outputs and their Jacobian (row-major R × kNumLocal) in one Jet pass over its
// own parameters, gathered from x by the blocks' offsets.
template <class F>
bool block_jacobian(const F& f, const double* x, const int* offsets, const int* ids, double* out,
                    double* jacobian) {
  constexpr int L = F::kNumLocal, R = F::kNumResiduals;
  using J = ceres::Jet<double, L>;
  std::array<J, L> local;
  for (int b = 0, k = 0; b < F::kNumBlocks; ++b) {
    const double* p = x + offsets[ids[b]];
    for (int c = 0; c < F::kSizes[b]; ++c, ++k) {
      local[k] = J(p[c]);
      local[k].v[k] = 1.0;
    }
  }
  std::array<J, R> y;
  if (!call_block_local(f, local.data(), y.data())) return false;
  for (int r = 0; r < R; ++r) {
    out[r] = y[r].a;
    for (int l = 0; l < L; ++l) jacobian[r * L + l] = y[r].v[l];
  }
  return true;
}

// The same pass on parameter blocks given by pointers (parameters[b]: block b's values), the
// Jacobian split by block as Ceres' CostFunction::Evaluate asks (jacobians[b]: row-major R ×
// kSizes[b], or null, as may be `jacobians`). Without Jacobians, one evaluation in double.
template <class F, std::size_t... I>
bool call_block_at(const F& f, double const* const* parameters, double* out,
                   std::index_sequence<I...>) {
  return f(parameters[I]..., out);
}
template <class F>
bool block_jacobian_at(const F& f, double const* const* parameters, double* out,
                       double** jacobians) {
  constexpr int L = F::kNumLocal, R = F::kNumResiduals;
  if (jacobians == nullptr) {
    return call_block_at(f, parameters, out, std::make_index_sequence<F::kNumBlocks>{});
  }
  using J = ceres::Jet<double, L>;
  std::array<J, L> local;
  for (int b = 0, k = 0; b < F::kNumBlocks; ++b) {
    for (int c = 0; c < F::kSizes[b]; ++c, ++k) {
      local[k] = J(parameters[b][c]);
      local[k].v[k] = 1.0;
    }
  }
  std::array<J, R> y;
  if (!call_block_local(f, local.data(), y.data())) return false;
  for (int r = 0; r < R; ++r) out[r] = y[r].a;
  for (int b = 0; b < F::kNumBlocks; ++b) {
    if (jacobians[b] == nullptr) continue;
    const int size = F::kSizes[b], offset = F::kOffsets[b];
    for (int r = 0; r < R; ++r) {
      for (int c = 0; c < size; ++c) jacobians[b][r * size + c] = y[r].v[offset + c];
    }
  }
  return true;
}

// The global columns of a block's local parameters.
template <class F>
void block_columns(const int* offsets, const int* ids, int* columns) {
  for (int b = 0, k = 0; b < F::kNumBlocks; ++b) {
    for (int c = 0; c < F::kSizes[b]; ++c, ++k) columns[k] = offsets[ids[b]] + c;
  }
}

// Triplets of a sparse matrix: entry k is (rows[k], cols[k]).
struct Triplets {
  std::vector<int> rows, cols;
  std::int64_t size() const { return static_cast<std::int64_t>(rows.size()); }
};

}  // namespace kinbench
