// AnyProblem: the double-only, type-erased view of one formulation of one instance, what every
// backend sees. It is made from a model (core/model.h) by make_problem (core/model_problem.h);
// its derivatives come from the model's Jet evaluators, and it names no backend's types: a
// backend that wants its own cost functions wraps residual_block_functions() (Ceres:
// solvers/ceres_bridge.h).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "core/blocks.h"

namespace kinbench {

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

// A residual block as a function of the parameter blocks it reads, value and Jacobian: Ceres'
// CostFunction::Evaluate contract in plain doubles, so that a backend wraps it without core
// seeing the backend. parameters[b] holds the values of parameter block parameter_blocks()[b];
// `jacobians` may be null, and so may each jacobians[b], else it receives the row-major
// num_residuals() x (size of that block) Jacobian.
class BlockFunction {
 public:
  explicit BlockFunction(int num_residuals) : num_residuals_(num_residuals) {}
  virtual ~BlockFunction() = default;
  int num_residuals() const { return num_residuals_; }
  virtual std::span<const int> parameter_blocks() const = 0;
  virtual bool evaluate(double const* const* parameters, double* residuals,
                        double** jacobians) const = 0;

 private:
  int num_residuals_;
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
  // r(x) as functions of the parameter blocks, for a backend that builds its own cost
  // functions (Ceres: solvers/ceres_bridge.h): one per declared residual block, in row order,
  // on the parameter blocks at parameter_block_offsets(); else dense_function(). They refer to
  // this problem's model, so they must not outlive this AnyProblem.
  virtual std::vector<std::unique_ptr<const BlockFunction>> residual_block_functions() const;
  // r(x) on all of x as one parameter block: evaluate() as a BlockFunction.
  std::unique_ptr<const BlockFunction> dense_function() const;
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

}  // namespace kinbench
