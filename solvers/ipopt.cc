// Backends `ipopt` and `ipopt:lbfgs`: Ipopt's interior-point method on
//   min ½‖r(x)‖²  s.t.  h(x) = 0,
// gradient and constraint Jacobian from the shared Jet evaluator, as sparse triplets
// (AnyProblem's sparse interface: per residual block, or dense for a formulation without);
// `ipopt` passes the exact Hessian of the Lagrangian (nested Jets,
// AnyProblem::lagrangian_hessian_sparse), `ipopt:lbfgs` lets Ipopt build its limited-memory
// quasi-Newton approximation instead.
#include <IpoptConfig.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <IpIpoptApplication.hpp>
#include <IpIpoptCalculatedQuantities.hpp>
#include <IpIpoptData.hpp>
#include <IpJournalist.hpp>
#include <IpOrigIpoptNLP.hpp>
#include <IpRegOptions.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <IpTNLPAdapter.hpp>
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <map>

#include "core/timer.h"
#include "solvers/ipopt_settings.h"
#include "solvers/option_table.h"
#include "solvers/registry.h"

namespace kinbench {
namespace {

using Ipopt::Index;
using Ipopt::Number;

// Ipopt treats |bound| >= 1e19 as infinite (its nlp_{lower,upper}_bound_inf options).
constexpr double kIpoptInfinity = 1e19;
// Matrix entries beyond this (a dense Hessian of n ≈ 20000) overflow Ipopt's int indices long
// before memory runs out.
constexpr std::int64_t kMaxEntries = 200'000'000;

// Seconds per unit of the first iteration (core/size_model.h), measured with
// kinbench_size_model (docs/benchmarking.md, "Size models"): the exact Hessian from nested Jets
// and the KKT factorisation; for the limited-memory variant the KKT factorisation alone.
constexpr double kExactSecondsPerUnit = 1.25e-8;
constexpr double kExactConstrainedSecondsPerUnit = 3.6e-9;
constexpr double kLimitedMemoryConstrainedSecondsPerUnit = 2.1e-10;
// Per unit (SizeModel::Work::kSparse: nonzeros of both Jacobians and of the Hessian's blocks)
// of an iteration on a block-sparse formulation, the Hessian's blocks from nested Jets and
// MUMPS' sparse factorisation: on rigid_correction `constrained` at 10⁴ markers (3.9e6 units)
// 7.4e-7 s (11.5 s, 4 iterations), with the limited-memory Hessian 2.3e-7 (6.3 s, 7);
// `reduced` 2.8e-7. Rounded up.
constexpr double kSparseSecondsPerUnit = 1e-6;
constexpr double kLimitedMemorySparseSecondsPerUnit = 3e-7;

// The NLP through AnyProblem's sparse interface: the structures of the equality Jacobian and
// of the Lagrangian Hessian's lower triangle as triplets (dense, row-major, for a formulation
// without residual blocks), the gradient Jᵀr in O(nonzeros).
class Nlp final : public Ipopt::TNLP {
 public:
  Nlp(const AnyProblem& problem, std::vector<double> x0, bool exact_hessian)
      : p_(problem),
        n_(problem.num_parameters()),
        m_(problem.num_equalities()),
        exact_hessian_(exact_hessian),
        x0_(std::move(x0)),
        r_(problem.num_residuals()),
        h_(problem.num_equalities()) {}

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = n_;
    m = m_;
    nnz_jac_g = static_cast<Index>(p_.equality_jacobian_structure().size());
    // Not built for Ipopt's quasi-Newton approximation, which never asks for it.
    nnz_h_lag = exact_hessian_ ? static_cast<Index>(p_.hessian_structure().size()) : 0;
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    const auto lo = p_.lower_bounds(), hi = p_.upper_bounds();
    for (Index i = 0; i < n; ++i) {
      x_l[i] = std::isfinite(lo[i]) ? lo[i] : -kIpoptInfinity;
      x_u[i] = std::isfinite(hi[i]) ? hi[i] : kIpoptInfinity;
    }
    for (Index j = 0; j < m; ++j) g_l[j] = g_u[j] = 0.0;
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number*, Number*, Index,
                          bool init_lambda, Number*) override {
    if (init_z || init_lambda) return false;  // no warm start of the multipliers
    if (init_x) std::copy(x0_.begin(), x0_.begin() + n, x);
    return true;
  }

  // f and its gradient are cached for the x they were computed at. Ipopt's new_x flag says
  // whether x changed since *any* callback, so eval_g may have consumed it: the cache compares
  // x itself. Each computation of r(x) counts one evaluation (SolveResult::evaluations), the
  // gradient's (cost_and_gradient, r and Jᵀr) also one Jacobian evaluation; a cache hit counts
  // nothing, and f after ∇f at the same x is the gradient's.
  bool eval_f(Index, const Number* x, bool, Number& f) override {
    return guarded([&] {
      if (!same_x(x, f_x_)) {
        f_x_.clear();  // no cached value while the model runs (it may throw)
        ++evaluations_;
        f_ok_ = p_.evaluate_sparse(x, r_.data(), nullptr);
        f_ = f_ok_ ? half_squared_norm(r_.data(), static_cast<int>(r_.size())) : 0.0;
        f_x_.assign(x, x + n_);
      }
      f = f_;
      return f_ok_;
    });
  }

