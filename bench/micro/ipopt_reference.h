// The reference side of the Ipopt anchors (issue 15; anchor/<case>/reference in
// kinbench_micro): a minimal TNLP on the same AnyProblem, wired the way Ipopt's own examples
// wire one (dense triangle Hessian and Jacobian straight from the shared evaluator, no caching,
// no size check), one IpoptApplication created once and reused across solves, and the options
// the `ipopt` backend sets (solvers/ipopt.cc). kinbench/reference is then the backend's own
// cost around the same solve.
#pragma once

#include <benchmark/benchmark.h>

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>
#include <memory>
#include <string>
#include <vector>

#include "bench/micro/anchor.h"
#include "core/any_problem.h"
#include "core/solver.h"
#include "solvers/ipopt_settings.h"
#include "solvers/registry.h"

namespace kinbench::micro {

class MinimalNlp final : public Ipopt::TNLP {
 public:
  using Index = Ipopt::Index;
  using Number = Ipopt::Number;
  explicit MinimalNlp(const AnyProblem& p)
      : p_(p),
        n_(p.num_parameters()),
        m_(p.num_equalities()),
        r_(p.num_residuals()),
        J_(static_cast<size_t>(p.num_residuals()) * n_),
        H_(static_cast<size_t>(n_) * n_),
        Jh_(static_cast<size_t>(m_) * n_) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac, Index& nnz_h,
                    IndexStyleEnum& style) override {
    n = n_, m = m_, nnz_jac = n_ * m_, nnz_h = n_ * (n_ + 1) / 2, style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Index n, Number* xl, Number* xu, Index m, Number* gl, Number* gu) override {
    for (Index i = 0; i < n; ++i) xl[i] = -1e19, xu[i] = 1e19;
    for (Index j = 0; j < m; ++j) gl[j] = gu[j] = 0.0;
    return true;
  }
  bool get_starting_point(Index n, bool, Number* x, bool, Number*, Number*, Index, bool,
                          Number*) override {
    const auto x0 = p_.initial_guess();
    for (Index i = 0; i < n; ++i) x[i] = x0[i];
    return true;
  }
  bool eval_f(Index, const Number* x, bool, Number& f) override {
    if (!p_.evaluate(x, r_.data(), nullptr)) return false;
    f = half_squared_norm(r_.data(), static_cast<int>(r_.size()));
    return true;
  }
  bool eval_grad_f(Index n, const Number* x, bool, Number* g) override {
    if (!p_.evaluate(x, r_.data(), J_.data())) return false;
    gradient_of_half_squared_norm(J_.data(), r_.data(), static_cast<int>(r_.size()), n, g);
    return true;
  }
  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    return p_.equalities(x, g, nullptr);
  }
  bool eval_jac_g(Index n, const Number* x, bool, Index m, Index, Index* rows, Index* cols,
                  Number* values) override {
    if (values == nullptr) {
      for (Index i = 0, k = 0; i < m; ++i) {
        for (Index j = 0; j < n; ++j, ++k) rows[k] = i, cols[k] = j;
      }
      return true;
    }
    std::vector<double> h(m);
    return p_.equalities(x, h.data(), values);
  }
  bool eval_h(Index n, const Number* x, bool, Number sigma, Index, const Number* lambda, bool,
              Index, Index* rows, Index* cols, Number* values) override {
    if (values == nullptr) {
      for (Index i = 0, k = 0; i < n; ++i) {
        for (Index j = 0; j <= i; ++j, ++k) rows[k] = i, cols[k] = j;
      }
      return true;
    }
    if (!p_.lagrangian_hessian(x, sigma, lambda, H_.data())) return false;
    for (Index i = 0, k = 0; i < n; ++i) {
      for (Index j = 0; j <= i; ++j, ++k) values[k] = H_[i * n + j];
    }
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn, Index, const Number*, const Number*, const Number*,
                         Index, const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {}

 private:
  const AnyProblem& p_;
  const int n_, m_;
  std::vector<double> r_, J_, H_, Jh_;
};

// anchor/<name>/kinbench (the `ipopt` backend) and anchor/<name>/reference (MinimalNlp, one
// application reused, the backend's options) on `problem` from its default start.
inline void register_ipopt_anchor(const std::string& name,
                                  std::shared_ptr<const AnyProblem> problem) {
  register_backend_anchor(name, "ipopt", problem);
  benchmark::RegisterBenchmark(
      ("anchor/" + name + "/reference").c_str(), [problem](benchmark::State& state) {
        const SolveOptions defaults;
        Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
        auto o = app->Options();
        o->SetIntegerValue("print_level", 0);
        o->SetStringValue("sb", "yes");
        o->SetNumericValue("tol", defaults.gradient_tolerance);
        o->SetNumericValue("constr_viol_tol", defaults.constraint_tolerance);
        o->SetIntegerValue("max_iter", defaults.max_iterations);
        o->SetNumericValue("max_cpu_time", defaults.time_limit_s);
        o->SetIntegerValue("mumps_mem_percent", kIpoptMumpsMemPercent);
        if (app->Initialize(std::string()) != Ipopt::Solve_Succeeded) {
          state.SkipWithError("Ipopt failed to initialise");
          return;
        }
        Ipopt::ApplicationReturnStatus code = Ipopt::Internal_Error;
        for (auto _ : state) {
          Ipopt::SmartPtr<Ipopt::TNLP> nlp = new MinimalNlp(*problem);
          code = app->OptimizeTNLP(nlp);
        }
        if (code != Ipopt::Solve_Succeeded) state.SkipWithError("Ipopt did not succeed");
      });
}

}  // namespace kinbench::micro
