// Every registered backend on every rigid_correction formulation reaches the exact optimum
// (kabsch's F0) or says why it cannot, and facts of each library's terminations. The
// conformance suite every backend passes on every problem is tests/conformance_test.cc.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>

#include "bench/solve.h"
#include "core/verdict.h"
#include "problems/registry.h"
#include "problems/rigid_correction/instances.h"
#include "solvers/registry.h"
#include "tests/testing/outcomes.h"

namespace kinbench {
namespace {

// Relative F0 accuracy required of every backend (issue #2), against the closed-form optimum.
constexpr double kF0RelativeTolerance = 1e-8;
// Rigidity of the answer, relative to the body's size (issue #2).
constexpr double kRigidityTolerance = 1e-9;

using testing::metric;

struct Case {
  std::string label;
  nlohmann::json doc;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  for (const char* name : {"choo1983_case1", "choo1983_case2"}) {
    std::ifstream in(std::string(KINBENCH_SOURCE_DIR) + "/problems/rigid_correction/instances/" +
                     name + ".json");
    out.push_back({name, nlohmann::json::parse(in)});
  }
  const int sizes[] = {3, 4, 6, 10, 20};
  for (int k = 0; k < 5; ++k) {
    const rigid::GeneratorParams params{.num_points = sizes[k],
                                        .size = 1.0,
                                        .rotation_deg = 25.0 + 35.0 * k,
                                        .translation = 2.0,
                                        .noise = 0.01,
                                        .seed = static_cast<std::uint64_t>(1000 + k)};
    out.push_back({"random_n" + std::to_string(sizes[k]), rigid::to_json(rigid::generate(params))});
  }
  return out;
}

class EveryBackend : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryBackend, ReachesTheExactOptimumOrSkipsWithAReason) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  for (const auto& c : cases()) {
    const auto instance = entry.from_json(c.doc);
    const Outcome exact = solve(*instance, "kabsch", "", SolveOptions{});
    const double f0_exact = metric(exact, "f0");
    const double scale = [&] {
      const auto d = rigid::from_json(c.doc);
      return rigid::body_scale(d);
    }();
    int solved = 0;  // formulations not skipped: each must reach the optimum
    for (const auto& f : entry.formulations) {
      SCOPED_TRACE(c.label + " / " + f.name + " / " + GetParam());
      const Outcome o = solve(*instance, GetParam(), f.name, SolveOptions{});
      if (o.result.status == Status::kSkipped) {
        EXPECT_FALSE(o.result.reason.empty());
        continue;
      }
      ++solved;
      ASSERT_EQ(o.result.status, Status::kOk) << o.result.reason << " / " << o.result.raw_status;
      EXPECT_NEAR(metric(o, "f0"), f0_exact, kF0RelativeTolerance * f0_exact);
      EXPECT_LE(metric(o, "max_distance_mismatch"), kRigidityTolerance * scale);
      EXPECT_FALSE(o.result.raw_status.empty());
    }
    // A backend that skips every formulation reaches nothing: the name promises an optimum.
    EXPECT_GT(solved, 0) << c.label << ": " << GetParam() << " skipped every formulation";
  }
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryBackend, ::testing::ValuesIn(testing::backend_names()),
                         testing::backend_test_name);

// A fact of the library, recorded so it is not mistaken for ours: NLopt's L-BFGS (Luksan's
// PLIS, nlopt src/algs/luksan/plis.c) ends with SUCCESS once the largest partial derivative is
// at most 1e-8, an absolute tolerance its API does not expose. On a zero-residual body that
// leaves ½‖r‖² near (1e-8/‖J‖)², above the verdict's floor of 1e-12·scale² times the target:
// kinbench says inaccurate, gives the gap, and keeps NLopt's own SUCCESS beside it.
TEST(Backends, NloptLbfgsStopsAtItsFixedGradientTolerance) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  const auto instance =
      entry.from_json(generate_instance(entry, {{"points", 5}, {"noise", 0.0}, {"seed", 3}}));
  const Outcome o = solve(*instance, "nlopt:lbfgs", "reduced", SolveOptions{});
  EXPECT_EQ(o.result.raw_status, "SUCCESS");
  EXPECT_EQ(o.result.status, Status::kInaccurate) << o.result.reason;
  EXPECT_NE(o.result.reason.find("objective gap"), std::string::npos) << o.result.reason;
  // Small numbers in reasons keep their digits (issue #12: std::to_string printed 1e-8 as
  // 0.000000 in rigid_correction's reasons).
  EXPECT_NE(o.result.reason.find("> target 1e-06"), std::string::npos) << o.result.reason;
  EXPECT_EQ(o.result.reason.find("0.000000"), std::string::npos) << o.result.reason;
  EXPECT_LT(o.objective, 1e-16);  // close: the gradient test, not a wrong basin
  // Ceres, whose tolerances are relative, reaches the zero on the same body.
  EXPECT_EQ(solve(*instance, "ceres", "reduced", SolveOptions{}).result.status, Status::kOk);
}