  bool eval_grad_f(Index, const Number* x, bool, Number* grad) override {
    return guarded([&] {
      if (!same_x(x, g_x_)) {
        g_x_.clear();
        ++evaluations_;
        ++jacobian_evaluations_;
        gradient_.resize(n_);
        double f = 0.0;
        g_ok_ = p_.cost_and_gradient(x, &f, gradient_.data());
        g_x_.assign(x, x + n_);
        if (g_ok_) f_x_ = g_x_, f_ = f, f_ok_ = true;
      }
      std::copy(gradient_.begin(), gradient_.end(), grad);
      return g_ok_;
    });
  }

  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    return guarded([&] { return p_.equalities_sparse(x, g, nullptr); });
  }

  bool eval_jac_g(Index, const Number* x, bool, Index, Index nele, Index* rows, Index* cols,
                  Number* values) override {
    return guarded([&] {
      if (values == nullptr)
        return copy_structure(p_.equality_jacobian_structure(), nele, rows, cols);
      return p_.equalities_sparse(x, h_.data(), values);
    });
  }

  bool eval_h(Index, const Number* x, bool, Number obj_factor, Index, const Number* lambda, bool,
              Index nele, Index* rows, Index* cols, Number* values) override {
    return guarded([&] {
      if (values == nullptr) return copy_structure(p_.hessian_structure(), nele, rows, cols);
      return p_.lagrangian_hessian_sparse(x, obj_factor, lambda, values);
    });
  }

  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number*,
                         const Number*, Index, const Number*, const Number*, Number obj_value,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    x_final_.assign(x, x + n);
    objective_ = obj_value;
  }

  // A traced solve's hook (core/trace.h). Ipopt 3.11 has no get_curr_iterate: the iterate is
  // taken from Ipopt's own data, ip_data->curr()->x() unscaled by the OrigIpoptNLP's scaling
  // and resorted into the TNLP's order (fixed variables put back) by its TNLPAdapter, the way
  // Ipopt builds finalize_solution's x. In the restoration phase ip_cq belongs to the
  // restoration NLP and no TNLPAdapter is reachable: those iterates are not recorded. inf_du is
  // the gradient norm, d_norm (the primal step's ∞-norm) the step norm.
  bool intermediate_callback(Ipopt::AlgorithmMode, Index iter, Number, Number, Number inf_du,
                             Number, Number d_norm, Number, Number, Number, Index,
                             const Ipopt::IpoptData* ip_data,
                             Ipopt::IpoptCalculatedQuantities* ip_cq) override {
    if (trace_ == nullptr || ip_data == nullptr || ip_cq == nullptr) return true;
    auto* orig = dynamic_cast<Ipopt::OrigIpoptNLP*>(Ipopt::GetRawPtr(ip_cq->GetIpoptNLP()));
    if (orig == nullptr) return true;
    auto* adapter = dynamic_cast<Ipopt::TNLPAdapter*>(Ipopt::GetRawPtr(orig->nlp()));
    if (adapter == nullptr || Ipopt::IsNull(ip_data->curr())) return true;
    trace_x_.resize(n_);
    adapter->ResortX(*orig->NLP_scaling()->unapply_vector_scaling_x(ip_data->curr()->x()),
                     trace_x_.data());
    trace_->record({.iteration = iter,
                    .evaluations = evaluations_,
                    .jacobian_evaluations = jacobian_evaluations_,
                    .gradient_norm = inf_du,
                    .step_norm = iter == 0 ? std::numeric_limits<double>::quiet_NaN() : d_norm},
                   trace_x_.data(), trace_x_.size());
    return true;
  }
  void set_trace(Trace* trace) { trace_ = trace; }

  const std::vector<double>& x_final() const { return x_final_; }
  double objective() const { return objective_; }
  int evaluations() const { return evaluations_; }
  int jacobian_evaluations() const { return jacobian_evaluations_; }
  // The first exception the model threw in a callback; null when none did.
  const std::exception_ptr& exception() const { return exception_; }

 private:
  // A callback's body. An exception from the model is kept (solve() reports it as an `error`
  // with its message) and passed on: Ipopt then ends its run (NonIpopt_Exception_Thrown).
  template <class F>
  bool guarded(F&& body) {
    try {
      return body();
    } catch (const std::exception&) {
      if (!exception_) exception_ = std::current_exception();
      throw;
    }
  }
  bool same_x(const Number* x, const std::vector<double>& cached) const {
    return !cached.empty() && std::equal(cached.begin(), cached.end(), x);
  }
  static bool copy_structure(const Triplets& t, Index nele, Index* rows, Index* cols) {
    if (t.size() != nele) return false;
    std::copy(t.rows.begin(), t.rows.end(), rows);
    std::copy(t.cols.begin(), t.cols.end(), cols);
    return true;
  }

  const AnyProblem& p_;
  const int n_, m_;
  const bool exact_hessian_;
  std::vector<double> x0_, r_, h_, x_final_, f_x_, g_x_, gradient_, trace_x_;
  Trace* trace_ = nullptr;
  double f_ = 0.0;
  bool f_ok_ = false, g_ok_ = false;
  int evaluations_ = 0, jacobian_evaluations_ = 0;
  std::exception_ptr exception_;
  double objective_ = std::numeric_limits<double>::quiet_NaN();
};

