// The backend conformance suite (bench/conformance.h, `kinbench check-backend`) on every
// registered backend, and on deliberately broken ones, which it must fail by name.
#include "bench/conformance.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <set>
#include <sstream>
#include <thread>

#include "bench/memory.h"
#include "solvers/registry.h"
#include "tests/testing/faulty_solvers.h"
#include "tests/testing/outcomes.h"

namespace kinbench {
namespace {

std::string failures(const std::vector<ConformanceCheck>& checks, const std::string& solver) {
  std::ostringstream out;
  print_check_summary(checks, solver, out);
  return out.str();
}

std::set<std::string> failed_names(const std::vector<ConformanceCheck>& checks) {
  std::set<std::string> names;
  for (const auto& c : checks) {
    if (c.verdict == ConformanceCheck::Verdict::kFailed) names.insert(c.name);
  }
  return names;
}

class Conformance : public ::testing::TestWithParam<std::string> {};

// Every in-tree backend (and any registered beside them) passes every check: reaches the
// reference from the probes' near-truth starts, keeps ok from its own answer, maps the
// iteration cap, the time limit, an unevaluable, a NaN and a throwing model and a wrong-size
// guess onto the shared statuses, and declines with a reason.
TEST_P(Conformance, EveryCheckPasses) {
  const auto checks = check_backend(GetParam(), {});
  EXPECT_TRUE(all_passed(checks)) << failures(checks, GetParam());
  // The checks ran: per problem at least the reference and the model checks.
  int ran = 0;
  for (const auto& c : checks) ran += c.ran;
  EXPECT_GE(ran, 10);
}

INSTANTIATE_TEST_SUITE_P(Registry, Conformance, ::testing::ValuesIn(testing::backend_names()),
                         testing::backend_test_name);

// A backend wrapping ceres with one fault each: the suite must fail it, naming the checks.
class Broken final : public Solver {
 public:
  enum class Fault {
    kOkAtTheCap,         // reports ok when it stopped at the iteration cap
    kFailsAtTheOptimum,  // "no progress on the first iteration" from an optimal start: failed
    kIgnoresTimeLimit,   // the time limit never reaches the library
    kNoReason,           // every non-ok status without a reason
    kTraceGoesBack,      // restarts its trace's clock mid-solve: time_s goes back
    kRecordsNoTrace,     // ignores SolveOptions::trace (an external backend may)
  };
  explicit Broken(Fault fault) : fault_(fault), inner_(find_solver("ceres")->make()) {}
  std::string unsupported_reason(const FormulationTraits& traits) const override {
    return inner_->unsupported_reason(traits);
  }
  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    SolveOptions o = options;
    if (fault_ == Fault::kIgnoresTimeLimit) o.time_limit_s = 60.0;
    if (fault_ == Fault::kTraceGoesBack || fault_ == Fault::kRecordsNoTrace) o.trace = nullptr;
    SolveResult r = inner_->solve(problem, o);
    if (fault_ == Fault::kTraceGoesBack && options.trace != nullptr && !r.x.empty()) {
      // Its start and its answer, then begin() again before recording the answer once more.
      Trace& trace = *options.trace;
      const std::vector<double> x0 = starting_point(problem, options);
      trace.begin();
      trace.record({.iteration = 0, .evaluations = 1}, x0.data(), x0.size());
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      trace.record({.iteration = 1, .evaluations = 2}, r.x.data(), r.x.size());
      trace.begin();
      trace.record({.iteration = 1, .evaluations = 2}, r.x.data(), r.x.size());
    }
    switch (fault_) {
      case Fault::kOkAtTheCap:
        if (r.status == Status::kMaxIterations) r.status = Status::kOk;
        break;
      case Fault::kFailsAtTheOptimum:
        if (r.iterations <= 1 && r.status == Status::kOk) {
          const std::vector<double> x0 = starting_point(problem, options);
          if (problem.cost(x0.data()) <= 1e-20) r.status = Status::kFailed;
        }
        break;
      case Fault::kIgnoresTimeLimit:
        break;
      case Fault::kNoReason:
        r.reason.clear();
        break;
      case Fault::kTraceGoesBack:
      case Fault::kRecordsNoTrace:
        break;
    }
    return r;
  }

