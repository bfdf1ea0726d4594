// docs/adding-a-problem.md's worked example, sphere_fit, built from the doc itself:
// tests/docs_examples.cmake extracts the doc's ```cpp file=...``` blocks into the build tree and
// compiles them into this test only (kinbench's registry does not have the problem; this test
// registers it at startup, as a project outside the tree would). Every check's reference is
// built here: a known sphere, points on it, with and without noise.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "bench/solve.h"
#include "problems/registry.h"
#include "problems/sphere_fit/model.h"
#include "tests/testing/derivative_check.h"
#include "tests/testing/outcomes.h"

namespace kinbench {

ProblemEntry sphere_fit_entry();  // problems/sphere_fit/problem.cc, as the doc gives it

namespace {

const bool kRegistered = [] {
  register_problem(sphere_fit_entry());
  return true;
}();

const ProblemEntry& entry() {
  EXPECT_TRUE(kRegistered);
  return *find_problem("sphere_fit");
}

using testing::metric;

const Eigen::Vector3d kCenter(1.5, -2.0, 0.75);
constexpr double kRadius = 2.5;

// n points of the sphere (kCenter, kRadius) on a Fibonacci lattice, each then moved by
// `noise` times a fixed pseudo-random vector of coordinates in [-1, 1].
nlohmann::json sphere_points(int n, double noise) {
  auto points = nlohmann::json::array();
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n, rho = std::sqrt(1.0 - z * z);
    const double phi = 2.399963229728653 * i;  // the golden angle
    const Eigen::Vector3d p =
        kCenter + kRadius * Eigen::Vector3d(rho * std::cos(phi), rho * std::sin(phi), z);
    const Eigen::Vector3d e(std::sin(7.0 * i + 1.0), std::cos(5.0 * i), std::sin(3.0 * i + 2.0));
    points.push_back(vector_json(p + noise * e));
  }
  return {{"problem", "sphere_fit"}, {"name", "test"}, {"points", points}};
}

std::unique_ptr<Instance> instance(const nlohmann::json& doc) { return entry().from_json(doc); }

Eigen::Vector3d center_of(const Outcome& o) {
  const auto& c = o.solution.at("center");
  return {c[0].get<double>(), c[1].get<double>(), c[2].get<double>()};
}

TEST(AddingAProblem, TheDirectMethodRecoversAnExactSphere) {
  EXPECT_EQ(entry().direct_solvers.front().name, "algebraic");
  for (int n : {4, 5, 30}) {
    SCOPED_TRACE(n);
    const auto inst = instance(sphere_points(n, 0.0));
    const Outcome o = solve(*inst, "algebraic", "", {});
    ASSERT_EQ(o.result.status, Status::kOk) << o.result.reason;
    EXPECT_EQ(o.formulation, kClosedForm);
    EXPECT_LE((center_of(o) - kCenter).norm(), 1e-12 * kRadius);
    EXPECT_LE(std::abs(o.solution.at("radius").get<double>() - kRadius), 1e-12 * kRadius);
    EXPECT_LE(metric(o, "rms_distance"), 1e-12 * kRadius);
    EXPECT_TRUE(std::isnan(metric(o, "center_error")));  // no truth in the file
    // Exact data: the reference is zero to rounding, so certified.
    EXPECT_TRUE(inst->reference().certified) << inst->reference().method;
    EXPECT_EQ(inst->reference().x.size(), 4u);
  }
  // On noisy data the algebraic fit is not the least-squares sphere: near it, not at it.
  const auto noisy = instance(sphere_points(30, 0.05));
  const Outcome o = solve(*noisy, "algebraic", "", {});
  EXPECT_EQ(o.result.status, Status::kInaccurate) << o.result.reason;
  EXPECT_GT(metric(o, "objective_gap"), 1e-6);
  EXPECT_LT(metric(o, "objective_gap"), 0.1);
  EXPECT_FALSE(noisy->reference().certified);
}

TEST(AddingAProblem, CeresAndTinyReachTheReferenceOnTheFormulation) {
  const std::string formulation = entry().formulations.front().name;
  EXPECT_EQ(formulation, "geometric");
  for (double noise : {0.0, 0.05}) {
    const auto inst = instance(sphere_points(30, noise));
    for (const char* solver : {"ceres", "tiny"}) {
      // From the formulation's start (the algebraic fit) and from the centroid with radius 1
      // (normalised units: the data's RMS size).
      for (const std::vector<double>& start : {std::vector<double>{}, {0.0, 0.0, 0.0, 1.0}}) {
        SCOPED_TRACE(std::string(solver) + " noise " + std::to_string(noise) +
                     (start.empty() ? " default start" : " from the centroid"));
        SolveOptions options;
        options.initial_guess = start;
        const Outcome o = solve(*inst, solver, formulation, options);
        if (noise == 0.0 && !start.empty() && std::string(solver) == "tiny") {
          // TinySolver stops once ½‖r‖² < ε (its cost_threshold, which SolveOptions does not
          // set): on a zero-residual instance that is residuals of ~1e-8 of the data's size,
          // above the verdict's floor. From the exact start it never iterates; from afar it
          // stops there, in the reference's basin: inaccurate, and the verdict says why.
          EXPECT_EQ(o.result.raw_status, "COST_TOO_SMALL");
          if (o.result.status == Status::kInaccurate) {
            EXPECT_NE(o.result.reason.find("a local polish from the answer reaches the reference"),
                      std::string::npos)
                << o.result.reason;
            continue;
          }
        }
        ASSERT_EQ(o.result.status, Status::kOk) << o.result.reason << " / " << o.result.raw_status;
        EXPECT_LE(metric(o, "objective_gap"), 1e-6);
        EXPECT_NEAR(o.objective, inst->reference().objective,
                    1e-6 * std::max(inst->reference().objective, 1e-12));
        if (noise == 0.0) {
          EXPECT_LE((center_of(o) - kCenter).norm(), 1e-9 * kRadius);
        } else {  // the least-squares sphere of noisy points: near the one they came from
          EXPECT_LE((center_of(o) - kCenter).norm(), 0.05);
        }
      }
    }
  }
}

TEST(AddingAProblem, TheGeneratorIsSeededAndTheProbePasses) {
  const ProblemEntry& e = entry();
  const nlohmann::json a = generate_instance(e, {{"seed", 7}, {"noise", 0.01}});
  EXPECT_EQ(a, generate_instance(e, {{"seed", 7}, {"noise", 0.01}}));
  EXPECT_NE(a, generate_instance(e, {{"seed", 8}, {"noise", 0.01}}));
  EXPECT_EQ(a.at("points").size(), 20u);                              // the default
  EXPECT_THROW(generate_instance(e, {{"noise", 11.0}}), InputError);  // above 10·radius
  EXPECT_THROW(generate_instance(e, {{"points", 3}}), InputError);
  // The generated truth is a metric's reference: the closed form recovers it on exact data.
  const auto exact = instance(generate_instance(e, {{"seed", 7}, {"radius", 1e3}}));
  EXPECT_LE(metric(solve(*exact, "algebraic", "", {}), "radius_error"), 1e-9);

  // The conformance probe, as the conformance suite (bench/conformance.h, reaches-reference) runs it on a
  // registered problem: every backend reaches ok on some formulation, the metric below the
  // tolerance; anything else says why.
  ASSERT_FALSE(e.probe.error_metric.empty());
  const auto probe = instance(generate_instance(e, e.probe.params));
  const std::string init = e.near_truth_init.empty() ? "default" : e.near_truth_init;
  for (const std::string& backend : testing::backend_names()) {
    int ok = 0;
    for (const auto& f : e.formulations) {
      SCOPED_TRACE(backend + " on " + f.name);
      SolveOptions options;
      options.initial_guess = probe->initial_guess(f.name, init);
      const Outcome o = solve(*probe, backend, f.name, options);
      if (o.result.status == Status::kOk) {
        ++ok;
        EXPECT_LT(metric(o, e.probe.error_metric), e.probe.tolerance);
      } else {
        EXPECT_FALSE(o.result.reason.empty());
      }
    }
    EXPECT_GT(ok, 0) << backend << " solves no formulation of sphere_fit";
  }
}

TEST(AddingAProblem, BadInputIsAnInputError) {
  auto with_points = [](nlohmann::json points) {
    nlohmann::json doc = sphere_points(6, 0.0);
    doc["points"] = std::move(points);
    return doc;
  };
  const nlohmann::json ok = sphere_points(6, 0.0);
  EXPECT_NO_THROW(instance(ok));
  nlohmann::json no_radius = ok, wrong_reference = ok;
  no_radius["truth"] = {{"center", {0, 0, 0}}};
  wrong_reference["reference"] = {{"objective", 1.0}, {"x", {1.5, -2.0, 0.75, 2.5}}};
  const std::vector<std::pair<std::string, nlohmann::json>> bad = {
      {"3 points", with_points({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}})},
      {"a NaN", with_points({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, std::nan("")}})},
      {"an infinity", with_points({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, INFINITY}})},
      {"coplanar", with_points({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {2, 3, 0}})},
      {"coincident", with_points({{1, 2, 3}, {1, 2, 3}, {1, 2, 3}, {1, 2, 3}})},
      {"a point of two numbers", with_points({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0}})},
      {"a text", with_points({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, "1"}})},
      {"no points", {{"problem", "sphere_fit"}}},
      {"another problem", {{"problem", "circle_fit"}, {"points", ok.at("points")}}},
      {"not an object", nlohmann::json::array()},
      {"a truth without radius", no_radius},
      {"a reference that is not the objective of its x", wrong_reference},
  };
  for (const auto& [what, doc] : bad) {
    EXPECT_THROW(instance(doc), InputError) << what;
  }
  // A file's reference that is right is taken (its x: centre and radius).
  nlohmann::json d = ok;
  d["reference"] = {{"objective", 0.0}, {"x", {1.5, -2.0, 0.75, 2.5}}, {"method", "by hand"}};
  EXPECT_LE(instance(d)->reference().objective, 1e-20);
  EXPECT_THROW(instance(ok)->formulation("no_such"), InputError);
}