struct StatusMap {
  Ipopt::ApplicationReturnStatus code;
  const char* name;
  Status status;
};

constexpr StatusMap kStatusMap[] = {
    {Ipopt::Solve_Succeeded, "Solve_Succeeded", Status::kOk},
    // Ipopt's own "acceptable" tolerances were met but not the requested ones.
    {Ipopt::Solved_To_Acceptable_Level, "Solved_To_Acceptable_Level", Status::kOk},
    {Ipopt::Feasible_Point_Found, "Feasible_Point_Found", Status::kFailed},
    {Ipopt::Infeasible_Problem_Detected, "Infeasible_Problem_Detected", Status::kFailed},
    {Ipopt::Search_Direction_Becomes_Too_Small, "Search_Direction_Becomes_Too_Small",
     Status::kFailed},
    {Ipopt::Diverging_Iterates, "Diverging_Iterates", Status::kFailed},
    {Ipopt::User_Requested_Stop, "User_Requested_Stop", Status::kFailed},
    {Ipopt::Maximum_Iterations_Exceeded, "Maximum_Iterations_Exceeded", Status::kMaxIterations},
    {Ipopt::Restoration_Failed, "Restoration_Failed", Status::kFailed},
    {Ipopt::Error_In_Step_Computation, "Error_In_Step_Computation", Status::kFailed},
    {Ipopt::Maximum_CpuTime_Exceeded, "Maximum_CpuTime_Exceeded", Status::kTimeout},
    {Ipopt::Not_Enough_Degrees_Of_Freedom, "Not_Enough_Degrees_Of_Freedom", Status::kFailed},
    {Ipopt::Invalid_Problem_Definition, "Invalid_Problem_Definition", Status::kError},
    {Ipopt::Invalid_Option, "Invalid_Option", Status::kError},
    {Ipopt::Invalid_Number_Detected, "Invalid_Number_Detected", Status::kFailed},
    {Ipopt::Unrecoverable_Exception, "Unrecoverable_Exception", Status::kError},
    {Ipopt::NonIpopt_Exception_Thrown, "NonIpopt_Exception_Thrown", Status::kError},
    {Ipopt::Insufficient_Memory, "Insufficient_Memory", Status::kError},
    {Ipopt::Internal_Error, "Internal_Error", Status::kError},
};

// One IpoptApplication per variant and thread, created and initialised on first use and reused
// by every later solve (a worker process solves many instances): creating one costs about
// 0.7 ms, several times a small solve (issue 15). OptimizeTNLP builds a new algorithm from the
// options at every call, and each solve clears and sets every option it runs with
// (set_options), so no solve inherits another's. Null when Ipopt cannot initialise.
Ipopt::SmartPtr<Ipopt::IpoptApplication> application(bool limited_memory) {
  thread_local Ipopt::SmartPtr<Ipopt::IpoptApplication> apps[2];
  Ipopt::SmartPtr<Ipopt::IpoptApplication>& app = apps[limited_memory ? 1 : 0];
  if (Ipopt::IsNull(app)) {
    Ipopt::SmartPtr<Ipopt::IpoptApplication> made = IpoptApplicationFactory();
    auto opts = made->Options();
    opts->SetIntegerValue("print_level", 0);  // read by Initialize, for the console journal
    // "" skips Ipopt's default options file: a stray ipopt.opt in the working directory
    // would otherwise change benchmark results silently. Options come from SolveOptions and
    // the native options.
    if (made->Initialize(std::string()) != Ipopt::Solve_Succeeded) return nullptr;
    app = made;
  }
  return app;
}

// Options that decide where Ipopt writes, read once by Initialize or printing on stdout, which
// is the worker's: kinbench keeps every solve silent, so they cannot be set.
constexpr const char* kOutputOptions[] = {"print_level",
                                          "file_print_level",
                                          "output_file",
                                          "option_file_name",
                                          "print_options_documentation",
                                          "sb"};