// Issue #12, item 3: a dense backend that could not stop within its time limit declines by its
// size model (core/size_model.h), saying what it estimated. Before: on 1000 markers with a
// 2 s limit ipopt ran past 100 s, nlopt 55 s, ceres 18.5 s (3000 markers), inside one
// iteration each.
TEST(Backends, DenseBackendsDeclineWhatTheyCouldNotStopWithinTheirLimit) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  const auto instance =
      entry.from_json(generate_instance(entry, {{"points", 1000}, {"noise", 0.01}}));
  SolveOptions options;
  options.time_limit_s = 2.0;
  int declined = 0;
  for (const auto& s : solver_registry()) {
    for (const auto& f : entry.formulations) {
      SCOPED_TRACE(s.name + " / " + f.name);
      const auto problem = instance->formulation(f.name);
      const auto backend = s.make();
      if (!backend->unsupported_reason(problem->traits()).empty()) continue;
      const auto model = backend->size_model(problem->traits());
      if (!model || estimate_first_step_s(*model, *problem, 0.0) <= options.time_limit_s) continue;
      const auto t0 = std::chrono::steady_clock::now();
      const SolveResult r = backend->solve(*problem, options);
      const double wall =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      EXPECT_EQ(r.status, Status::kSkipped) << r.reason;
      EXPECT_NE(r.reason.find(s.name + " declines: its first"), std::string::npos) << r.reason;
      EXPECT_NE(r.reason.find("n = " + std::to_string(problem->num_parameters()) + " parameters"),
                std::string::npos)
          << r.reason;
      EXPECT_NE(r.reason.find("above the time limit of 2 s"), std::string::npos) << r.reason;
      EXPECT_LT(wall, 2.0) << "declining took longer than the limit itself";
      ++declined;
    }
  }
  // tiny, nlopt (both formulations), nlopt:cobyla: the methods dense by nature at 3006
  // parameters. Ceres and Ipopt use the formulations' residual blocks and take it (below).
  EXPECT_GE(declined, 4);
  // The same backends take the instance when the limit allows their first iteration.
  const auto small = entry.from_json(generate_instance(entry, {{"points", 30}, {"noise", 0.01}}));
  for (const char* name : {"ceres", "nlopt", "ipopt", "tiny"}) {
    EXPECT_EQ(solve(*small, name, "reduced", SolveOptions{}).result.status, Status::kOk) << name;
  }
}

// The backends that use residual blocks (core/blocks.h) solve what the dense ones decline
// (above, at 2 s): a thousand markers, both formulations, to the reference (kabsch's optimum),
// in 0.02–1.2 s each here. The limit is generous so that a sanitizer build's slowdown does not
// make a timeout of it. Before issue 16, ceres took 69 s on `reduced` and Ipopt on
// `constrained` was killed at 120 s and 2.6 GB.
TEST(Backends, SparseBackendsSolveAThousandMarkers) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  const auto instance =
      entry.from_json(generate_instance(entry, {{"points", 1000}, {"noise", 0.01}}));
  SolveOptions options;
  options.time_limit_s = 60.0;
  const std::pair<const char*, const char*> runs[] = {
      {"ceres", "reduced"}, {"ceres:dogleg", "reduced"}, {"nlopt:lbfgs", "reduced"},
      {"ipopt", "reduced"}, {"ipopt", "constrained"},    {"ipopt:lbfgs", "constrained"},
  };
  for (const auto& [solver, formulation] : runs) {
    const Outcome o = solve(*instance, solver, formulation, options);
    EXPECT_EQ(o.result.status, Status::kOk)
        << solver << " / " << formulation << ": " << o.result.reason;
  }
}

