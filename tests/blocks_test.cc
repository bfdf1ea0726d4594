// Residual blocks (core/blocks.h, issue 16): a formulation declared block by block gets its
// dense and sparse evaluations, Ceres' residual blocks and its linear solver from the one
// functor; a wrong declaration is refused at make_problem.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "core/model_problem.h"
#include "problems/registry.h"
#include "solvers/ceres_settings.h"
#include "solvers/registry.h"
#include "tests/testing/derivative_check.h"

namespace kinbench {
namespace {

// The chained Rosenbrock function: x_0 … x_{k−1}, one scalar parameter block each, residual
// block i = [10 (x_{i+1} − x_i²), 1 − x_i] over blocks i and i + 1; one equality over the two
// ends, x_0² + x_{k−1}² = 2. Its minimum is x = 1 (zero residual, feasible).
struct FreeChain {
  int k = 5;
  struct Pair : Block<2, 1, 1> {
    template <class T>
    bool operator()(const T* a, const T* b, T* r) const {
      r[0] = lift<T>(10.0) * (b[0] - a[0] * a[0]);
      r[1] = lift<T>(1.0) - a[0];
      return true;
    }
  };
  int num_parameters() const { return k; }
  int num_residuals() const { return 2 * (k - 1); }
  std::vector<int> parameter_block_sizes() const { return std::vector<int>(k, 1); }
  template <class Add>
  void residual_blocks(Add&& add) const {
    for (int i = 0; i + 1 < k; ++i) add(Pair{}, i, i + 1);
  }
  void initial_guess(double* x) const {
    for (int i = 0; i < k; ++i) x[i] = 0.8 + 0.1 * (i % 3);
  }
};
struct Chain : FreeChain {
  struct Ends : Block<1, 1, 1> {
    template <class T>
    bool operator()(const T* a, const T* b, T* h) const {
      h[0] = a[0] * a[0] + b[0] * b[0] - lift<T>(2.0);
      return true;
    }
  };
  int num_equalities() const { return 1; }
  template <class Add>
  void equality_blocks(Add&& add) const {
    add(Ends{}, 0, k - 1);
  }
};

TEST(Blocks, JacobianIsAnalyticAndSparse) {
  const auto p = make_problem("chain", Chain{{5}});
  EXPECT_TRUE(p->has_blocks());
  EXPECT_EQ(p->num_parameter_blocks(), 5);
  EXPECT_EQ(p->jacobian_nonzeros(), 4 * 4);  // 4 blocks of 2 rows × 2 columns
  EXPECT_EQ(p->equality_jacobian_nonzeros(), 2);
  const double x[] = {0.3, -0.7, 1.1, 0.2, -0.4};
  std::vector<double> r(8), values(16);
  ASSERT_TRUE(p->evaluate_sparse(x, r.data(), values.data()));
  const Triplets& t = p->jacobian_structure();
  for (int i = 0; i < 4; ++i) {
    // Block i, row-major over (x_i, x_{i+1}): [−20 x_i, 10; −1, 0], exact in floating point.
    const double want[] = {-20.0 * x[i], 10.0, -1.0, 0.0};
    for (int e = 0; e < 4; ++e) {
      EXPECT_EQ(t.rows[4 * i + e], 2 * i + e / 2);
      EXPECT_EQ(t.cols[4 * i + e], i + e % 2);
      EXPECT_EQ(values[4 * i + e], want[e]);
    }
    EXPECT_EQ(r[2 * i], 10.0 * (x[i + 1] - x[i] * x[i]));
  }
  // Lower triangle of the Hessian: the diagonal, the subdiagonal, and the ends' (4, 0).
  EXPECT_EQ(p->hessian_structure().size(), 5 + 4 + 1);
}

TEST(Blocks, DerivativesMatchCentralDifferencesAndTheDensePath) {
  std::mt19937_64 rng(16);
  std::normal_distribution<double> normal(0.0, 0.7);
  for (int k : {2, 3, 11, 40}) {
    const auto p = make_problem("chain", Chain{{k}});
    std::vector<double> x(k), lambda = {normal(rng)};
    for (double& v : x) v = normal(rng);
    EXPECT_TRUE(testing::derivatives_match(*p, x, lambda, 0.6)) << "k = " << k;
  }
}

// A declaration that does not add up is the formulation author's error, caught when the
// problem is made.
struct WrongSizes : Chain {
  std::vector<int> parameter_block_sizes() const { return std::vector<int>(k - 1, 1); }
};
struct WrongBlockSize : Chain {
  std::vector<int> parameter_block_sizes() const {
    std::vector<int> s(k - 1, 1);
    s[0] = 2;  // block 0 has two parameters, Pair reads one
    return s;
  }
};
struct SameBlockTwice : Chain {
  template <class Add>
  void residual_blocks(Add&& add) const {
    for (int i = 0; i + 1 < k; ++i) add(Pair{}, i, i == 1 ? i : i + 1);
  }
};
struct WrongRows : Chain {
  int num_residuals() const { return 2 * k; }
};

TEST(Blocks, AWrongDeclarationIsRefused) {
  EXPECT_THROW(make_problem("x", WrongSizes{}), std::logic_error);
  EXPECT_THROW(make_problem("x", WrongBlockSize{}), std::logic_error);
  EXPECT_THROW(make_problem("x", SameBlockTwice{}), std::logic_error);
  EXPECT_THROW(make_problem("x", WrongRows{}), std::logic_error);
}

// A chain of triples: each parameter block is read by up to three residual blocks, so no
// independent set holds half of them.
struct Triples : FreeChain {
  struct Three : Block<1, 1, 1, 1> {
    template <class T>
    bool operator()(const T* a, const T* b, const T* c, T* r) const {
      r[0] = a[0] + b[0] * c[0] - lift<T>(1.0);
      return true;
    }
  };
  int num_residuals() const { return k - 2; }
  template <class Add>
  void residual_blocks(Add&& add) const {
    for (int i = 0; i + 2 < k; ++i) add(Three{}, i, i + 1, i + 2);
  }
};

TEST(Blocks, CeresLinearSolverFollowsTheStructure) {
  // Small, or one dense block: dense QR.
  EXPECT_EQ(ceres_structure(*make_problem("chain", FreeChain{50})).linear_solver, ceres::DENSE_QR);
  // rigid_correction `reduced`: the points are independent, the motion is the rest (6).
  const ProblemEntry& rigid = *find_problem("rigid_correction");
  const auto body = rigid.from_json(generate_instance(rigid, {{"points", 500}, {"noise", 0.01}}));
  const auto reduced = body->formulation("reduced");
  const CeresStructure s = ceres_structure(*reduced);
  EXPECT_EQ(s.linear_solver, ceres::DENSE_SCHUR);
  EXPECT_EQ(s.eliminate.size(), 500u);
  EXPECT_EQ(std::count(s.eliminate.begin(), s.eliminate.end(), 0), 0) << "the motion is kept";
  // A chain: every other parameter eliminated, 1500 left: sparse Schur.
  EXPECT_EQ(ceres_structure(*make_problem("chain", FreeChain{3000})).linear_solver,
            ceres::SPARSE_SCHUR);
  // Triples: a third at most is independent: sparse Cholesky, nothing eliminated.
  const CeresStructure t = ceres_structure(*make_problem("triples", Triples{{3000}}));
  EXPECT_EQ(t.linear_solver, ceres::SPARSE_NORMAL_CHOLESKY);
  EXPECT_TRUE(t.eliminate.empty());
}

// The backends that take blocks reach the chain's minimum x = 1 on 3000 parameters (Ceres with
// the sparse Schur solver, L-BFGS; Ipopt with the ends' equality), the dense ones decline.
TEST(Blocks, SparseBackendsSolveALongChain) {
  const auto free = make_problem("chain", FreeChain{3000});
  const auto constrained = make_problem("chain", Chain{{3000}});
  SolveOptions options;
  options.time_limit_s = 10.0;
  const std::pair<const char*, const AnyProblem*> runs[] = {
      {"ceres", free.get()}, {"ipopt", free.get()}, {"ipopt", constrained.get()}};
  for (const auto& [name, p] : runs) {
    const SolveResult r = find_solver(name)->make()->solve(*p, options);
    ASSERT_EQ(r.status, Status::kOk) << name << ": " << r.reason;
    for (double v : r.x) ASSERT_NEAR(v, 1.0, 1e-6) << name;
  }
  const SolveResult tiny = find_solver("tiny")->make()->solve(*free, options);
  EXPECT_EQ(tiny.status, Status::kSkipped) << tiny.reason;
}

}  // namespace
}  // namespace kinbench