// Options kinbench's use of Ipopt fixes, accepted only at this value (Ipopt's default):
// docs/backend-options.md, "Bounds".
struct FixedOption {
  const char* name;
  const char* value;
  const char* why;
};
constexpr FixedOption kFixedOptions[] = {
    {"skip_finalize_solution_call", "no",
     "kinbench reads the answer in finalize_solution: without it a converged solve has none"},
    {"derivative_test", "none",
     "a debugging aid whose finite differences (n evaluations and more) run before the first "
     "iteration, outside the time limit, and whose report goes to Ipopt's silenced output "
     "(kinbench's derivatives are exact Jets, tested by its own derivative checks)"},
    {"jacobian_approximation", "exact",
     "kinbench gives Ipopt exact Jacobians; finite differences cost n evaluations of the "
     "equalities at every iteration, which the time limit's size models do not count"},
    {"warm_start_init_point", "no",
     "kinbench gives Ipopt a starting point, no starting multipliers: every solve would fail "
     "(Unrecoverable_Exception)"},
};

// Options that size the work inside one iteration, or the storage, and their library defaults:
// capped (option_table.h, inner_work_cap). mumps_mem_percent has its own cap, below.
struct CappedOption {
  const char* name;
  int library_default;
};
constexpr CappedOption kCappedOptions[] = {{"max_soc", 4},
                                           {"max_refinement_steps", 10},
                                           {"min_refinement_steps", 1},
                                           {"quality_function_max_section_steps", 8}};
// MUMPS allocates (1 + p/100) × its estimate at every factorisation (and Ipopt doubles p when
// that runs short, docs/backend-options.md): Ipopt's own default, 1000, is the most kinbench
// takes.
constexpr int kMaxMumpsMemPercent = 1000;

// The linear solvers Ipopt names options after (ma57_pivtol, pardiso_order, ...). Their
// options are read only by that solver: for one this Ipopt lacks, they would be silently
// ignored.
constexpr const char* kLinearSolverFamilies[] = {"ma27", "ma28",  "ma57",    "ma77", "ma86",
                                                 "ma97", "mumps", "pardiso", "wsmp"};

// The option's name without its prefix: Ipopt reads "resto.<name>" in its restoration phase
// (and its registry answers for any "<prefix>.<name>").
std::string option_tag(const std::string& key) {
  const size_t dot = key.rfind('.');
  return dot == std::string::npos ? key : key.substr(dot + 1);
}

// Ipopt's errors for one solve, as it reports them on its journal (its console is silent):
// messages at J_STRONGWARNING and above.
class MessageJournal final : public Ipopt::Journal {
 public:
  MessageJournal() : Ipopt::Journal("kinbench", Ipopt::J_STRONGWARNING) {}
  const std::string& text() const { return text_; }

 protected:
  void PrintImpl(Ipopt::EJournalCategory, Ipopt::EJournalLevel, const char* s) override {
    if (text_.size() < 4096) text_ += s;
  }
  void PrintfImpl(Ipopt::EJournalCategory, Ipopt::EJournalLevel, const char* format,
                  va_list ap) override {
    char buffer[1024];
    std::vsnprintf(buffer, sizeof buffer, format, ap);
    if (text_.size() < 4096) text_ += buffer;
  }
  void FlushBufferImpl() override {}

 private:
  std::string text_;
};

// min ½((x₀ − 1)² + (x₁ − 2)²) s.t. x₀ + x₁ = 3: the trial problem of try_options.
class TrialNlp final : public Ipopt::TNLP {
 public:
  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = 2, m = 1, nnz_jac_g = 2, nnz_h_lag = 2, index_style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Index, Number* x_l, Number* x_u, Index, Number* g_l, Number* g_u) override {
    x_l[0] = x_l[1] = -kIpoptInfinity;
    x_u[0] = x_u[1] = kIpoptInfinity;
    g_l[0] = g_u[0] = 3.0;
    return true;
  }
  bool get_starting_point(Index, bool, Number* x, bool init_z, Number*, Number*, Index,
                          bool init_lambda, Number*) override {
    if (init_z || init_lambda) return false;  // as Nlp
    x[0] = x[1] = 0.0;
    return true;
  }
  bool eval_f(Index, const Number* x, bool, Number& f) override {
    f = 0.5 * ((x[0] - 1) * (x[0] - 1) + (x[1] - 2) * (x[1] - 2));
    return true;
  }
  bool eval_grad_f(Index, const Number* x, bool, Number* g) override {
    g[0] = x[0] - 1, g[1] = x[1] - 2;
    return true;
  }
  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    g[0] = x[0] + x[1];
    return true;
  }
  bool eval_jac_g(Index, const Number*, bool, Index, Index, Index* rows, Index* cols,
                  Number* values) override {
    if (values == nullptr) {
      rows[0] = rows[1] = 0, cols[0] = 0, cols[1] = 1;
    } else {
      values[0] = values[1] = 1.0;
    }
    return true;
  }
  bool eval_h(Index, const Number*, bool, Number obj_factor, Index, const Number*, bool, Index,
              Index* rows, Index* cols, Number* values) override {
    if (values == nullptr) {
      rows[0] = cols[0] = 0, rows[1] = cols[1] = 1;
    } else {
      values[0] = values[1] = obj_factor;
    }
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn, Index, const Number*, const Number*, const Number*,
                         Index, const Number*, const Number*, Number, const Ipopt::IpoptData*,
                         Ipopt::IpoptCalculatedQuantities*) override {}
};