// COBYLA skips constrained formulations beyond 100 parameters (solvers/nlopt.cc) and says so.
TEST(Backends, CobylaSkipsLargeConstrainedFormulationsWithAReason) {
  const auto big = find_problem("rigid_correction")
                       ->from_json(rigid::to_json(rigid::generate({.num_points = 20})));
  const Outcome o = solve(*big, "nlopt:cobyla", "constrained", SolveOptions{});
  EXPECT_EQ(o.result.status, Status::kSkipped);
  EXPECT_NE(o.result.reason.find("54 equalities on 120 parameters"), std::string::npos)
      << o.result.reason;
  EXPECT_EQ(solve(*big, "nlopt:cobyla", "reduced", SolveOptions{}).result.status, Status::kOk);
}

TEST(Backends, ConstrainedFormulationIsSkippedByUnconstrainedBackends) {
  const auto instance = find_problem("rigid_correction")
                            ->from_json(rigid::to_json(rigid::generate({.num_points = 4})));
  for (const char* name : {"ceres", "ceres:dogleg", "nlopt:lbfgs"}) {
    const Outcome o = solve(*instance, name, "constrained", SolveOptions{});
    EXPECT_EQ(o.result.status, Status::kSkipped) << name;
    EXPECT_NE(o.result.reason.find("equality"), std::string::npos) << name;
  }
}

// The conformance checks every backend passes on every problem (the status mapping of an
// iteration cap, a time limit, an unevaluable model, a wrong-size guess; ok means right) are
// bench/conformance.h's, run on every registered backend by tests/conformance_test.cc.

// `evaluations` and `jacobian_evaluations` mean the same for every backend (core/solver.h,
// SolveResult): points where r(x) was computed, and those of them with derivatives. A
// derivative-based backend computes some Jacobians and never more of them than evaluations;
// the derivative-free one computes none.
TEST(Backends, EvaluationsCountResidualsAndJacobiansAlike) {
  const std::set<std::string> derivative_free = {"nlopt:cobyla"};
  const auto instance =
      find_problem("rigid_correction")
          ->from_json(rigid::to_json(rigid::generate({.num_points = 4, .rotation_deg = 40})));
  for (const auto& s : solver_registry()) {
    int solved = 0;
    for (const char* formulation : {"reduced", "constrained"}) {
      SCOPED_TRACE(s.name + " / " + formulation);
      const Outcome o = solve(*instance, s.name, formulation, SolveOptions{});
      if (o.result.status == Status::kSkipped) continue;
      ++solved;
      EXPECT_EQ(o.result.status, Status::kOk) << o.result.reason;
      EXPECT_GT(o.result.evaluations, 0);
      EXPECT_LE(o.result.jacobian_evaluations, o.result.evaluations);
      if (derivative_free.count(s.name)) {
        EXPECT_EQ(o.result.jacobian_evaluations, 0);
      } else {
        EXPECT_GT(o.result.jacobian_evaluations, 0);
      }
    }
    EXPECT_GT(solved, 0) << s.name;
  }
}

struct Unevaluable {
  int num_parameters() const { return 2; }
  int num_residuals() const { return 2; }
  template <class T>
  bool residuals(const T*, T*) const {
    return false;
  }
};

// A model that throws: every backend catches it itself (core/solver.h, record_exception) and
// returns `error` with the exception's message; nothing escapes Solver::solve.
struct Throwing {
  int num_parameters() const { return 2; }
  int num_residuals() const { return 3; }
  template <class T>
  bool residuals(const T*, T*) const {
    throw std::runtime_error("the model threw on purpose");
  }
};

TEST(Backends, ModelExceptionIsAnErrorResult) {
  const auto p = make_problem("throwing", Throwing{});
  for (const auto& s : solver_registry()) {
    SolveResult r;
    EXPECT_NO_THROW(r = s.make()->solve(*p, SolveOptions{})) << s.name;
    EXPECT_EQ(r.status, Status::kError) << s.name << ": " << r.reason;
    EXPECT_NE(r.reason.find("the model threw on purpose"), std::string::npos)
        << s.name << ": " << r.reason;
    EXPECT_EQ(r.raw_status, "exception") << s.name;
    EXPECT_TRUE(r.x.empty()) << s.name;
  }
}

TEST(Backends, UnknownSolverIsAnError) {
  const auto p = make_problem("unevaluable", Unevaluable{});
  EXPECT_EQ(run_backend("no-such-solver", *p, SolveOptions{}).status, Status::kError);
}