 private:
  Fault fault_;
  std::unique_ptr<Solver> inner_;
};

void register_broken() {
  if (find_solver("broken:ok-at-cap") != nullptr) return;
  using F = Broken::Fault;
  const std::pair<const char*, F> faults[] = {{"broken:ok-at-cap", F::kOkAtTheCap},
                                              {"broken:fails-at-optimum", F::kFailsAtTheOptimum},
                                              {"broken:ignores-time-limit", F::kIgnoresTimeLimit},
                                              {"broken:no-reason", F::kNoReason},
                                              {"broken:trace-goes-back", F::kTraceGoesBack},
                                              {"broken:records-no-trace", F::kRecordsNoTrace}};
  for (const auto& [name, fault] : faults) {
    register_solver({name, "test only: ceres with a fault",
                     [fault = fault] { return std::make_unique<Broken>(fault); }});
  }
}

TEST(ConformanceOfBrokenBackends, OkAtTheIterationCapFailsTheCapChecks) {
  register_broken();
  const auto checks = check_backend("broken:ok-at-cap", {});
  EXPECT_FALSE(all_passed(checks));
  const auto failed = failed_names(checks);
  EXPECT_TRUE(failed.count("iteration-cap")) << failures(checks, "broken:ok-at-cap");
  EXPECT_TRUE(failed.count("model:rosenbrock-iteration-cap"));
  // The verdict saw through the claim: the capped answer is not the reference.
  for (const auto& c : checks) {
    if (c.name == "iteration-cap" && c.verdict == ConformanceCheck::Verdict::kFailed) {
      EXPECT_NE(c.status, Status::kOk);
    }
  }
}

TEST(ConformanceOfBrokenBackends, FailingFromAnOptimalStartFailsOptimalStart) {
  register_broken();
  // The probes of circle_fit and stewart_fk are noise-free: their optimum is a zero residual.
  const auto checks = check_backend("broken:fails-at-optimum", {});
  EXPECT_TRUE(failed_names(checks).count("optimal-start"))
      << failures(checks, "broken:fails-at-optimum");
}

TEST(ConformanceOfBrokenBackends, IgnoringTheTimeLimitFailsTheTimeLimitChecks) {
  register_broken();
  const auto checks = check_backend("broken:ignores-time-limit", {});
  const auto failed = failed_names(checks);
  EXPECT_TRUE(failed.count("model:rosenbrock-time-limit"))
      << failures(checks, "broken:ignores-time-limit");
  EXPECT_FALSE(failed.count("iteration-cap"));
  // On the probes it then reaches the reference: kinbench checked, so those say n/a.
  for (const auto& c : checks) {
    if (c.name == "time-limit") {
      EXPECT_EQ(c.verdict, ConformanceCheck::Verdict::kNotApplicable) << c.problem;
      EXPECT_EQ(c.status, Status::kOk);
    }
  }
}

TEST(ConformanceOfBrokenBackends, StatusesWithoutReasonsFail) {
  register_broken();
  ConformanceOptions options;
  options.problem = "rigid_correction";
  const auto checks = check_backend("broken:no-reason", options);
  const auto failed = failed_names(checks);
  EXPECT_TRUE(failed.count("model:unevaluable")) << failures(checks, "broken:no-reason");
  EXPECT_TRUE(failed.count("model:non-finite"));
  EXPECT_TRUE(failed.count("model:throws"));
  // Only rigid_correction's checks (and the model checks) ran.
  for (const auto& c : checks) {
    EXPECT_TRUE(c.problem.empty() || c.problem == "rigid_correction") << c.problem;
  }
}

// A trace whose time goes back (its clock restarted mid-solve) fails the trace check, and only
// that one; a backend that records nothing passes it with a note.
TEST(ConformanceOfBrokenBackends, ATraceThatGoesBackInTimeFailsTheTraceCheck) {
  register_broken();
  ConformanceOptions options;
  options.problem = "rigid_correction";
  const auto checks = check_backend("broken:trace-goes-back", options);
  EXPECT_EQ(failed_names(checks), std::set<std::string>{"trace"})
      << failures(checks, "broken:trace-goes-back");
  int traced = 0;
  for (const auto& c : checks) {
    if (c.name != "trace") continue;
    ++traced;
    EXPECT_NE(c.why.find("time_s goes back"), std::string::npos) << c.why;
  }
  EXPECT_GT(traced, 0);
}

TEST(ConformanceOfBrokenBackends, ABackendThatRecordsNoTracePassesWithANote) {
  register_broken();
  ConformanceOptions options;
  options.problem = "rigid_correction";
  const auto checks = check_backend("broken:records-no-trace", options);
  EXPECT_TRUE(all_passed(checks)) << failures(checks, "broken:records-no-trace");
  int traced = 0;
  for (const auto& c : checks) {
    if (c.name != "trace") continue;
    ++traced;
    EXPECT_EQ(c.verdict, ConformanceCheck::Verdict::kPassed);
    EXPECT_EQ(c.why, "records no trace");
  }
  EXPECT_GT(traced, 0);
}

// The in-tree backends record a trace the check accepts (no "records no trace" note).
TEST(ConformanceOfTraces, EveryInTreeBackendRecordsOne) {
  ConformanceOptions options;
  options.problem = "rigid_correction";
  for (const std::string name : {"ceres", "ipopt", "nlopt", "tiny", "gsl"}) {
    const auto checks = check_backend(name, options);
    int traced = 0;
    for (const auto& c : checks) {
      if (c.name != "trace" || !c.ran) continue;
      ++traced;
      EXPECT_EQ(c.verdict, ConformanceCheck::Verdict::kPassed) << name << ": " << c.why;
      EXPECT_EQ(c.why, "") << name << " / " << c.formulation;
    }
    EXPECT_GT(traced, 0) << name;
  }
}

TEST(ConformanceOfBrokenBackends, UnknownNamesAreRefused) {
  EXPECT_THROW(check_backend("no-such-backend", {}), std::invalid_argument);
  ConformanceOptions options;
  options.problem = "no-such-problem";
  EXPECT_THROW(check_backend("ceres", options), std::invalid_argument);
}

// check_backend_isolated (what `kinbench check-backend` runs): the same checks in a child
// process, so that a backend that kills its process or never returns is a failed check.
TEST(ConformanceIsolated, GivesTheSameChecksAsInProcess) {
  ConformanceOptions options;
  options.problem = "rigid_correction";
  const auto here = check_backend("ceres", options);
  std::vector<std::string> streamed;
  options.on_check = [&](const ConformanceCheck& c) { streamed.push_back(c.name); };
  const auto there = check_backend_isolated("ceres", options);
  ASSERT_EQ(here.size(), there.size());
  for (size_t i = 0; i < here.size(); ++i) {
    EXPECT_EQ(here[i].name, there[i].name);
    EXPECT_EQ(here[i].formulation, there[i].formulation);
    EXPECT_EQ(here[i].verdict, there[i].verdict) << here[i].name;
    EXPECT_EQ(here[i].status, there[i].status) << here[i].name;
    EXPECT_EQ(here[i].ran, there[i].ran) << here[i].name;
    EXPECT_EQ(here[i].raw_status.empty(), there[i].raw_status.empty()) << here[i].name;
  }
  EXPECT_EQ(streamed.size(), there.size());
}

TEST(ConformanceIsolated, ABackendThatCrashesFailsTheCheckItWasIn) {
  testing::register_faulty_solvers();
  ConformanceOptions options;
  options.problem = "rigid_correction";
  options.time_limit_s = 2.0;
  const auto checks = check_backend_isolated("test:crash", options, 2.0);
  ASSERT_FALSE(checks.empty());
  const ConformanceCheck& last = checks.back();
  EXPECT_EQ(last.verdict, ConformanceCheck::Verdict::kFailed);
  EXPECT_EQ(last.status, Status::kCrash) << last.why;
  EXPECT_EQ(last.name, "reaches-reference");
  EXPECT_EQ(last.problem + "/" + last.formulation, "rigid_correction/reduced");
  EXPECT_NE(last.why.find("signal"), std::string::npos) << last.why;
  EXPECT_FALSE(all_passed(checks));
}

// Issue 28: check-backend's child is isolated as a run's worker is (bench/isolation.h): under
// its memory limit, with its failed allocations counted. A backend that catches a failed
// allocation and claims success fails the check it was in as "out of memory"; one that aborts
// after it is out of memory too, not a plain crash. Before: the child had no memory limit and
// no accounting; test:oom's claim of success stood.
TEST(ConformanceIsolated, ACheckThatRunsOutOfMemorySaysSo) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator aborts where malloc would return null (and "
                  "kinbench counts no failed allocation under it): tested in the release build";
#endif
  testing::register_faulty_solvers();
  ConformanceOptions options;
  options.problem = "rigid_correction";
  options.time_limit_s = 2.0;
  const IsolationLimits limits{300e6, ""};  // test:oom asks for 1 TiB
  for (const char* solver : {"test:oom", "test:oom-abort"}) {
    SCOPED_TRACE(solver);
    const auto checks = check_backend_isolated(solver, options, 2.0, limits);
    ASSERT_FALSE(checks.empty());
    const auto oom = std::find_if(checks.begin(), checks.end(), [](const ConformanceCheck& c) {
      return c.why.find("out of memory (limit 286 MiB beyond the worker's start): ") !=
             std::string::npos;
    });
    ASSERT_NE(oom, checks.end()) << checks.back().name << ": " << checks.back().why;
    EXPECT_EQ(oom->verdict, ConformanceCheck::Verdict::kFailed);
    EXPECT_EQ(oom->status, Status::kError);
    EXPECT_FALSE(all_passed(checks));
  }
}

// A limit the child cannot have (less than the least a worker needs) runs no check.
TEST(ConformanceIsolated, AChildThatCannotHaveItsMemoryLimitRunsNoCheck) {
  ConformanceOptions options;
  options.problem = "rigid_correction";
  struct rlimit old {};
  ASSERT_EQ(getrlimit(RLIMIT_AS, &old), 0);
  const auto checks = [&] {
    // The child inherits a soft limit just above what it maps: kinbench's 256 MiB cannot fit.
    struct rlimit tight = old;
    tight.rlim_cur = static_cast<rlim_t>(address_space_bytes() + 64.0 * 1024 * 1024);
    EXPECT_EQ(setrlimit(RLIMIT_AS, &tight), 0);
    auto out = check_backend_isolated("ceres", options, 2.0, {kMinWorkerMemoryBytes, ""});
    EXPECT_EQ(setrlimit(RLIMIT_AS, &old), 0);
    return out;
  }();
  ASSERT_EQ(checks.size(), 1u);
  EXPECT_EQ(checks[0].name, "conformance");
  EXPECT_EQ(checks[0].verdict, ConformanceCheck::Verdict::kFailed);
  EXPECT_NE(checks[0].why.find("cannot have its memory limit"), std::string::npos) << checks[0].why;
}

TEST(ConformanceIsolated, ABackendThatNeverReturnsIsKilledAfterItsLimit) {
  testing::register_faulty_solvers();
  ConformanceOptions options;
  options.problem = "rigid_correction";
  options.time_limit_s = 0.5;
  const auto checks = check_backend_isolated("test:hang", options, 1.0);
  ASSERT_FALSE(checks.empty());
  const ConformanceCheck& last = checks.back();
  EXPECT_EQ(last.verdict, ConformanceCheck::Verdict::kFailed);
  EXPECT_EQ(last.status, Status::kTimeout) << last.why;
  EXPECT_EQ(last.name, "reaches-reference");
  EXPECT_NE(last.why.find("killed"), std::string::npos) << last.why;
}

}  // namespace
}  // namespace kinbench