// kinbench's settings, on top of Ipopt's defaults (docs/backend-options.md).
BackendOptions base_options(const SolveOptions& options, bool limited_memory, bool blocks = false) {
  BackendOptions o = {
      {"sb", "yes"},  // no banner on stdout
      {"print_level", "0"},
      {"mumps_mem_percent", std::to_string(kIpoptMumpsMemPercent)},
      {"tol", shortest_text(options.gradient_tolerance)},
      {"constr_viol_tol", shortest_text(options.constraint_tolerance)},
      {"max_iter", std::to_string(options.max_iterations)},
      {"max_cpu_time", shortest_text(options.time_limit_s)},
  };
  if (limited_memory) o.emplace("hessian_approximation", "limited-memory");
  // A formulation with residual blocks: MUMPS orders its KKT matrix by AMD. Its automatic
  // choice (7, Ipopt's default) failed on rigid_correction's arrow-shaped systems, every point
  // coupled to the motion or the anchors: Error_In_Step_Computation at iteration 0 on
  // `reduced` with 10⁵ markers, Restoration_Failed after one on `constrained` with 2·10⁴
  // (METIS, 5, ran past 80 s there); AMD solved both in the iterations of the smaller sizes
  // (5 in 19.8 s; 4 in 19.9 s; AMF, 2, alike). Issue 16.
  if (blocks) o.emplace("mumps_pivot_order", "0");
  return o;
}

// What a solve runs with: kinbench's settings, the native options over them, and kinbench's
// bounds held whatever they say (docs/backend-options.md, "Bounds"): max_iter and max_cpu_time
// (with any prefix: "resto.max_iter" is the restoration phase's) at most the iteration cap and
// the time limit; the limited-memory history at history_cap for `n` parameters (0: unknown).
BackendOptions run_options(const SolveOptions& options, bool limited_memory, bool blocks = false,
                           int n = 0) {
  BackendOptions all = base_options(options, limited_memory, blocks);
  for (const auto& [key, value] : options.backend_options) all[key] = value;
  for (auto& [key, value] : all) {
    const std::string tag = option_tag(key);
    double v = 0.0;
    if (!parse_real(value, &v)) continue;
    if (tag == "max_iter" && v > options.max_iterations) {
      value = std::to_string(options.max_iterations);
    } else if (tag == "max_cpu_time" && v > options.time_limit_s) {
      value = shortest_text(options.time_limit_s);
    } else if (tag == "limited_memory_max_history" && n > 0 && v > history_cap(6, n)) {
      value = std::to_string(history_cap(6, n));
    }
  }
  return all;
}

// Checks `value` of the option `key` against Ipopt's own registry (its type, range and list
// of values) and rewrites it in canonical text; empty or why not.
std::string check_ipopt_option(Ipopt::IpoptApplication& app, const std::string& key,
                               std::string* value, Ipopt::RegisteredOptionType* type) {
  if (auto why = check_option_text(key, *value); !why.empty()) return why;
  // Ipopt's registry answers for "<anything>.<name>", but Ipopt 3.11 reads one prefix only.
  if (key.find('.') != std::string::npos && key.rfind("resto.", 0) != 0) {
    return "unknown Ipopt option '" + key +
           "' (Ipopt reads one prefix, 'resto.', its restoration "
           "phase's)";
  }
  const Ipopt::SmartPtr<const Ipopt::RegisteredOption> option = app.RegOptions()->GetOption(key);
  if (Ipopt::IsNull(option)) return "unknown Ipopt option '" + key + "'";
  const std::string at = "Ipopt option '" + key + "' = '" + *value + "' ";
  *type = option->Type();
  switch (option->Type()) {
    case Ipopt::OT_Number: {
      double v = 0.0;
      if (!parse_real(*value, &v)) return at + "is not a finite number";
      if (!option->IsValidNumberSetting(v)) return at + "is outside its range";
      *value = shortest_text(v);
      return {};
    }
    case Ipopt::OT_Integer: {
      int v = 0;
      if (!parse_integer(*value, &v)) return at + "is not an integer";
      if (!option->IsValidIntegerSetting(v)) return at + "is outside its range";
      *value = std::to_string(v);
      return {};
    }
    case Ipopt::OT_String:
      if (!option->IsValidStringSetting(*value)) return at + "is not one of its values";
      *value = option->MapStringSetting(*value);
      return {};
    default:
      return at + "has a type kinbench cannot set";
  }
}

