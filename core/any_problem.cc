#include "core/any_problem.h"

#include <cmath>
#include <limits>

namespace kinbench {

double AnyProblem::cost(const double* x) const {
  std::vector<double> r(num_residuals());
  if (!evaluate(x, r.data(), nullptr)) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0.0;
  for (double v : r) sum += v * v;
  return 0.5 * sum;
}

// --- The dense defaults of the sparse interface: one block, every entry ---------------------

const std::vector<int>& AnyProblem::parameter_block_offsets() const {
  std::call_once(offsets_built_, [&] { dense_offsets_ = {0, num_parameters()}; });
  return dense_offsets_;
}

std::int64_t AnyProblem::jacobian_nonzeros() const {
  return static_cast<std::int64_t>(num_residuals()) * num_parameters();
}
std::int64_t AnyProblem::equality_jacobian_nonzeros() const {
  return static_cast<std::int64_t>(num_equalities()) * num_parameters();
}
std::int64_t AnyProblem::hessian_nonzeros_bound() const {
  const std::int64_t n = num_parameters();
  return n * (n + 1) / 2;
}

const Triplets& AnyProblem::jacobian_structure() const {
  std::call_once(built_[0], [&] { build_structure(Matrix::kJacobian, &structure_[0]); });
  return structure_[0];
}
const Triplets& AnyProblem::equality_jacobian_structure() const {
  std::call_once(built_[1], [&] { build_structure(Matrix::kEqualityJacobian, &structure_[1]); });
  return structure_[1];
}
const Triplets& AnyProblem::hessian_structure() const {
  std::call_once(built_[2], [&] { build_structure(Matrix::kHessian, &structure_[2]); });
  return structure_[2];
}

void AnyProblem::build_structure(Matrix which, Triplets* out) const {
  const int n = num_parameters();
  const bool hessian = which == Matrix::kHessian;
  const int rows = hessian ? n : which == Matrix::kJacobian ? num_residuals() : num_equalities();
  const std::int64_t size = hessian ? hessian_nonzeros_bound() : std::int64_t{rows} * n;
  out->rows.reserve(size);
  out->cols.reserve(size);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < (hessian ? i + 1 : n); ++j) {
      out->rows.push_back(i);
      out->cols.push_back(j);
    }
  }
}

bool AnyProblem::evaluate_sparse(const double* x, double* residuals, double* values) const {
  return evaluate(x, residuals, values);  // dense, row-major: the structure's order
}

bool AnyProblem::equalities_sparse(const double* x, double* h, double* values) const {
  return equalities(x, h, values);
}

bool AnyProblem::lagrangian_hessian_sparse(const double* x, double sigma, const double* lambda,
                                           double* values) const {
  const int n = num_parameters();
  thread_local std::vector<double> dense;  // reused: a solve asks for one at every iteration
  dense.resize(static_cast<std::size_t>(n) * n);
  if (!lagrangian_hessian(x, sigma, lambda, dense.data())) return false;
  for (int i = 0, k = 0; i < n; ++i) {
    for (int j = 0; j <= i; ++j, ++k) values[k] = dense[static_cast<std::size_t>(i) * n + j];
  }
  return true;
}

bool AnyProblem::cost_and_gradient(const double* x, double* cost, double* gradient) const {
  const int n = num_parameters(), m = num_residuals();
  thread_local std::vector<double> r, jacobian;
  r.resize(m);
  jacobian.resize(static_cast<std::size_t>(m) * n);
  if (!evaluate(x, r.data(), jacobian.data())) return false;
  double sum = 0.0;
  for (int j = 0; j < n; ++j) gradient[j] = 0.0;
  for (int i = 0; i < m; ++i) {
    sum += r[i] * r[i];
    const double* row = jacobian.data() + static_cast<std::size_t>(i) * n;
    for (int j = 0; j < n; ++j) gradient[j] += row[j] * r[i];
  }
  *cost = 0.5 * sum;
  return true;
}

namespace {

// evaluate() on all of x, one parameter block.
class DenseFunction final : public BlockFunction {
 public:
  explicit DenseFunction(const AnyProblem* problem)
      : BlockFunction(problem->num_residuals()), problem_(problem) {}
  std::span<const int> parameter_blocks() const override { return kAll; }
  bool evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    return problem_->evaluate(parameters[0], residuals,
                              jacobians == nullptr ? nullptr : jacobians[0]);
  }

 private:
  static constexpr int kAll[1] = {0};
  const AnyProblem* problem_;
};

}  // namespace

std::unique_ptr<const BlockFunction> AnyProblem::dense_function() const {
  return std::make_unique<DenseFunction>(this);
}

std::vector<std::unique_ptr<const BlockFunction>> AnyProblem::residual_block_functions() const {
  std::vector<std::unique_ptr<const BlockFunction>> out;
  out.push_back(dense_function());
  return out;
}

}  // namespace kinbench
