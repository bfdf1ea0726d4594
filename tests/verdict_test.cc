// Verdicts need no problem-specific code: a problem registered only here, a tilted double well,
// supplies its pieces (answer, judgement, reference, polish formulation) and nothing else, and
// every status of docs/design.md ("Verdicts") comes out of the framework's one solve → assess
// path, for its direct solvers and for the registered backends alike.
//
//   r(x) = [x² − 1, ε (x − 1), c],   f(x) = ‖r‖² = (x² − 1)² + ε² (x − 1)² + c²
//
// The global minimum is x = 1, f* = c²; for small ε there is a second, local minimum near
// x = −1 with f ≈ 4ε² + c². An answer is feasible when |x| <= 2.
#include "core/verdict.h"

#include <gtest/gtest.h>

#include <cmath>

#include "bench/solve.h"
#include "problems/instance.h"
#include "problems/registry.h"
#include "solvers/registry.h"
#include "tests/testing/derivative_check.h"
#include "tests/testing/outcomes.h"

namespace kinbench {
namespace {

constexpr double kEpsilon = 0.3;

struct Well {
  double c = 0.0;
  double x0 = 2.0;
  int num_parameters() const { return 1; }
  int num_residuals() const { return 3; }
  template <class T>
  bool residuals(const T* x, T* r) const {
    r[0] = x[0] * x[0] - lift<T>(1.0);
    r[1] = lift<T>(kEpsilon) * (x[0] - lift<T>(1.0));
    r[2] = lift<T>(c);
    return true;
  }
  void initial_guess(double* x) const { x[0] = x0; }
};

double f(double x, double c) {
  return std::pow(x * x - 1, 2) + std::pow(kEpsilon * (x - 1), 2) + c * c;
}

// The local minimum near −1, by Newton on f' = 4x(x² − 1) + 2ε²(x − 1) (independent of the
// framework's LM).
double local_minimum_near_minus_one() {
  double x = -1.0;
  for (int i = 0; i < 50; ++i) {
    const double g = 4 * x * (x * x - 1) + 2 * kEpsilon * kEpsilon * (x - 1);
    const double h = 12 * x * x - 4 + 2 * kEpsilon * kEpsilon;
    x -= g / h;
  }
  return x;
}

// reference "closed_form": x = 1, certified. "search": the framework's best_of_starts from the
// instance's "starts" (not certified).
class WellInstance final : public ProblemInstance<double> {
 public:
  explicit WellInstance(const nlohmann::json& doc)
      : name_(doc.value("name", "well")),
        c_(doc.value("c", 0.0)),
        search_(doc.value("reference_by", "closed_form") == "search"),
        starts_(doc.value("starts", std::vector<double>{-2.0, 2.0})) {}

  const std::string& name() const override { return name_; }
  std::unique_ptr<AnyProblem> formulation(std::string_view name) const override {
    if (name != "well") throw InputError("no formulation " + std::string(name));
    return make_problem("well", Well{c_});
  }

 protected:
  std::optional<Direct> run_direct(std::string_view solver, const SolveOptions&) const override {
    Direct d;
    d.result.status = Status::kOk;
    d.result.raw_status = "closed form";
    if (solver == "exact") {
      d.answer = 1.0;
    } else if (solver == "approx") {
      d.answer = 1.0 + 1e-3;
    } else if (solver == "local") {
      d.answer = local_minimum_near_minus_one();
    } else if (solver == "midway") {
      d.answer = 0.45;
    } else if (solver == "far") {
      d.answer = 0.2;
    } else if (solver == "outside") {
      d.answer = 3.0;
    } else if (solver == "gave_up") {
      d.result.status = Status::kMaxIterations;
      d.result.reason = "ran out of steps";
      d.answer = 1.0;
    } else {
      return std::nullopt;
    }
    return d;
  }
  std::optional<double> decode(std::string_view, const std::vector<double>& x) const override {
    return x[0];
  }
  Judgement judge(const double& x) const override {
    Judgement j;
    j.objective = f(x, c_);
    if (std::abs(x) > 2.0) j.infeasible = "|x| > 2";
    j.solution["x"] = x;
    j.metrics = {{"x", x}};
    j.polish_x = {x};
    return j;
  }
  Reference compute_reference() const override {
    if (!search_) {
      Reference r;
      r.objective = c_ * c_;
      r.x = {1.0};
      r.method = "closed form";
      r.certified = true;
      return r;
    }
    std::vector<std::vector<double>> starts;
    for (double s : starts_) starts.push_back({s});
    Reference r = best_of_starts(*formulation("well"), starts, 1.0, objective_floor());
    r.method = "search";
    return r;
  }
  std::optional<double> from_reference_x(const std::vector<double>& x) const override {
    return x[0];
  }
  std::unique_ptr<AnyProblem> polish_formulation() const override { return formulation("well"); }
  double scale() const override { return 1.0; }