// Clears the application's options and sets `all`; empty or why an option was refused.
std::string set_options(Ipopt::IpoptApplication& app, BackendOptions all) {
  auto list = app.Options();
  list->clear();
  for (auto& [key, value] : all) {
    Ipopt::RegisteredOptionType type = Ipopt::OT_Unknown;
    if (auto why = check_ipopt_option(app, key, &value, &type); !why.empty()) return why;
    bool set = false;
    if (type == Ipopt::OT_Number) {
      set = list->SetNumericValue(key, std::strtod(value.c_str(), nullptr));
    } else if (type == Ipopt::OT_Integer) {
      set = list->SetIntegerValue(key, static_cast<Index>(std::strtol(value.c_str(), nullptr, 10)));
    } else {
      set = list->SetStringValue(key, value);
    }
    if (!set) return "Ipopt refused option '" + key + "' = '" + value + "'";
  }
  return {};
}

// Ipopt's message as one bounded line: the exception's own words where it gives them.
std::string one_line_message(std::string text) {
  const std::string marker = "Exception message: ";
  if (const size_t at = text.find(marker); at != std::string::npos) {
    text = text.substr(at + marker.size());
  }
  std::string out;
  for (char c : text) {
    const bool space = std::isspace(static_cast<unsigned char>(c)) != 0;
    if (space && (out.empty() || out.back() == ' ')) continue;
    out += space ? ' ' : c;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  if (out.size() > 300) out = out.substr(0, 297) + "...";
  return out;
}

// Runs `all` (checked options) on a throwaway application and TrialNlp: what the registry
// cannot tell, whether this Ipopt build can run them (a linear solver it was not built with,
// `linear_solver=ma57` on Debian's, which fails every solve with Invalid_Option). Empty, or why
// not in Ipopt's own words.
std::string try_options(BackendOptions all) {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  app->Options()->SetIntegerValue("print_level", 0);
  if (app->Initialize(std::string()) != Ipopt::Solve_Succeeded) return "Ipopt failed to initialise";
  auto* journal = new MessageJournal();
  const Ipopt::SmartPtr<Ipopt::Journal> owned = journal;
  app->Jnlst()->AddJournal(owned);
  // A trial, not a solve: a few iterations and a second at most (the problem takes one).
  all["max_iter"] = "50";
  all["max_cpu_time"] = "1";
  if (auto why = set_options(*app, std::move(all)); !why.empty()) return why;
  const Ipopt::SmartPtr<Ipopt::TNLP> nlp = new TrialNlp();
  const Ipopt::ApplicationReturnStatus code = app->OptimizeTNLP(nlp);
  for (const auto& entry : kStatusMap) {
    if (entry.code == code && entry.status == Status::kError) {
      const std::string message = one_line_message(journal->text());
      return "Ipopt cannot run these options (" + std::string(entry.name) +
             (message.empty() ? "" : ": " + message) + ")";
    }
  }
  return {};
}

// try_options in a child process, its stdout and stderr captured: some of Ipopt's loaders end
// the process instead of returning (linear_solver=ma97 without libhsl.so prints "Error loading
// HSL dynamic library ... Abort..." and exits with code 1; before the trial, every row of such a
// suite was "the worker exited with code 1", and kinbench solve itself exited 1). A trial that
// does not end within 10 s is killed and refused.
std::string try_options_isolated(BackendOptions all) {
  int result[2], output[2];
  if (pipe2(result, O_CLOEXEC) != 0)
    return std::string("cannot try the options: pipe: ") + std::strerror(errno);
  if (pipe2(output, O_CLOEXEC) != 0) {
    ::close(result[0]), ::close(result[1]);
    return std::string("cannot try the options: pipe: ") + std::strerror(errno);
  }
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    ::dup2(output[1], STDOUT_FILENO);
    ::dup2(output[1], STDERR_FILENO);
    const std::string why = try_options(std::move(all));
    const std::string text = why.empty() ? "+" : "-" + why;
    for (size_t done = 0; done < text.size();) {
      const ssize_t n = ::write(result[1], text.data() + done, text.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) _exit(4);
      done += static_cast<size_t>(n);
    }
    std::fflush(nullptr);
    _exit(0);
  }
  ::close(result[1]);
  ::close(output[1]);
  if (pid < 0) {
    ::close(result[0]), ::close(output[0]);
    return std::string("cannot try the options: fork: ") + std::strerror(errno);
  }
  // What the child printed (bounded), until it closes its end: it exits, or is killed at 10 s.
  std::string printed, answer;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  bool killed = false;
  for (pollfd fds[] = {{output[0], POLLIN, 0}, {result[0], POLLIN, 0}};
       fds[0].fd >= 0 || fds[1].fd >= 0;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      kill(pid, SIGKILL);
      killed = true;
      break;
    }
    if (::poll(fds, 2, static_cast<int>(left.count())) < 0 && errno != EINTR) break;
    for (auto& f : fds) {
      if (f.fd < 0 || !(f.revents & (POLLIN | POLLHUP | POLLERR))) continue;
      char buffer[4096];
      const ssize_t n = ::read(f.fd, buffer, sizeof buffer);
      if (n > 0) {
        std::string& into = f.fd == output[0] ? printed : answer;
        if (into.size() < 65536) into.append(buffer, static_cast<size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(f.fd);
        f.fd = -1;
      }
    }
  }
  ::close(output[0]);
  ::close(result[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!killed && WIFEXITED(status) && WEXITSTATUS(status) == 0 && !answer.empty()) {
    return answer[0] == '+' ? std::string() : answer.substr(1);
  }
  const std::string end =
      killed ? "did not end within 10 s"
      : WIFSIGNALED(status)
          ? "died of signal " + std::to_string(WTERMSIG(status))
          : "ended the process with exit code " + std::to_string(WEXITSTATUS(status));
  const std::string words = one_line_message(printed);
  return "Ipopt cannot run these options (a trial solve " + end +
         (words.empty() ? "" : ": " + words) + ")";
}

// Whether this Ipopt has the linear solver `family` (kLinearSolverFamilies; ma28 is a
// dependency detector): empty, or Ipopt's words. Tried once per process.
const std::string& family_unavailable(const std::string& family) {
  static std::map<std::string, std::string> known;
  if (const auto it = known.find(family); it != known.end()) return it->second;
  BackendOptions trial = base_options(SolveOptions{}, false);
  trial[family == "ma28" ? "dependency_detector" : "linear_solver"] = family;
  return known[family] = try_options_isolated(std::move(trial));
}

// kinbench's own rules for a native option (docs/backend-options.md, "Bounds"), after Ipopt's
// registry has read it (canonical `value`): empty, or why it is refused.
std::string kinbench_rules(const std::string& key, const std::string& value, bool limited_memory) {
  const std::string tag = option_tag(key);
  const std::string at = "Ipopt option '" + key + "' = '" + value + "' ";
  for (const auto& f : kFixedOptions) {
    if (tag == f.name && value != f.value) return at + "is refused: " + f.why;
  }
  if (limited_memory && tag == "hessian_approximation" && value != "limited-memory") {
    return at + "is not ipopt:lbfgs's: use the backend 'ipopt' for the exact Hessian";
  }
  int v = 0;
  for (const auto& c : kCappedOptions) {
    if (tag == c.name && parse_integer(value, &v) && v > inner_work_cap(c.library_default)) {
      return at + "is above " + std::to_string(inner_work_cap(c.library_default)) + ", " +
             inner_work_why(c.library_default);
    }
  }
  if (tag == "mumps_mem_percent" && parse_integer(value, &v) && v > kMaxMumpsMemPercent) {
    return at + "is above " + std::to_string(kMaxMumpsMemPercent) +
           ", Ipopt's own default: MUMPS allocates (1 + p/100) × its estimate at every "
           "factorisation";
  }
  for (const char* family : kLinearSolverFamilies) {
    const std::string prefix = std::string(family) + "_";
    if (tag.rfind(prefix, 0) == 0) {
      if (const std::string& why = family_unavailable(family); !why.empty()) {
        return "Ipopt option '" + key + "' applies to the linear solver " + family +
               ", which this Ipopt cannot use: " + why;
      }
    }
  }
  return {};
}

class IpoptSolver final : public Solver {
 public:
  explicit IpoptSolver(bool limited_memory) : limited_memory_(limited_memory) {}

  std::string unsupported_reason(const FormulationTraits&) const override { return {}; }

  std::string check_options(BackendOptions* options) const override {
    const Ipopt::SmartPtr<Ipopt::IpoptApplication> app = application(limited_memory_);
    if (Ipopt::IsNull(app)) return "Ipopt failed to initialise";
    const BackendOptions base = base_options(SolveOptions{}, limited_memory_);
    for (auto& [key, value] : *options) {
      for (const char* reserved : kOutputOptions) {
        // kinbench's own value (as meta.json records it) is accepted, any other refused.
        const auto own = base.find(key);
        if (option_tag(key) == reserved && (own == base.end() || own->second != value)) {
          return "Ipopt option '" + key + "' is kinbench's: every solve is silent on stdout";
        }
      }
      Ipopt::RegisteredOptionType type = Ipopt::OT_Unknown;
      if (auto why = check_ipopt_option(*app, key, &value, &type); !why.empty()) return why;
      if (auto why = kinbench_rules(key, value, limited_memory_); !why.empty()) return why;
    }
    if (options->empty()) return {};
    // What the registry cannot tell: whether this build runs them (linear_solver=ma57).
    SolveOptions trial;
    trial.backend_options = *options;
    return try_options_isolated(run_options(trial, limited_memory_));
  }

  // max_iter and max_cpu_time (any prefix) at most the iteration cap and the time limit.
  std::string check_limits(const BackendOptions& options,
                           const SolveOptions& limits) const override {
    std::vector<OptionBound> bounds;
    for (const auto& [key, value] : options) {
      if (option_tag(key) == "max_iter") bounds.push_back(iteration_bound(key, limits));
      if (option_tag(key) == "max_cpu_time") bounds.push_back(time_bound(key, limits));
    }
    return check_bounds("Ipopt", options, bounds);
  }

  // kinbench's settings and the native options; every other option is Ipopt's default.
  BackendOptions effective_options(const SolveOptions& options) const override {
    return run_options(options, limited_memory_);
  }

  std::optional<SizeModel> size_model(const FormulationTraits& traits) const override {
    if (traits.has_blocks && (traits.has_equalities || !limited_memory_)) {
      return SizeModel{SizeModel::Work::kSparse, limited_memory_
                                                     ? kLimitedMemorySparseSecondsPerUnit
                                                     : kSparseSecondsPerUnit};
    }
    if (limited_memory_) {
      // Without equalities the quasi-Newton step is O(n): the evaluations are the cost.
      if (!traits.has_equalities) return SizeModel{SizeModel::Work::kEvaluationOnly, 0.0};
      return SizeModel{SizeModel::Work::kKkt, kLimitedMemoryConstrainedSecondsPerUnit};
    }
    return SizeModel{SizeModel::Work::kHessianAndKkt, traits.has_equalities
                                                          ? kExactConstrainedSecondsPerUnit
                                                          : kExactSecondsPerUnit};
  }

  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    if (auto why = decline_by_size(limited_memory_ ? "ipopt:lbfgs" : "ipopt",
                                   *size_model(problem.traits()), problem, options.time_limit_s);
        !why.empty()) {
      return skipped(why);
    }
    // The Jacobian's and the Hessian's entry counts must fit Ipopt's int Index.
    if (problem.hessian_nonzeros_bound() > kMaxEntries ||
        problem.equality_jacobian_nonzeros() > kMaxEntries) {
      return skipped("Ipopt's matrices would have more entries than its int indices count (" +
                     std::to_string(problem.hessian_nonzeros_bound()) + " in the Hessian, " +
                     std::to_string(problem.equality_jacobian_nonzeros()) + " in the Jacobian): " +
                     std::to_string(problem.num_parameters()) + " parameters is too many");
    }
    SolveResult result;
    try {
      Stopwatch setup;
      auto* nlp_raw = new Nlp(problem, starting_point(problem, options), !limited_memory_);
      Ipopt::SmartPtr<Ipopt::TNLP> nlp = nlp_raw;
      const Ipopt::SmartPtr<Ipopt::IpoptApplication> app = application(limited_memory_);
      if (Ipopt::IsNull(app)) {
        result.status = Status::kError;
        result.reason = "Ipopt failed to initialise";
        result.raw_status = "Initialize";
        return result;
      }
      BackendOptions all =
          run_options(options, limited_memory_, problem.has_blocks(), problem.num_parameters());
      for (const auto& [key, value] : options.backend_options) {
        if (auto why = kinbench_rules(key, all.at(key), limited_memory_); !why.empty()) {
          return invalid_options(why);
        }
      }
      if (auto why = set_options(*app, std::move(all)); !why.empty()) return invalid_options(why);
      result.setup_time_s = setup.seconds();

      if (options.trace != nullptr) {
        nlp_raw->set_trace(options.trace);
        options.trace->begin();
      }
      Stopwatch timer;
      const Ipopt::ApplicationReturnStatus code = app->OptimizeTNLP(nlp);
      result.solve_time_s = timer.seconds();

      result.raw_status = "Ipopt status " + std::to_string(static_cast<int>(code));
      result.status = Status::kError;
      for (const auto& entry : kStatusMap) {
        if (entry.code == code) {
          result.raw_status = entry.name;
          result.status = entry.status;
        }
      }
      if (result.status != Status::kOk) result.reason = "Ipopt: " + result.raw_status;
      if (auto stats = app->Statistics(); Ipopt::IsValid(stats)) {
        result.iterations = stats->IterationCount();
      }
      result.x = nlp_raw->x_final();
      result.evaluations = nlp_raw->evaluations();
      result.jacobian_evaluations = nlp_raw->jacobian_evaluations();
      result.objective = nlp_raw->objective();
      if (nlp_raw->exception()) {
        result.x.clear();
        std::rethrow_exception(nlp_raw->exception());  // its message, below
      }
    } catch (const std::exception& e) {
      record_exception(e, &result);
    }
    return result;
  }

 private:
  bool limited_memory_;
};

}  // namespace

std::unique_ptr<Solver> make_ipopt_solver(bool limited_memory) {
  return std::make_unique<IpoptSolver>(limited_memory);
}

// Ipopt's headers' version (IpoptConfig.h). MUMPS, its linear solver, is recorded by the
// harness from the library the process loaded (bench/meta.cc): Ipopt does not expose it.
std::vector<LibraryVersion> ipopt_libraries() { return {{"ipopt", IPOPT_VERSION}}; }

}  // namespace kinbench