TEST(Status, NamesRoundTrip) {
  for (Status s : {Status::kOk, Status::kWrongSolution, Status::kMaxIterations, Status::kFailed,
                   Status::kError, Status::kTimeout, Status::kCrash, Status::kSkipped,
                   Status::kInvalidInput}) {
    EXPECT_EQ(status_from_string(to_string(s)), s);
  }
  EXPECT_EQ(to_string(Status::kWrongSolution), "wrong_solution");
  EXPECT_FALSE(status_from_string("fine").has_value());
}

}  // namespace
}  // namespace kinbench

namespace kinbench {
namespace {

// Issue 14: a metric's name is written where a problem reports it and again in the entry's
// `metrics` (the CSV's metric_<name> columns); a misspelt one would be a blank column. On
// every registered problem, every metric an Outcome reports is declared (by the problem, or by
// the verdict for every problem), and every declared metric is reported by some solver.
// What the entry declares of a formulation before any instance exists (FormulationInfo, read
// by `kinbench list` and by suite expansion to pick the backends that take it) is what the
// formulation built on an instance says of itself.
TEST(Formulations, DeclaredEqualitiesAreTheModelsOwn) {
  for (const ProblemEntry& entry : problem_registry()) {
    const auto instance = entry.from_json(generate_instance(entry, {{"seed", 5}}));
    for (const auto& f : entry.formulations) {
      SCOPED_TRACE(entry.name + " / " + f.name);
      EXPECT_EQ(f.has_equalities, instance->formulation(f.name)->traits().has_equalities);
    }
  }
}

TEST(Metrics, EveryReportedMetricIsDeclaredAndEveryDeclaredOneReported) {
  for (const ProblemEntry& entry : problem_registry()) {
    SCOPED_TRACE(entry.name);
    std::set<std::string> declared(entry.metrics.begin(), entry.metrics.end());
    EXPECT_EQ(declared.size(), entry.metrics.size()) << "a metric declared twice";
    for (const auto& name : verdict_metric_names()) {
      EXPECT_TRUE(declared.insert(name).second) << "'" << name << "' is the verdict's metric";
    }
    std::set<std::string> reported;
    auto check = [&](const Outcome& o, const std::string& what) {
      for (const auto& [name, value] : o.metrics) {
        EXPECT_TRUE(declared.count(name)) << what << " reports undeclared metric '" << name << "'";
        reported.insert(name);
      }
    };
    // A noisy generated instance (so that every metric against a truth is defined).
    const auto instance = entry.from_json(generate_instance(entry, {{"seed", 5}}));
    SolveOptions options;
    options.time_limit_s = 5.0;
    for (const auto& d : entry.direct_solvers) {
      check(solve(*instance, d.name, "", options), d.name);
    }
    for (const auto& f : entry.formulations) {
      for (const char* backend : {"ceres", "ipopt"}) {
        check(solve(*instance, backend, f.name, options), std::string(backend) + " on " + f.name);
      }
    }
    for (const auto& name : declared) {
      EXPECT_TRUE(reported.count(name)) << "declared metric '" << name << "' is never reported";
    }
  }
}

}  // namespace
}  // namespace kinbench

namespace kinbench {
namespace {

// Issue 14: a problem declares its direct solvers in its ProblemEntry and recognises them
// again by name in its run_direct. Until that is one table, this holds the two together: every
// declared name is run as a direct method (formulation closed_form), and a name it does not
// declare goes to the backends (none is called that: an error naming it).
TEST(DirectSolvers, EveryDeclaredNameIsRunDirectAndNoOtherIs) {
  for (const ProblemEntry& entry : problem_registry()) {
    SCOPED_TRACE(entry.name);
    const auto instance = entry.from_json(generate_instance(entry, {{"seed", 3}}));
    SolveOptions options;
    options.time_limit_s = 5.0;
    for (const auto& d : entry.direct_solvers) {
      const Outcome o = solve(*instance, d.name, "", options);
      EXPECT_EQ(o.formulation, kClosedForm) << d.name << " was not run as a direct method";
      EXPECT_EQ(o.solver, d.name);
    }
    const std::string formulation = entry.formulations.front().name;
    const Outcome other = solve(*instance, "paper:undeclared", formulation, options);
    EXPECT_EQ(other.result.status, Status::kError) << other.result.reason;
    EXPECT_NE(other.result.reason.find("paper:undeclared"), std::string::npos)
        << other.result.reason;
    EXPECT_EQ(other.formulation, formulation);
  }
}

}  // namespace
}  // namespace kinbench
