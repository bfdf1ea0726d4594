// Traces (core/trace.h): the Trace's own behaviour, and every registered backend recording its
// iterates through its library's hook (SolveOptions::trace) on a small instance of every
// problem it takes, without changing where the solve ends.
#include "core/trace.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>

#include "problems/instance.h"
#include "problems/registry.h"
#include "solvers/registry.h"
#include "tests/testing/outcomes.h"

namespace kinbench {
namespace {

TEST(Trace, RecordsEachPointWithItsCountsAndX) {
  Trace trace;
  EXPECT_FALSE(trace.started());
  EXPECT_EQ(trace.now(), 0.0);
  trace.begin();
  EXPECT_TRUE(trace.started());
  const double x0[] = {1.0, 2.0}, x1[] = {3.0, 4.0};
  trace.record({.iteration = 0, .evaluations = 1, .jacobian_evaluations = 1}, x0, 2);
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  trace.record({.iteration = 1, .evaluations = 3, .jacobian_evaluations = 2, .step_norm = 0.5}, x1,
               2);
  trace.finish();
  const auto& points = trace.points();
  ASSERT_EQ(points.size(), 2u);
  EXPECT_EQ(points[0].counts.evaluations, 1);
  EXPECT_EQ(points[1].counts.iteration, 1);
  EXPECT_EQ(points[1].counts.jacobian_evaluations, 2);
  EXPECT_EQ(points[1].counts.step_norm, 0.5);
  EXPECT_TRUE(std::isnan(points[1].counts.gradient_norm));  // none given: NaN
  EXPECT_EQ(points[1].x, std::vector<double>({3.0, 4.0}));
  EXPECT_GE(points[0].time_s, 0.0);
  // The sleep is the solver's time: it is on the clock.
  EXPECT_GE(points[1].time_s - points[0].time_s, 0.002);
  EXPECT_GE(trace.excluded_s(), 0.0);
  EXPECT_EQ(trace.calls(), 2u);
}

TEST(Trace, ARecordBeforeBeginStartsTheClock) {
  Trace trace;
  const double x = 1.0;
  trace.record({}, &x, 1);
  EXPECT_TRUE(trace.started());
  ASSERT_EQ(trace.points().size(), 1u);
  EXPECT_GE(trace.points()[0].time_s, 0.0);
  EXPECT_LT(trace.points()[0].time_s, 1e-3);
}

TEST(Trace, ExcludesItsOwnTimeFromTheClock) {
  Trace trace;
  trace.begin();
  // Large copies: the recording takes measurable time, all of it off the clock.
  const std::vector<double> x(200000, 1.0);
  for (int i = 0; i < 50; ++i) trace.record({.iteration = i}, x.data(), x.size());
  EXPECT_GT(trace.excluded_s(), 0.0);
  const auto& points = trace.points();
  for (std::size_t i = 1; i < points.size(); ++i) {
    EXPECT_GE(points[i].time_s, points[i - 1].time_s);
  }
  // Between two records nothing but recording happened: the clock barely moved.
  EXPECT_LT(points.back().time_s, trace.excluded_s());
}

TEST(Trace, ThinsBeyondTheDensePrefixAndKeepsTheLastCall) {
  Trace trace;
  trace.begin();
  const double x = 0.0;
  const int calls = 1000;
  for (int i = 0; i < calls; ++i) trace.record({.iteration = i, .evaluations = i}, &x, 1);
  const std::size_t kept = trace.points().size();
  EXPECT_GT(kept, Trace::kTraceDensePoints);
  // 64 dense, then 1.1× spacing of the call count: ln(1000 / 64) / ln 1.1 ≈ 29 more to 1000.
  EXPECT_LE(kept, Trace::kTraceDensePoints + 31);
  trace.finish();
  const auto& points = trace.points();
  EXPECT_EQ(points.back().counts.iteration, calls - 1);
  for (std::size_t i = 0; i < Trace::kTraceDensePoints; ++i) {
    EXPECT_EQ(points[i].counts.iteration, static_cast<int>(i));
  }
  for (std::size_t i = 1; i < points.size(); ++i) {
    EXPECT_GT(points[i].counts.iteration, points[i - 1].counts.iteration);
  }
  trace.finish();  // twice: nothing more
  EXPECT_EQ(trace.points().size(), points.size());
  EXPECT_EQ(trace.calls(), static_cast<std::size_t>(calls));
}

class TracedBackend : public ::testing::TestWithParam<std::string> {};

// On every problem's conformance probe, every formulation the backend takes, from the default
// start: a traced solve records at least two points, monotone in time and evaluations, each x
// of the formulation's size, and ends exactly where the untraced solve ends.
TEST_P(TracedBackend, RecordsItsIteratesAndEndsWhereTheUntracedSolveEnds) {
  const auto backend = find_solver(GetParam())->make();
  int traced = 0, several = 0;
  for (const ProblemEntry& entry : problem_registry()) {
    const auto instance = entry.from_json(generate_instance(entry, entry.probe.params));
    for (const FormulationInfo& f : entry.formulations) {
      std::unique_ptr<AnyProblem> problem;
      try {
        problem = instance->formulation(f.name);
      } catch (const FormulationUnavailable&) {
        continue;
      }
      if (!backend->unsupported_reason(problem->traits()).empty()) continue;
      SCOPED_TRACE(entry.name + " / " + f.name + " / " + GetParam());
      SolveOptions options;
      options.solution_details = false;
      const SolveResult plain = backend->solve(*problem, options);
      if (plain.status == Status::kSkipped) continue;  // declined by size: nothing to trace
      Trace trace;
      options.trace = &trace;
      const SolveResult with = backend->solve(*problem, options);
      trace.finish();
      ++traced;
      EXPECT_EQ(with.status, plain.status);
      EXPECT_EQ(with.x, plain.x);  // bit-identical
      EXPECT_EQ(with.iterations, plain.iterations);
      EXPECT_EQ(with.evaluations, plain.evaluations);
      EXPECT_EQ(with.jacobian_evaluations, plain.jacobian_evaluations);
      const auto& points = trace.points();
      // The start, then an iterate at least where the solve made two iterations (circle_fit's
      // noise-free probe starts at its optimum: Ceres and Ipopt stop at iteration 0 there).
      ASSERT_GE(points.size(), 1u) << "iterations " << plain.iterations;
      if (plain.iterations >= 2) {
        EXPECT_GE(points.size(), 2u);
      }
      several += points.size() >= 2;
      // NLopt's iteration is its evaluation count: its start is evaluation 1.
      EXPECT_LE(points.front().counts.iteration, 1);
      if (GetParam().rfind("nlopt", 0) != 0) {
        EXPECT_EQ(points.front().counts.iteration, 0);
      }
      const std::size_t n = static_cast<std::size_t>(problem->num_parameters());
      for (std::size_t i = 0; i < points.size(); ++i) {
        const TracePoint& p = points[i];
        EXPECT_GE(p.time_s, 0.0);
        ASSERT_EQ(p.x.size(), n);
        EXPECT_LE(p.counts.evaluations, with.evaluations);
        EXPECT_LE(p.counts.jacobian_evaluations, p.counts.evaluations);
        EXPECT_LE(p.counts.jacobian_evaluations, with.jacobian_evaluations);
        if (i == 0) continue;
        EXPECT_GE(p.time_s, points[i - 1].time_s);
        EXPECT_GE(p.counts.evaluations, points[i - 1].counts.evaluations);
        EXPECT_GE(p.counts.iteration, points[i - 1].counts.iteration);
      }
      // The trace clock starts beside the solve clock and leaves the recording out.
      EXPECT_LE(points.back().time_s, with.solve_time_s + 1e-6);
    }
  }
  EXPECT_GT(traced, 0);
  EXPECT_GT(several, 0);
}

// Backends recording once per accepted iterate (not per evaluation): their last point is the
// answer itself.
TEST_P(TracedBackend, AnIterateRecordingBackendEndsAtItsAnswer) {
  const std::string name = GetParam();
  if (name.rfind("nlopt", 0) == 0 || name == "tiny") {
    GTEST_SKIP() << name << " records per evaluation: its last point may be a trial point";
  }
  const ProblemEntry& entry = *find_problem("rigid_correction");
  const auto instance = entry.from_json(generate_instance(entry, entry.probe.params));
  const auto backend = find_solver(name)->make();
  int checked = 0;
  for (const FormulationInfo& f : entry.formulations) {
    std::unique_ptr<AnyProblem> problem;
    try {
      problem = instance->formulation(f.name);
    } catch (const FormulationUnavailable&) {
      continue;
    }
    if (!backend->unsupported_reason(problem->traits()).empty()) continue;
    SCOPED_TRACE(f.name);
    Trace trace;
    SolveOptions options;
    options.trace = &trace;
    const SolveResult r = backend->solve(*problem, options);
    if (r.status != Status::kOk) continue;
    trace.finish();
    ASSERT_FALSE(trace.points().empty());
    const TracePoint& last = trace.points().back();
    EXPECT_EQ(last.x, r.x);
    if (name.rfind("ceres", 0) == 0 || name.rfind("gsl", 0) == 0) {
      // Their gradient norm is ‖Jᵀr‖∞ at the point (‖∇½‖r‖²‖∞), as kinbench computes it.
      const int m = problem->num_residuals(), n = problem->num_parameters();
      std::vector<double> residuals(m), jacobian(static_cast<std::size_t>(m) * n), grad(n);
      ASSERT_TRUE(problem->evaluate(last.x.data(), residuals.data(), jacobian.data()));
      gradient_of_half_squared_norm(jacobian.data(), residuals.data(), m, n, grad.data());
      double norm = 0.0;
      for (double g : grad) norm = std::max(norm, std::abs(g));
      EXPECT_NEAR(last.counts.gradient_norm, norm, 1e-8 * norm + 1e-14);
    }
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

INSTANTIATE_TEST_SUITE_P(Registry, TracedBackend, ::testing::ValuesIn(testing::backend_names()),
                         testing::backend_test_name);

}  // namespace
}  // namespace kinbench