 private:
  std::string name_;
  double c_;
  bool search_;
  std::vector<double> starts_;
};

ProblemEntry well_entry(std::string name, double basin_distance) {
  return {
      .name = std::move(name),
      .description = "a tilted double well (tests/verdict_test.cc)",
      .formulations = {{.name = "well", .description = "x (1)", .has_equalities = false}},
      .direct_solvers = {{"exact", ""},
                         {"approx", ""},
                         {"local", ""},
                         {"midway", ""},
                         {"outside", ""},
                         {"gave_up", ""}},
      .metrics = {"x"},
      .from_json = [](const nlohmann::json& doc) -> std::unique_ptr<Instance> {
        auto instance = std::make_unique<WellInstance>(doc);
        if (doc.contains("reference"))
          instance->adopt_file_reference(read_reference(doc["reference"], 1));
        return instance;
      },
      .generator_params = {},
      .generate = {},
      .generate_trajectory = {},
      .basin_distance = basin_distance,
  };
}

// The same problem twice: with the default basin distance, and with a wider one of its own.
const bool kRegistered = [] {
  register_problem(well_entry("test_well", kBasinDistance));
  register_problem(well_entry("test_well_wide_basin", 1.0));
  return true;
}();

std::unique_ptr<Instance> well(nlohmann::json doc, const std::string& problem = "test_well") {
  return find_problem(problem)->from_json(doc);
}

using testing::metric;

TEST(Verdict, DirectAnswersGetEveryVerdictFromTheFramework) {
  ASSERT_TRUE(kRegistered);
  const auto inst = well({{"c", 0.1}});
  EXPECT_TRUE(inst->reference().certified);
  EXPECT_DOUBLE_EQ(inst->reference().objective, 0.01);

  const Outcome exact = solve(*inst, "exact", "", {});
  EXPECT_EQ(exact.result.status, Status::kOk) << exact.result.reason;
  EXPECT_EQ(metric(exact, "objective_gap"), 0.0);
  EXPECT_EQ(exact.formulation, kClosedForm);

  // f(1 + δ) − f* = (2δ + δ²)² + ε² δ² for δ = 1e-3: gap 4.0950e-4 against f* = 0.01.
  const Outcome approx = solve(*inst, "approx", "", {});
  const double want = (std::pow(2e-3 + 1e-6, 2) + std::pow(kEpsilon * 1e-3, 2)) / 0.01;
  EXPECT_NEAR(metric(approx, "objective_gap"), want, 1e-12);
  EXPECT_EQ(approx.result.status, Status::kInaccurate) << approx.result.reason;
  EXPECT_NE(approx.result.reason.find("local polish from the answer reaches the reference"),
            std::string::npos);
  SolveOptions loose;
  loose.target_gap = 1e-3;  // the same answer at a looser target
  EXPECT_EQ(solve(*inst, "approx", "", loose).result.status, Status::kOk);

  const Outcome local = solve(*inst, "local", "", {});
  EXPECT_EQ(local.result.status, Status::kWrongSolution);
  EXPECT_EQ(local.result.reason.rfind("local minimum: objective ", 0), 0u) << local.result.reason;
  EXPECT_NE(local.result.reason.find("reference 0.01 (closed form, certified)"), std::string::npos)
      << local.result.reason;
  EXPECT_NEAR(local.objective, f(local_minimum_near_minus_one(), 0.1), 1e-15);

  const Outcome outside = solve(*inst, "outside", "", {});
  EXPECT_EQ(outside.result.status, Status::kWrongSolution);
  EXPECT_EQ(outside.result.reason, "infeasible: |x| > 2");

  // A solver that did not claim success keeps its status; kinbench adds what it checked.
  const Outcome gave_up = solve(*inst, "gave_up", "", {});
  EXPECT_EQ(gave_up.result.status, Status::kMaxIterations);
  EXPECT_NE(gave_up.result.reason.find("reaches the reference nonetheless"), std::string::npos);
}

// The registered backends on the same problem, from both sides of the barrier at x = 0: the
// verdict always says where the answer is. At x = 1 it is ok (or inaccurate: in the basin,
// short of the target); at the local minimum near −1 it is wrong_solution, "local minimum"
// (the line-search methods nlopt:lbfgs and ipopt:lbfgs jump there from x0 = 2); the backend's
// own claim stays in raw_status.
TEST(Verdict, BackendsOnATestProblemNeedNoProblemCode) {
  const auto inst = well({{"c", 0.1}});
  const double x_local = local_minimum_near_minus_one();
  int at_global = 0, at_local = 0;
  for (const auto& s : solver_registry()) {
    for (double x0 : {2.0, 0.5, -0.5, -1.5}) {
      SCOPED_TRACE(s.name + " from " + std::to_string(x0));
      SolveOptions options;
      options.initial_guess = {x0};
      const Outcome o = solve(*inst, s.name, "well", options);
      EXPECT_FALSE(o.result.raw_status.empty());
      const double x = metric(o, "x");
      switch (o.result.status) {
        case Status::kOk:
          EXPECT_NEAR(x, 1.0, 1e-6);
          ++at_global;
          break;
        case Status::kInaccurate:
          EXPECT_NEAR(x, 1.0, 1e-2);
          break;
        case Status::kWrongSolution:
          EXPECT_EQ(o.result.reason.rfind("local minimum: ", 0), 0u) << o.result.reason;
          EXPECT_NEAR(x, x_local, 1e-3);
          ++at_local;
          break;
        default:
          EXPECT_FALSE(o.result.reason.empty()) << to_string(o.result.status);
      }
    }
  }
  EXPECT_GT(at_global, 0);
  EXPECT_GT(at_local, 0);
}

// A reference kinbench cannot certify (a search that only found the local minimum): a solver
// that beats it is ok and says it improved the reference; a certified one is never "improved".
TEST(Verdict, BeatingAnUncertifiedReferenceIsOkAndSaysSo) {
  const auto inst = well({{"c", 0.1}, {"reference_by", "search"}, {"starts", {-2.0}}});
  EXPECT_FALSE(inst->reference().certified);
  EXPECT_NEAR(inst->reference().x[0], local_minimum_near_minus_one(), 1e-8);
  EXPECT_EQ(inst->reference().starts, 1);
  const Outcome exact = solve(*inst, "exact", "", {});
  EXPECT_EQ(exact.result.status, Status::kOk);
  EXPECT_LT(metric(exact, "objective_gap"), -0.5);
  EXPECT_EQ(exact.result.reason.rfind("improved the reference: objective 0.01 below", 0), 0u)
      << exact.result.reason;
  // Above the reference (f(0.45) = 0.673, gap 0.86: near it in objective), and a polish from
  // it goes below the reference: in the basin of a better minimum, short of it.
  const Outcome midway = solve(*inst, "midway", "", {});
  EXPECT_EQ(midway.result.status, Status::kInaccurate);
  EXPECT_NE(midway.result.reason.find("goes below the reference"), std::string::npos)
      << midway.result.reason;
  // x = 0.2 (f = 0.989, gap 1.73) also descends to x = 1, but from 0.8 away: not near, so not
  // an answer that stopped short of a minimum.
  // The reason names the test that decided (issue 27, item 11): both of "near" fail.
  const Outcome far = solve(*inst, "far", "", {});
  EXPECT_EQ(far.result.status, Status::kWrongSolution);
  EXPECT_EQ(far.result.reason.rfind("far from the reference (0.8 of the data's size away, beyond "
                                    "0.1, and objective gap 1.7",
                                    0),
            0u)
      << far.result.reason;
  EXPECT_NE(far.result.reason.find(", beyond 1): objective 0.9892"), std::string::npos)
      << far.result.reason;
  EXPECT_NE(far.result.reason.find("a local polish from it descends to"), std::string::npos)
      << far.result.reason;
  // Near by objective (gap 0.86 <= 1) though 0.55 away: the reason says which test held.
  EXPECT_NE(midway.result.reason.find("(near it: objective gap within 1)"), std::string::npos)
      << midway.result.reason;
  // The search from both sides finds the global minimum, and counts two distinct minima.
  const auto both = well({{"c", 0.1}, {"reference_by", "search"}, {"starts", {-2.0, 2.0}}});
  EXPECT_NEAR(both->reference().objective, 0.01, 1e-15);
  EXPECT_EQ(both->reference().distinct_minima, 2);
  EXPECT_NEAR(both->reference().minima_spread, f(local_minimum_near_minus_one(), 0.1) - 0.01,
              1e-12);
}

// A problem's own basin distance (ProblemEntry::basin_distance) decides "near by distance": x =
// 0.2, 0.8 from the polished point, is far beyond the default 0.1 and near within 1.0, and the
// reason quotes the problem's value. A basin distance that is not positive is refused.
TEST(Verdict, AProblemsBasinDistanceDecidesNearByDistance) {
  ASSERT_TRUE(kRegistered);
  const nlohmann::json doc = {{"c", 0.1}, {"reference_by", "search"}, {"starts", {-2.0}}};
  const auto narrow = well(doc);
  EXPECT_EQ(narrow->basin_distance(), kBasinDistance);
  EXPECT_EQ(solve(*narrow, "far", "", {}).result.status, Status::kWrongSolution);
  const auto wide = well(doc, "test_well_wide_basin");
  EXPECT_EQ(wide->basin_distance(), 1.0);
  const Outcome far = solve(*wide, "far", "", {});
  EXPECT_EQ(far.result.status, Status::kInaccurate) << far.result.reason;
  EXPECT_NE(far.result.reason.find("(near it: 0.8 of the data's size away, within 1)"),
            std::string::npos)
      << far.result.reason;
  EXPECT_THROW(register_problem(well_entry("test_well_no_basin", 0.0)), std::invalid_argument);
  EXPECT_EQ(find_problem("test_well_no_basin"), nullptr);
}

// A search's confidence (issue 27, item 9): every end counts as a hit of the minimum it reached.
// From −2 and −1.5 the search reaches the local minimum twice and misses the global one; from
// 2, 1.5 and −2 it reaches the global one twice; from 2 and −2 once, and a verdict against such
// a reference says so.
TEST(Verdict, ASearchRecordsItsMinimaAndHowManyStartsReachedEach) {
  const auto local = well({{"c", 0.1}, {"reference_by", "search"}, {"starts", {-2.0, -1.5}}});
  EXPECT_EQ(local->reference().best_hits, 2);
  ASSERT_EQ(local->reference().minima.size(), 1u);
  EXPECT_EQ(local->reference().minima[0].hits, 2);
  const auto twice = well({{"c", 0.1}, {"reference_by", "search"}, {"starts", {2.0, 1.5, -2.0}}});
  const Reference& r2 = twice->reference();
  EXPECT_NEAR(r2.objective, 0.01, 1e-15);
  EXPECT_EQ(r2.best_hits, 2);
  EXPECT_FALSE(r2.single_start());
  ASSERT_EQ(r2.minima.size(), 2u);
  EXPECT_NEAR(r2.minima[0].objective, 0.01, 1e-15);
  EXPECT_EQ(r2.minima[0].hits, 2);
  EXPECT_EQ(r2.minima[1].hits, 1);
  EXPECT_EQ(solve(*twice, "exact", "", {}).result.reason, "");
  const auto once = well({{"c", 0.1}, {"reference_by", "search"}, {"starts", {2.0, -2.0}}});
  EXPECT_TRUE(once->reference().single_start());
  const Outcome exact = solve(*once, "exact", "", {});
  EXPECT_EQ(exact.result.status, Status::kOk);
  EXPECT_EQ(exact.result.reason,
            "the reference was reached by 1 of 2 starts of its search (a narrow basin: one as "
            "narrow may have been missed)");
  // The record travels with the reference (workers send it to the parent as JSON).
  const Reference back = Reference::from_json(once->reference().to_json());
  EXPECT_EQ(back.best_hits, 1);
  ASSERT_EQ(back.minima.size(), 2u);
  EXPECT_EQ(back.minima[1].hits, 1);
  EXPECT_EQ(back.minima[1].objective, once->reference().minima[1].objective);
}

// The floor: where the optimum is zero (c = 0) the gap is relative to 1e-12 scale², so a
// target of 1e-6 asks for f <= 1e-18.
TEST(Verdict, ObjectiveGapUsesTheFloorAtAZeroOptimum) {
  EXPECT_DOUBLE_EQ(objective_gap(3e-18, 0.0, 1e-12), 3e-6);
  EXPECT_NEAR(objective_gap(0.011, 0.01, 1e-12), 0.1, 1e-15);
  EXPECT_TRUE(std::isnan(objective_gap(NAN, 0.01, 1e-12)));
  const auto inst = well({{"c", 0.0}});
  EXPECT_EQ(solve(*inst, "exact", "", {}).result.status, Status::kOk);
  EXPECT_NEAR(metric(solve(*inst, "approx", "", {}), "objective_gap"), 4.095e6, 1e3);
}

// An instance file may carry a reference; the reader checks that its x has its objective and
// is feasible, and the instance keeps the better of it and its own.
TEST(Verdict, AFilesReferenceIsCheckedAndTheBetterOneKept) {
  const double x_local = local_minimum_near_minus_one();
  auto inst = well({{"c", 0.1},
                    {"reference_by", "search"},
                    {"starts", {-2.0}},
                    {"reference", {{"objective", 0.01}, {"x", {1.0}}, {"method", "by hand"}}}});
  EXPECT_EQ(inst->reference().method, "instance file: by hand");
  EXPECT_DOUBLE_EQ(inst->reference().objective, 0.01);
  inst = well(
      {{"c", 0.1},
       {"reference", {{"objective", f(x_local, 0.1)}, {"x", {x_local}}, {"method", "by hand"}}}});
  EXPECT_EQ(inst->reference().method, "closed form");  // its own is better
  EXPECT_THROW(well({{"c", 0.1}, {"reference", {{"objective", 0.5}, {"x", {1.0}}}}}), InputError);
  EXPECT_THROW(well({{"c", 0.1}, {"reference", {{"objective", f(3, 0.1)}, {"x", {3.0}}}}}),
               InputError);  // infeasible
  EXPECT_THROW(well({{"c", 0.1}, {"reference", {{"objective", 0.01}, {"x", {1.0, 2.0}}}}}),
               InputError);                                                     // wrong size
  EXPECT_THROW(well({{"c", 0.1}, {"reference", {{"x", {1.0}}}}}), InputError);  // no objective
  EXPECT_THROW(well({{"c", 0.1}, {"reference", {{"objective", 0.01}, {"oops", 1}}}}), InputError);
}

// A backend's claim without an answer is not a verdict kinbench can give.
class ClaimsWithoutAnswer final : public Solver {
 public:
  std::string unsupported_reason(const FormulationTraits&) const override { return {}; }
  SolveResult solve(const AnyProblem&, const SolveOptions&) const override {
    SolveResult r;
    r.status = Status::kOk;
    r.raw_status = "trust me";
    return r;
  }
};

TEST(Verdict, ASuccessClaimWithoutAnAnswerIsAWrongSolution) {
  if (find_solver("test:claims") == nullptr) {
    register_solver({"test:claims", "claims ok, returns nothing",
                     [] { return std::make_unique<ClaimsWithoutAnswer>(); }});
  }
  const Outcome o = solve(*well({{"c", 0.1}}), "test:claims", "well", {});
  EXPECT_EQ(o.result.status, Status::kWrongSolution);
  EXPECT_EQ(o.result.reason, "the solver claimed success but gave no answer to judge");
  EXPECT_EQ(o.result.raw_status, "trust me");
}

// A file's reference below kinbench's certified optimum contradicts it: unusable input. One
// without x is only a claimed value: kept (when better than a search's) but never certified.
TEST(Verdict, AFilesReferenceCannotBeatACertifiedOne) {
  EXPECT_THROW(well({{"c", 0.1}, {"reference", {{"objective", 0.005}, {"method", "claim"}}}}),
               InputError);
  const auto claimed = well({{"c", 0.1},
                             {"reference_by", "search"},
                             {"starts", {-2.0}},
                             {"reference", {{"objective", 0.01}, {"certified", true}}}});
  EXPECT_EQ(claimed->reference().method, "instance file: unnamed");
  EXPECT_FALSE(claimed->reference().certified);
}

TEST(Verdict, WellDerivativesMatchCentralDifferences) {
  const auto p = well({{"c", 0.1}})->formulation("well");
  for (double x : {-1.5, 0.3, 2.0}) EXPECT_TRUE(testing::derivatives_match(*p, {x}, {}));
}

}  // namespace
}  // namespace kinbench
