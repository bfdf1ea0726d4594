// circle_fit: the paper's method and its measured flaws, the direct fit's exactness, every
// backend on both geometric formulations, the arc path, and scale invariance.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <fstream>
#include <iostream>
#include <map>

#include "bench/solve.h"
#include "core/verdict.h"
#include "problems/circle_fit/circle.h"
#include "problems/circle_fit/direct.h"
#include "problems/circle_fit/model.h"
#include "problems/circle_fit/paper.h"
#include "problems/registry.h"
#include "problems/reproduction.h"
#include "solvers/registry.h"
#include "tests/testing/derivative_check.h"
#include "tests/testing/outcomes.h"

namespace kinbench::circle {
namespace {

Data load(const std::string& name) {
  std::ifstream in(std::string(KINBENCH_SOURCE_DIR) + "/problems/circle_fit/instances/" + name +
                   ".json");
  return from_json(nlohmann::json::parse(in));
}

std::unique_ptr<Instance> instance_of(const Data& d) {
  return find_problem("circle_fit")->from_json(to_json(d));
}

using testing::metric;

Eigen::Vector3d vec(const nlohmann::json& j) {
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

// ---------------------------------------------------------------------------------------------
// The paper (Kim et al.): its two examples, and the flaws issue #3 asks to show numerically.

// Output I (Sec. 4.1): four points in general position lie on exactly one sphere, so the
// stacked system of Eq. 9 is consistent and the sphere passes through all four (the paper
// prints only a figure). Algorithm II then takes the *great* circle through start and end,
// which misses the two points between: measured RMS distance 1.309 against 0.481 for the
// direct fit and 0.4806 for the geometric fit.
// The data's size L is the RMS distance of the points from their centroid, summed here point
// by point. Before: Eigen's stableNorm of the 3×n expression gave 1.054 for these three points
// of RMS distance 0.943, and up to a third off on random clouds.
TEST(CircleData, ScaleIsTheRmsDistanceFromTheCentroid) {
  for (const int n : {3, 5, 17, 1000}) {
    Data d;
    d.points = Eigen::Matrix3Xd::Random(3, n);
    if (n == 3) d.points << 1e8 + 1, 1e8, 1e8 - 1, 1e8, 1e8 + 1, 1e8, 0, 0, 0;
    const Eigen::Vector3d c = d.points.rowwise().mean();
    double sum = 0.0;
    for (int i = 0; i < n; ++i) sum += (d.points.col(i) - c).squaredNorm();
    EXPECT_NEAR(data_scale(d), std::sqrt(sum / n), 1e-14 * std::sqrt(sum / n)) << n;
  }
}

TEST(CirclePaper, OutputIHasAnExactSphereButAGreatCircleFarFromThePointsBetween) {
  const Data d = load("kim_output1");
  const SphereFit sphere = paper_sphere(d);
  ASSERT_TRUE(sphere.ok) << sphere.reason;
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR((d.points.col(i) - sphere.center).norm(), sphere.radius, 1e-12 * sphere.radius);
  }
  const auto inst = instance_of(d);
  const Outcome paper = solve(*inst, "paper", "", {});
  const Outcome direct = solve(*inst, "direct", "", {});
  const Outcome fit = solve(*inst, "ceres", "reduced", {});
  // The great circle passes through start and end (the sphere does): feasible, but Σ dist² is
  // 7.4 times the optimum's (objective gap 6.42) and the circle far from the optimum's: a
  // descent from it reaches the optimum, but it did not stop short of it: wrong_solution.
  ASSERT_EQ(paper.result.status, Status::kWrongSolution) << paper.result.reason;
  EXPECT_EQ(paper.result.reason.rfind("far from the reference", 0), 0u) << paper.result.reason;
  EXPECT_NEAR(metric(paper, "objective_gap"), 6.422, 5e-4);
  EXPECT_EQ(fit.result.status, Status::kOk) << fit.result.reason;
  EXPECT_LT(metric(paper, "endpoint_error"), 1e-12 * data_scale(d));
  EXPECT_NEAR(metric(paper, "rms_distance"), 1.309, 5e-4);
  EXPECT_NEAR(metric(direct, "rms_distance"), 0.4809, 5e-5);
  EXPECT_NEAR(metric(fit, "rms_distance"), 0.4806, 5e-5);
  EXPECT_LT(metric(fit, "rms_distance"), metric(direct, "rms_distance"));
  // Algorithm I puts each point between on the sphere; with the sphere through them all
  // nothing moves (the noisy case is SphereMissesStartAndEnd… below).
  // It gives no circle at all, so no answer to the problem: wrong_solution, saying why.
  const Outcome projection = solve(*inst, "paper:projection", "", {});
  ASSERT_EQ(projection.result.status, Status::kWrongSolution);
  EXPECT_NE(projection.result.reason.find("no circle"), std::string::npos);
  EXPECT_LT(metric(projection, "max_distance"), 1e-12 * data_scale(d));
}

// Output II (Sec. 4.2): the four points printed intact all have x + y = 9, and so does the
// reading of the garbled fourth point (instances/kim_output2.json; any reading on that plane
// gives the same verdict): the five points are coplanar, lie on infinitely many spheres, and A
// of Eq. 10 is rank deficient. `paper` says so instead of returning an arbitrary sphere (a
// pseudoinverse would pick the minimum-norm one).
TEST(CirclePaper, OutputIIIsCoplanarAndTheSphereSystemIsSingular) {
  const Data d = load("kim_output2");
  for (int i = 0; i < d.num_points(); ++i) EXPECT_NEAR(d.points(0, i) + d.points(1, i), 9.0, 1e-12);
  const SphereFit sphere = paper_sphere(d);
  EXPECT_FALSE(sphere.ok);
  EXPECT_GT(sphere.condition, kSingularCondition);
  const Outcome o = solve(*instance_of(d), "paper", "", {});
  EXPECT_EQ(o.result.status, Status::kFailed);
  EXPECT_NE(o.result.reason.find("numerically singular"), std::string::npos);
  EXPECT_GT(metric(o, "condition"), kSingularCondition);
  // The well-posed fits still work on it: `direct` gives a circle through start and end (but
  // its objective is 5.8 times the optimum's, objective gap 4.84, far from it:
  // wrong_solution), the geometric fit the optimum.
  const Outcome direct = solve(*instance_of(d), "direct", "", {});
  EXPECT_EQ(direct.result.status, Status::kWrongSolution) << direct.result.reason;
  EXPECT_EQ(direct.result.reason.rfind("far from the reference", 0), 0u) << direct.result.reason;
  EXPECT_NEAR(metric(direct, "objective_gap"), 4.845, 5e-4);
  EXPECT_EQ(solve(*instance_of(d), "ceres", "reduced", {}).result.status, Status::kOk);
}

// Flaw 1: start and end are rows of a least-squares system, not constraints. For noisy
// non-planar points between, the fitted sphere misses them. Measured on this seed: endpoint
// error 1.6 % of the radius.
TEST(CirclePaper, SphereMissesStartAndEndWhenTheSystemIsInconsistent) {
  Data d = generate({.num_points = 9, .radius = 1.0, .sweep_deg = 120.0, .noise = 0.05, .seed = 4});
  const Outcome o = solve(*instance_of(d), "paper", "", {});
  // A circle that misses start or end is no answer to the problem: infeasible.
  ASSERT_EQ(o.result.status, Status::kWrongSolution) << o.result.reason;
  EXPECT_EQ(o.result.reason.rfind("infeasible: the circle misses start or end", 0), 0u)
      << o.result.reason;
  EXPECT_GT(metric(o, "endpoint_error"), 1e-3);
  // While the direct and geometric fits pass through them to rounding.
  EXPECT_LT(metric(solve(*instance_of(d), "direct", "", {}), "endpoint_error"), 1e-14);
  // Algorithm I on the same data: each point between moves along the sphere's normal, i.e. to
  // C + R (P − C)/|P − C|, computed here independently of Eq. 48–55.
  const PaperProjection proj = paper_projection(d);
  ASSERT_TRUE(proj.ok) << proj.reason;
  for (int k = 0; k < proj.projected.cols(); ++k) {
    const Eigen::Vector3d p = d.points.col(k + 1);
    const Eigen::Vector3d radial =
        proj.sphere.center + proj.sphere.radius * (p - proj.sphere.center).normalized();
    EXPECT_LT((proj.projected.col(k) - radial).norm(), 1e-9 * proj.sphere.radius) << "point " << k;
    EXPECT_GT((proj.projected.col(k) - p).norm(), 1e-4);  // it really moved
  }
}

// Flaw 2: any exact circle is coplanar: the condition number of A is infinite in exact
// arithmetic (rounding leaves it above 1e12), and `paper` fails instead of guessing. Nearly
// planar noisy arcs are ill-conditioned in proportion.
TEST(CirclePaper, ExactCirclesMakeTheSystemSingular) {
  for (double sweep : {10.0, 90.0, 200.0, 350.0}) {
    const Data d = generate({.num_points = 7, .radius = 3.0, .sweep_deg = sweep, .seed = 2});
    const SphereFit sphere = paper_sphere(d);
    EXPECT_FALSE(sphere.ok) << "sweep " << sweep;
    EXPECT_GT(sphere.condition, kSingularCondition) << "sweep " << sweep;
  }
  // Smaller noise, nearer to coplanar, worse conditioned (measured: about 1/σ).
  double previous = 0.0;
  for (double noise : {1e-1, 1e-2, 1e-3, 1e-4}) {
    const Data d =
        generate({.num_points = 9, .radius = 1.0, .sweep_deg = 120.0, .noise = noise, .seed = 4});
    const double condition = paper_sphere(d).condition;
    EXPECT_GT(condition, 3.0 * previous) << "noise " << noise;
    previous = condition;
  }
}

// Flaw 3 (found here): in raw coordinates the endpoint rows carry L² and the normal equations
// L³, so the same points in other units give another sphere. kinbench assembles the system in
// normalised coordinates (paper.h); the raw form is kept only to show this.
TEST(CirclePaper, RawSystemDependsOnTheUnitsNormalisedDoesNot) {
  Data d = generate({.num_points = 9, .radius = 1.0, .sweep_deg = 120.0, .noise = 0.05, .seed = 4});
  Data big = d;
  big.points *= 1000.0;  // the same points in mm instead of m
  const SphereFit raw = paper_sphere(d, Frame::kRaw), raw_big = paper_sphere(big, Frame::kRaw);
  ASSERT_TRUE(raw.ok && raw_big.ok);
  EXPECT_GT(std::abs(raw_big.radius / 1000.0 - raw.radius), 1e-3 * raw.radius);
  const SphereFit n = paper_sphere(d), n_big = paper_sphere(big);
  EXPECT_NEAR(n_big.radius / 1000.0, n.radius, 1e-12 * n.radius);
  EXPECT_LT((n_big.center / 1000.0 - n.center).norm(), 1e-12 * n.radius);
  // Through the solvers: `paper:raw` changes with the units, `paper` does not.
  const double raw_rms = metric(solve(*instance_of(d), "paper:raw", "", {}), "rms_distance");
  const double raw_rms_big = metric(solve(*instance_of(big), "paper:raw", "", {}), "rms_distance");
  EXPECT_GT(std::abs(raw_rms_big / 1000.0 - raw_rms), 1e-4 * raw_rms);
}

// An exact circle is singular, and the condition number stays in the metrics as evidence.
TEST(CirclePaper, ConditionIsReportedWhenThePaperFails) {
  const Data d = generate({.num_points = 7, .radius = 3.0, .sweep_deg = 90.0, .seed = 2});
  const Outcome o = solve(*instance_of(d), "paper", "", {});
  EXPECT_EQ(o.result.status, Status::kFailed);
  EXPECT_GT(metric(o, "condition"), kSingularCondition);
}

// ---------------------------------------------------------------------------------------------
// direct and the geometric fits.

struct ArcCase {
  double sweep_deg, radius;
};
const ArcCase kArcs[] = {{5, 1e-3},   {30, 1.0},   {120, 1e4}, {180, 0.1},
                         {270, 50.0}, {355, 1e-3}, {355, 1e4}, {90, 1.0}};

// Noise-free arcs: exact recovery (issue #3: centre and radius to 1e-9 relative, endpoints
// on the circle to 1e-12 relative).
TEST(CircleFit, DirectRecoversNoiseFreeArcsExactly) {
  std::uint64_t seed = 10;
  for (const auto& [sweep, radius] : kArcs) {
    const Data d =
        generate({.num_points = 6, .radius = radius, .sweep_deg = sweep, .seed = ++seed});
    const DirectFit fit = direct_fit(d);
    ASSERT_TRUE(fit.ok) << fit.reason;
    SCOPED_TRACE("sweep " + std::to_string(sweep) + " radius " + std::to_string(radius));
    EXPECT_LT((fit.circle.center - d.truth->center).norm(), 1e-9 * radius);
    EXPECT_NEAR(fit.circle.radius, radius, 1e-9 * radius);
    const Metrics m = circle_metrics(d, arc_for(fit.circle, d).circle);
    EXPECT_LT(m.endpoint_error, 1e-12 * radius);
    EXPECT_LT(m.normal_error_deg, 1e-6);
  }
}

class EveryBackend : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryBackend, RecoversNoiseFreeArcsExactly) {
  std::uint64_t seed = 10;
  for (const auto& [sweep, radius] : kArcs) {
    const Data d =
        generate({.num_points = 6, .radius = radius, .sweep_deg = sweep, .seed = ++seed});
    const auto inst = instance_of(d);
    for (const char* f : {"reduced", "constrained"}) {
      SCOPED_TRACE(GetParam() + " / " + f + " / sweep " + std::to_string(sweep) + " radius " +
                   std::to_string(radius));
      const Outcome o = solve(*inst, GetParam(), f, {});
      if (o.result.status == Status::kSkipped) {
        EXPECT_FALSE(o.result.reason.empty());
        continue;
      }
      ASSERT_EQ(o.result.status, Status::kOk) << o.result.reason;
      EXPECT_LT((vec(o.solution["center"]) - d.truth->center).norm(), 1e-9 * radius);
      EXPECT_NEAR(o.solution["radius"].get<double>(), radius, 1e-9 * radius);
      EXPECT_LT(metric(o, "endpoint_error"), 1e-12 * radius);
    }
  }
}

// Noisy arcs: the geometric fits minimise the distance, so RMS(geometric) <= RMS(direct); the
// paper's great circle is worse still on every case here (measured, not guaranteed: the
// method fits a sphere, not a circle).
TEST_P(EveryBackend, NoisyArcsGeometricFitBeatsDirectBeatsPaper) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const Data d = generate({.num_points = 9,
                             .radius = 2.0,
                             .sweep_deg = 60.0 + 60.0 * static_cast<double>(seed),
                             .noise = 0.02,
                             .seed = seed});
    const auto inst = instance_of(d);
    const double direct = metric(solve(*inst, "direct", "", {}), "rms_distance");
    const Outcome paper = solve(*inst, "paper", "", {});
    ASSERT_EQ(paper.result.status, Status::kWrongSolution) << paper.result.reason;  // misses E
    EXPECT_LT(direct, metric(paper, "rms_distance")) << "seed " << seed;
    // The reference optimum: Ipopt with the exact Hessian on `reduced` (checked against
    // `constrained` in ReducedAndConstrainedAgree).
    const double best = metric(solve(*inst, "ipopt", "reduced", {}), "rms_distance");
    EXPECT_LT(best, direct * (1 - 1e-6)) << "the geometric optimum must beat direct strictly";
    for (const char* f : {"reduced", "constrained"}) {
      // Started away from the direct fit (its plane tilted, its centre moved), so that a
      // backend that does not optimise cannot pass.
      const auto problem = inst->formulation(f);
      SolveOptions options;
      options.initial_guess = problem->initial_guess();
      for (size_t i = 0; i < options.initial_guess.size(); ++i) {
        options.initial_guess[i] += 0.05 * std::cos(3.0 * static_cast<double>(i) + 1.0);
      }
      const Outcome o = solve(*inst, GetParam(), f, options);
      if (o.result.status == Status::kSkipped) continue;
      // At the reference (the global minimum of the reduced objective, grid + LM), or in its
      // basin and close (COBYLA, derivative-free, may stop short).
      ASSERT_TRUE(o.result.status == Status::kOk || o.result.status == Status::kInaccurate)
          << f << ": " << o.result.reason;
      EXPECT_NEAR(metric(o, "rms_distance"), best, 1e-7 * best) << f << " seed " << seed;
      if (o.result.status == Status::kOk) {
        EXPECT_LE(metric(o, "objective_gap"), SolveOptions{}.target_gap);
      }
      // `reduced` passes through start and end by construction; `constrained` to its
      // equality tolerance (SolveOptions::constraint_tolerance on normalised squares).
      const double endpoint_bound = std::string(f) == "reduced"
                                        ? 1e-12 * 2.0
                                        : 10 * SolveOptions{}.constraint_tolerance * data_scale(d);
      EXPECT_LT(metric(o, "endpoint_error"), endpoint_bound) << f;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryBackend, ::testing::ValuesIn(testing::backend_names()),
                         testing::backend_test_name);

// Both formulations reach the same optimum on noisy data (they parametrise the same family).
TEST(CircleFit, ReducedAndConstrainedAgree) {
  const Data d =
      generate({.num_points = 9, .radius = 1.0, .sweep_deg = 120.0, .noise = 0.02, .seed = 9});
  const auto inst = instance_of(d);
  const Outcome a = solve(*inst, "ipopt", "reduced", {}),
                b = solve(*inst, "ipopt", "constrained", {});
  ASSERT_EQ(a.result.status, Status::kOk);
  ASSERT_EQ(b.result.status, Status::kOk);
  EXPECT_NEAR(metric(a, "rms_distance"), metric(b, "rms_distance"), 1e-10);
  EXPECT_LT((vec(a.solution["center"]) - vec(b.solution["center"])).norm(), 1e-7);
}

TEST(CircleFitJacobian, BothFormulationsMatchCentralDifferences) {
  const Data d =
      generate({.num_points = 8, .radius = 1.0, .sweep_deg = 200.0, .noise = 0.05, .seed = 5});
  const auto inst = instance_of(d);
  for (const char* f : {"reduced", "constrained"}) {
    const auto p = inst->formulation(f);
    std::vector<double> x = p->initial_guess();
    for (size_t i = 0; i < x.size(); ++i) x[i] += 0.05 * std::sin(1.0 + static_cast<double>(i));
    std::vector<double> lambda(p->num_equalities());
    for (size_t j = 0; j < lambda.size(); ++j) lambda[j] = 0.3 * std::cos(static_cast<double>(j));
    EXPECT_TRUE(testing::derivatives_match(*p, x, lambda, 0.9)) << f;
    EXPECT_TRUE(testing::ceres_cost_matches(*p, x)) << f;
  }
}

// The line-safe parameters (model.h): the verdict's polish and the reference's refinements.
// Its residuals are the reduced formulation's at ψ = atan(s/h) (the same squares), smooth
// through the straight line ψ = π/2 and beyond it, and its Jet Jacobian and Hessian match
// central differences there.
TEST(CircleFitJacobian, LineSafeParametersMatchReducedAndCentralDifferences) {
  const Data d =
      generate({.num_points = 8, .radius = 1.0, .sweep_deg = 200.0, .noise = 0.05, .seed = 5});
  const DirectFit fit = direct_fit(d);
  ASSERT_TRUE(fit.ok);
  const ChordFrame& f = fit.frame;
  const double L = data_scale(d), eta = f.half_chord / L;
  std::vector<std::array<double, 3>> between;
  for (int i = 1; i + 1 < d.num_points(); ++i) {
    const Eigen::Vector3d q = (d.points.col(i) - f.mid) / L;
    between.push_back({q(0), q(1), q(2)});
  }
  auto arr = [](const Eigen::Vector3d& v) { return std::array<double, 3>{v(0), v(1), v(2)}; };
  const auto line_safe =
      make_problem("line_safe", LineSafeFormulation{between, arr(f.e1), arr(f.e2), arr(f.u), eta});
  const auto reduced =
      make_problem("reduced", ReducedFormulation{between, arr(f.e1), arr(f.e2), eta, 0.0, 0.0});
  std::vector<double> r1(line_safe->num_residuals()), r2(reduced->num_residuals());
  for (const double phi : {0.3, 1.9}) {
    for (const double sigma : {-40.0, -2.0, 0.0, 0.5, 3.0, 1e3}) {
      const std::vector<double> x1 = {phi, std::atan2(sigma, eta)}, x2 = {phi, sigma};
      ASSERT_TRUE(line_safe->evaluate(x1.data(), r1.data(), nullptr));
      ASSERT_TRUE(reduced->evaluate(x2.data(), r2.data(), nullptr));
      for (size_t i = 0; i < r1.size(); ++i) EXPECT_NEAR(r1[i], r2[i], 1e-12) << sigma;
    }
  }
  for (const double psi : {0.4, M_PI / 2 - 1e-3, M_PI / 2, M_PI / 2 + 1e-3, 2.5}) {
    const std::vector<double> x = {0.7, psi};
    EXPECT_TRUE(testing::derivatives_match(*line_safe, x, {}, 0.9)) << psi;
    EXPECT_TRUE(testing::ceres_cost_matches(*line_safe, x)) << psi;
  }
  // At the line: the squared residuals sum to the squared distances from the chord's line.
  const std::vector<double> at_line = {1.1, M_PI / 2};
  ASSERT_TRUE(line_safe->evaluate(at_line.data(), r1.data(), nullptr));
  double line = 0.0;
  for (int i = 1; i + 1 < d.num_points(); ++i) {
    const Eigen::Vector3d q = d.points.col(i) - f.mid;
    line += (q - q.dot(f.u) * f.u).squaredNorm();
  }
  EXPECT_NEAR(L * L * Eigen::Map<Eigen::VectorXd>(r1.data(), r1.size()).squaredNorm(), line,
              1e-12 * line);
}

// Points between that are odd about the chord's midpoint (offsets b(−a) = −b(a)) make the
// straight line a critical point of Σ dist², here the optimum: the reference is the line, and
// answers that approach it (radii of 5e3 to 1e7 times the half chord) stopped short of it, in
// its basin: `inaccurate` or `ok`. Before (issue 27, item 10) the verdict's polish in (φ, s/L)
// ran out of iterations along s → ∞, and ceres, ceres:dogleg and tiny on `reduced` were
// `wrong_solution`, "not at a minimum (a saddle or a kink of the objective)"; ipopt "not at a
// minimum". Answers at s = 0, the exact saddle the symmetry makes (radius 5), stay
// `wrong_solution` with that reason: it is a saddle.
TEST(CircleLine, AnswersApproachingTheStraightLineAreInTheLinesBasin) {
  // (At tilt 0.035 the line is a maximum along the curvature, and two mirror circles the
  // optima: measured, not used here.)
  for (const double tilt : {0.005, 0.02, 0.05}) {
    Data d;
    d.name = "odd_about_the_midpoint";
    d.points.resize(3, 8);
    d.points.col(0) << -5, 0, 0;
    d.points.col(7) << 5, 0, 0;
    const double a[] = {-4, -3, -1.5, 1.5, 3, 4};
    for (int i = 0; i < 6; ++i) {
      d.points.col(i + 1) << a[i], tilt * a[i] + 0.001 * a[i] * a[i] * a[i] / 16, 0.01 * a[i] / 4;
    }
    const auto inst = instance_of(d);
    const Reference& ref = inst->reference();
    EXPECT_TRUE(ref.x.empty()) << ref.method;
    EXPECT_NE(ref.method.find("straight-line limit"), std::string::npos) << ref.method;
    int approaching = 0;
    for (const auto& s : solver_registry()) {
      for (const char* f : {"reduced", "constrained"}) {
        SolveOptions options;
        options.solution_details = true;
        const Outcome o = solve(*inst, s.name, f, options);
        if (!o.solution.contains("radius") || o.result.status == Status::kSkipped) continue;
        const double radius = o.solution["radius"].get<double>();
        SCOPED_TRACE(s.name + " / " + f + ": radius " + std::to_string(radius) + ", " +
                     std::string(to_string(o.result.status)) + ": " + o.result.reason);
        // Only the answers a solver claimed are judged (its own stops keep their status).
        const bool judged = o.result.status == Status::kOk ||
                            o.result.status == Status::kInaccurate ||
                            o.result.status == Status::kWrongSolution;
        if (judged && radius > 1e3 * 5 && metric(o, "feasible") == 1.0) {
          ++approaching;
          EXPECT_TRUE(o.result.status == Status::kOk || o.result.status == Status::kInaccurate);
        }
        if (judged && std::abs(radius - 5.0) < 1e-9) {
          EXPECT_EQ(o.result.status, Status::kWrongSolution);
        }
      }
    }
    EXPECT_GE(approaching, 4) << tilt;
  }
}

// ---------------------------------------------------------------------------------------------
// The reference: the global minimum of Σ dist² over circles through start and end.

// An independent brute force: circles through S and E by their centre's polar coordinates in
// the bisector plane, in a frame of its own (the chord's unitOrthogonal, not the direct fit's):
// c = M + h tan ψ (cos θ a1 + sin θ a2), plane normal u × (c − M), R = |S − c|. The objective is
// circle.cc's distance_to_circle (the direct form ρ − R, not the reduced model's), on a
// 180 × 121 grid in (θ ∈ [0, 2π), ψ ∈ (0, π/2)), then a compass search from the 4 best grid
// points down to steps of 1e-11; the straight-line limit (ψ → π/2) separately.
double brute_force_minimum(const Data& d) {
  const Eigen::Vector3d S = d.start(), E = d.end(), M = 0.5 * (S + E);
  const Eigen::Vector3d u = (E - S).normalized();
  const Eigen::Vector3d a1 = u.unitOrthogonal(), a2 = u.cross(a1);
  const double h = 0.5 * (E - S).norm();
  auto objective = [&](double theta, double psi) {
    const Eigen::Vector3d dir = std::cos(theta) * a1 + std::sin(theta) * a2;
    const Circle c{M + h * std::tan(psi) * dir, u.cross(dir),
                   (S - M - h * std::tan(psi) * dir).norm()};
    double sum = 0.0;
    for (int i = 1; i + 1 < d.num_points(); ++i)
      sum += std::pow(distance_to_circle(c, d.points.col(i)), 2);
    return sum;
  };
  constexpr int kTheta = 180, kPsi = 121;
  std::vector<std::array<double, 3>> grid;
  for (int i = 0; i < kTheta; ++i) {
    for (int k = 1; k <= kPsi; ++k) {
      const double theta = 2 * M_PI * i / kTheta, psi = M_PI / 2 * k / (kPsi + 1);
      grid.push_back({objective(theta, psi), theta, psi});
    }
  }
  std::sort(grid.begin(), grid.end());
  double best = grid.front()[0];
  for (int start = 0; start < 4; ++start) {
    double theta = grid[start][1], psi = grid[start][2], f = grid[start][0];
    double step_theta = 2 * M_PI / kTheta, step_psi = M_PI / 2 / (kPsi + 1);
    while (step_theta > 1e-11 || step_psi > 1e-11) {
      bool moved = false;
      for (const auto& [dt, dp] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        const double t = theta + dt * step_theta;
        const double p = std::clamp(psi + dp * step_psi, 1e-15, M_PI / 2 - 1e-15);
        const double g = objective(t, p);
        if (g < f) theta = t, psi = p, f = g, moved = true;
      }
      if (!moved) step_theta *= 0.5, step_psi *= 0.5;
    }
    best = std::min(best, f);
  }
  double line = 0.0;
  for (int i = 1; i + 1 < d.num_points(); ++i) {
    const Eigen::Vector3d q = d.points.col(i) - M;
    line += (q - q.dot(u) * u).squaredNorm();
  }
  return std::min(best, line);
}

// On 216 seeded arcs (5, 7 and 12 points; sweeps 10° to 330°; noise 0, 1 %, 10 % and 30 % of
// the radius, the short noisy ones having several local minima) the reference equals the
// brute force: never above it by more than 1e-9 (relative, or of the floor), nor below it by
// more than 1e-6 (the brute force's own accuracy; measured: the largest difference is printed).
TEST(CircleReference, EqualsAnIndependentBruteForceOnSeededArcs) {
  int arcs = 0, certified = 0, line_limit = 0;
  double worst = 0.0;
  std::uint64_t seed = 100;
  for (int points : {5, 7, 12}) {
    for (double sweep : {10.0, 30.0, 60.0, 120.0, 240.0, 330.0}) {
      for (double noise : {0.0, 0.01, 0.1, 0.3}) {
        for (int trial = 0; trial < 3; ++trial) {
          const Data d = generate({.num_points = points,
                                   .radius = 1.5,
                                   .sweep_deg = sweep,
                                   .noise = 1.5 * noise,
                                   .seed = ++seed});
          const auto inst = instance_of(d);
          const Reference& ref = inst->reference();
          const double brute = brute_force_minimum(d);
          const double floor = kObjectiveFloor * std::pow(data_scale(d), 2);
          const double scale = std::max(brute, floor);
          SCOPED_TRACE("seed " + std::to_string(seed) + " points " + std::to_string(points) +
                       " sweep " + std::to_string(sweep) + " noise " + std::to_string(noise));
          EXPECT_LE(ref.objective, brute + 1e-9 * scale) << ref.method;
          EXPECT_GE(ref.objective, brute - 1e-6 * scale) << ref.method;
          worst = std::max(worst, std::abs(ref.objective - brute) / scale);
          ++arcs;
          certified += ref.certified;
          line_limit += ref.x.empty();
          if (noise == 0.0) {
            EXPECT_TRUE(ref.certified);
          }
        }
      }
    }
  }
  std::cout << arcs << " arcs: " << certified << " references certified (zero), " << line_limit
            << " at the straight-line limit; largest relative difference from the brute force "
            << worst << "\n";
}

// ---------------------------------------------------------------------------------------------
// The path.

TEST(CirclePath, RunsFromStartToEndOnTheSideOfThePointsBetween) {
  for (double sweep : {40.0, 179.0, 181.0, 300.0}) {
    Data d = generate({.num_points = 5, .radius = 2.0, .sweep_deg = sweep, .seed = 3});
    d.step = 0.05;
    const Outcome o = solve(*instance_of(d), "direct", "", {});
    ASSERT_EQ(o.result.status, Status::kOk);
    SCOPED_TRACE("sweep " + std::to_string(sweep));
    EXPECT_NEAR(o.solution["sweep_deg"].get<double>(), sweep, 1e-9);
    const auto& path = o.solution["path"];
    EXPECT_EQ(vec(path.front()), d.start());  // exactly
    EXPECT_EQ(vec(path.back()), d.end());
    const double arc_length = 2.0 * sweep * M_PI / 180.0;
    EXPECT_EQ(path.size(), static_cast<size_t>(std::ceil(arc_length / 0.05)) + 1);
    for (size_t k = 1; k < path.size(); ++k) {
      const Eigen::Vector3d p = vec(path[k]);
      EXPECT_NEAR((p - d.truth->center).norm(), 2.0, 1e-9);
      EXPECT_LE((p - vec(path[k - 1])).norm(), 0.05 + 1e-12);  // chord <= arc <= step
    }
    // The generator's normal runs the arc counterclockwise; the fit must run the same way.
    EXPECT_LT(metric(o, "normal_error_deg"), 1e-6);
  }
}

// 1e6 body sizes from the origin: rounding of the absolute coordinates must not turn exact
// fits into wrong_solution.
TEST(CircleFit, DataFarFromTheOriginKeepTheirVerdicts) {
  Data d = generate({.num_points = 9, .radius = 1.0, .sweep_deg = 120.0, .noise = 0.02, .seed = 4});
  d.points.colwise() += Eigen::Vector3d(1e7, -3e6, 2e6);
  const auto inst = instance_of(d);
  for (const char* solver : {"direct", "ceres", "nlopt", "ipopt"}) {
    const Outcome o = solve(*inst, solver, "reduced", {});
    // `direct` is the algebraic fit: 2.6e-4 above the optimum here, as at the origin.
    const Status want = std::string(solver) == "direct" ? Status::kInaccurate : Status::kOk;
    EXPECT_EQ(o.result.status, want) << solver << ": " << o.result.reason;
  }
}

// Noise-free data 1e7 sizes from the origin: the circle is represented only to about 2e-9 of
// its size there, so an exact fit's Σ d² is rounding of order 1e-17; the objective floor
// includes that rounding (verdict.h, rounding_floor), so exact fits stay `ok`.
TEST(CircleFit, NoiseFreeDataFarFromTheOriginAreOk) {
  Data d = generate({.num_points = 9, .radius = 1.0, .sweep_deg = 120.0, .seed = 4});
  d.points.colwise() += Eigen::Vector3d(1e7, -3e6, 2e6);
  d.truth.reset();
  const auto inst = instance_of(d);
  EXPECT_TRUE(inst->reference().certified);
  for (const char* solver : {"direct", "ceres", "nlopt", "ipopt"}) {
    const Outcome o = solve(*inst, solver, "reduced", {});
    EXPECT_EQ(o.result.status, Status::kOk) << solver << ": " << o.result.reason;
  }
}

// A point between on the circle's axis (ρ = 0) and an isotropic spread around the chord: the
// direct fit still gives a start and every backend a result. Both starts are symmetric points
// where the gradient vanishes (the axis point sits on a kink of its distance, the isotropic
// spread makes the direct plane a saddle), so the backends stay there; the verdict must see
// that it is not a minimum (polishes from beside it descend to the reference: the global
// minima 0.5 and 1 are checked against a brute-force grid in CircleReference below).
TEST(CircleFit, AxisPointAndIsotropicSpreadAreHandled) {
  struct Case {
    const char* doc;
    double reference;
  };
  for (const Case& c : {Case{R"({"points": [[1,0,0],[0,1,0],[0,0,0],[-1,0,0]]})", 0.5},
                        Case{R"({"points": [[-1,0,0],[0,1,0],[0,0,1],[1,0,0]]})", 1.0}}) {
    const auto inst = find_problem("circle_fit")->from_json(nlohmann::json::parse(c.doc));
    EXPECT_NEAR(inst->reference().objective, c.reference, 1e-12) << c.doc;
    for (const char* solver : {"direct", "ceres", "nlopt", "ipopt"}) {
      const Outcome o = solve(*inst, solver, "reduced", {});
      EXPECT_EQ(o.result.status, Status::kWrongSolution) << c.doc << " " << solver;
      EXPECT_EQ(o.result.reason.rfind("not at a minimum (a saddle or a kink", 0), 0u)
          << c.doc << " " << solver << ": " << o.result.reason;
      EXPECT_TRUE(std::isfinite(o.objective));
    }
  }
}

TEST(CirclePath, TooFineAStepIsCoarsenedAndSaysSo) {
  Data d = generate({.num_points = 5, .radius = 1.0, .sweep_deg = 90.0, .seed = 3});
  d.step = 1e-9;
  const Outcome o = solve(*instance_of(d), "direct", "", {});
  EXPECT_EQ(o.solution["path"].size(), static_cast<size_t>(kMaxPathSegments) + 1);
  EXPECT_NEAR(o.solution["path_step"].get<double>(), M_PI / 2 / kMaxPathSegments, 1e-12);
}

TEST(CirclePath, DefaultSpacingIsAboutOneDegree) {
  const Data d = generate({.num_points = 5, .radius = 1.0, .sweep_deg = 90.0, .seed = 3});
  const Outcome o = solve(*instance_of(d), "direct", "", {});
  EXPECT_EQ(o.solution["path"].size(), 91u);
}

// The same data in other units and far from the origin: same verdicts, same relative results.
TEST(CircleFit, ScaledDataGiveTheSameRelativeResults) {
  const Data base =
      generate({.num_points = 9, .radius = 1.0, .sweep_deg = 120.0, .noise = 0.02, .seed = 4});
  for (const char* solver : {"paper", "direct", "ceres", "ipopt"}) {
    const Outcome ref = solve(*instance_of(base), solver, "reduced", {});
    for (double s : {1e-90, 1e-6, 1e6, 1e90}) {
      Data d = base;
      d.points = (d.points.array() * s).matrix().colwise() + Eigen::Vector3d(3, -2, 5) * s;
      const Outcome o = solve(*instance_of(d), solver, "reduced", {});
      EXPECT_EQ(o.result.status, ref.result.status) << solver << " at " << s;
      EXPECT_NEAR(metric(o, "rms_distance") / s, metric(ref, "rms_distance"),
                  1e-8 * metric(ref, "rms_distance"))
          << solver << " at " << s;
      EXPECT_NEAR(o.solution["radius"].get<double>() / s, ref.solution["radius"].get<double>(),
                  1e-8 * ref.solution["radius"].get<double>())
          << solver << " at " << s;
    }
  }
}

}  // namespace
}  // namespace kinbench::circle

// This problem's rows of the reproduction table (problems/reproduction.h): how many of its
// printed figures agree and disagree with kinbench's values (tests/reproduction_test.cc checks
// each figure's verdict against its note, for every problem).
namespace kinbench {
namespace {

TEST(CirclePaper, ReproductionTableHasFourFiguresOnly) {
  const ProblemEntry& entry = *find_problem("circle_fit");
  ASSERT_TRUE(entry.figures);
  std::map<std::string, int> count;
  for (const auto& f : entry.figures(std::string(KINBENCH_SOURCE_DIR) + "/problems")) {
    EXPECT_EQ(f.problem, "circle_fit");
    ++count[f.verdict()];
  }
  // Kim et al. print figures only: kinbench's values stand alone.
  EXPECT_EQ(count["n/a"], 4);
  EXPECT_EQ(count["agree"], 0);
  EXPECT_EQ(count["disagree"], 0);
}

}  // namespace
}  // namespace kinbench