TEST(AddingAProblem, TheJetJacobianMatchesCentralDifferences) {
  const auto inst = instance(sphere_points(12, 0.05));
  for (const auto& f : entry().formulations) {
    const auto p = inst->formulation(f.name);
    ASSERT_EQ(p->num_parameters(), 4);
    const std::vector<double> x0 = p->initial_guess();
    for (const std::vector<double>& x : {x0, {0.3, -0.2, 0.1, 0.8}, {2.0, 1.0, -1.0, 0.5}}) {
      EXPECT_TRUE(testing::derivatives_match(*p, x, {}, 0.7)) << f.name;
      EXPECT_TRUE(testing::ceres_cost_matches(*p, x)) << f.name;
    }
  }
  // The model on its own, as make_problem sees it: at a point at the centre the residual
  // keeps finite derivatives (without the 1e-24 they would be NaN).
  const sphere::Geometric model{{{0.0, 0.0, 0.0}, {1.0, 0.0, 0.0}}, {}};
  const auto p = make_problem("geometric", model);
  std::vector<double> r(2), jac(8);
  const double at_centre[] = {0.0, 0.0, 0.0, 1.0};
  ASSERT_TRUE(p->evaluate(at_centre, r.data(), jac.data()));
  for (double v : jac) EXPECT_TRUE(std::isfinite(v));
}

// What tests/backends_test.cc's registry-driven tests check of every registered problem
// (Metrics.*, DirectSolvers.*), here on this one (that test binary does not have it).
TEST(AddingAProblem, EveryMetricIsDeclaredAndEveryDirectSolverRunsDirect) {
  const ProblemEntry& e = entry();
  std::set<std::string> declared(e.metrics.begin(), e.metrics.end());
  EXPECT_EQ(declared.size(), e.metrics.size());
  for (const auto& name : verdict_metric_names()) EXPECT_TRUE(declared.insert(name).second);
  const auto inst = instance(generate_instance(e, {{"seed", 5}, {"noise", 0.01}}));
  std::set<std::string> reported;
  auto check = [&](const Outcome& o) {
    for (const auto& [name, value] : o.metrics) {
      EXPECT_TRUE(declared.count(name)) << "undeclared metric " << name;
      reported.insert(name);
    }
  };
  for (const auto& d : e.direct_solvers) {
    const Outcome o = solve(*inst, d.name, "", {});
    EXPECT_EQ(o.formulation, kClosedForm);
    check(o);
  }
  for (const auto& f : e.formulations) {
    for (const char* backend : {"ceres", "ipopt"}) check(solve(*inst, backend, f.name, {}));
  }
  EXPECT_EQ(reported, declared);
  const Outcome other = solve(*inst, "paper:undeclared", e.formulations.front().name, {});
  EXPECT_EQ(other.result.status, Status::kError);
}

}  // namespace
}  // namespace kinbench
