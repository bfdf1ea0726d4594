// Choo (1983): reproduction of Table 1 and Appendix II to the printed digits, and of the
// "exact" comparison value of Sec. V.
//
// The corrected coordinates below are Appendix II's (the program output, 6 decimals).
// Table 1 prints the same results transposed, with its own OCR damage; where the two differ
// the computed value agrees with Appendix II, and each difference is noted in a comment.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>

#include "bench/solve.h"
#include "problems/registry.h"
#include "problems/reproduction.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/metrics.h"
#include "problems/rigid_correction/paper.h"
#include "tests/testing/outcomes.h"

namespace kinbench::rigid {
namespace {

Data load(const std::string& name) {
  std::ifstream in(std::string(KINBENCH_SOURCE_DIR) + "/problems/rigid_correction/instances/" +
                   name + ".json");
  return from_json(nlohmann::json::parse(in));
}

Eigen::Matrix3Xd points(std::initializer_list<std::array<double, 3>> list) {
  Eigen::Matrix3Xd m(3, list.size());
  int i = 0;
  for (const auto& p : list) m.col(i++) << p[0], p[1], p[2];
  return m;
}

// Printed with 6 decimals: a correct reproduction is within half a unit of the last digit.
constexpr double kPrinted6 = 5e-7;

void expect_points(const Eigen::Matrix3Xd& got, const Eigen::Matrix3Xd& want, const char* pose) {
  ASSERT_EQ(got.cols(), want.cols());
  for (int i = 0; i < got.cols(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(got(k, i), want(k, i), kPrinted6) << pose << " point " << i << " coord " << k;
    }
  }
}

TEST(ChooPaper, Case1AppendixIICoordinatesAndSumOfDelta) {
  const Data data = load("choo1983_case1");
  const PaperOutcome out = paper_correction(data);
  ASSERT_TRUE(out.ok) << out.reason;
  // Appendix II, first run, AFTER CORRECTION, TRIANGULAR A. Table 1 prints A'z = 3.037012
  // and B'z = -0.015892 (OCR); the appendix's 3.037072 and -.015392 are reproduced.
  expect_points(
      out.correction.pose1,
      points({{0.996223, 0.0, 3.037072}, {-1.026849, 0.0, -0.015392}, {3.030626, 0.0, -0.021680}}),
      "pose1");
  // Appendix II, first run, TRIANGULAR B.
  expect_points(
      out.correction.pose2,
      points({{-1.609437, 5.968923, 0.0}, {-1.983376, 2.326049, 0.0}, {1.612855, 4.204950, 0.0}}),
      "pose2");
  // Table 1 and Appendix II: SUM OF DELTA = .211375 (Eq. 11).
  const Metrics m = compute_metrics(data, out.correction);
  EXPECT_NEAR(m.sum_delta, 0.211375, kPrinted6);
  // The corrected triangles are congruent: Eq. 2 holds to rounding.
  EXPECT_LT(m.max_distance_mismatch, 1e-14);
}

TEST(ChooPaper, Case2AppendixIICoordinatesAndSumOfDelta) {
  const Data data = load("choo1983_case2");
  const PaperOutcome out = paper_correction(data);
  ASSERT_TRUE(out.ok) << out.reason;
  // Appendix II, second run, TRIANGULAR A. Table 1 prints A'y = 0.03981, B'x = 3.948492,
  // C'y = 3.04300 and A'z = 0.066948 for the appendix's .039831, 3.948472, 3.043000, .036083.
  expect_points(out.correction.pose1,
                points({{-4.024693, 0.039831, 0.036083},
                        {3.948472, 0.018169, 0.047970},
                        {-0.014779, 3.043000, 0.006948}}),
                "pose1");
  // Appendix II, second run, TRIANGULAR B (Table 1: C'x = -0.00916).
  expect_points(out.correction.pose2,
                points({{-3.983355, -0.044106, -0.027947},
                        {3.989519, 0.028155, -0.024976},
                        {-0.009160, 3.005952, 0.018923}}),
                "pose2");
  const Metrics m = compute_metrics(data, out.correction);
  EXPECT_NEAR(m.sum_delta, 0.115525, kPrinted6);  // Table 1 and Appendix II
  EXPECT_LT(m.max_distance_mismatch, 1e-14);
}

// Sec. V: "without the approximation, Σδ = 0.115532" for case 2: the exact optimum.
TEST(ChooPaper, Case2ExactOptimumSumOfDelta) {
  const Data data = load("choo1983_case2");
  const Metrics m = compute_metrics(data, kabsch_correction(data));
  EXPECT_NEAR(m.sum_delta, 0.115532, kPrinted6);
}

// Sec. V: the approximate solution is close to the exact one. Measured here: F0 of the
// paper's correction exceeds the optimum by 2.91e-5 (case 1) and 4.36e-7 (case 2) relative.
// Through the verdict (core/verdict.h) that is `inaccurate` for case 1 at the default
// target 1e-6 (a local polish from Choo's answer reaches kabsch's optimum: same basin, stopped
// short by the linearisation), and `ok` for case 2, which becomes `inaccurate` at 1e-7.
TEST(ChooPaper, VerdictIsInaccurateWithTheLinearisationsGap) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  struct Want {
    const char* name;
    double gap;  // measured, to the 3 digits pinned
    Status at_1e6, at_1e7;
  };
  for (const Want& w : {Want{"choo1983_case1", 2.91e-5, Status::kInaccurate, Status::kInaccurate},
                        Want{"choo1983_case2", 4.36e-7, Status::kOk, Status::kInaccurate}}) {
    const Data data = load(w.name);
    const double f0_exact = compute_metrics(data, kabsch_correction(data)).f0;
    const double f0 = compute_metrics(data, paper_correction(data).correction).f0;
    EXPECT_NEAR((f0 - f0_exact) / f0_exact, w.gap, 0.005 * w.gap) << w.name;
    const auto instance = entry.from_json(to_json(data));
    EXPECT_TRUE(instance->reference().certified);
    EXPECT_EQ(instance->reference().method, "kabsch");
    SolveOptions options;
    for (const auto& [target, want] : {std::pair{1e-6, w.at_1e6}, std::pair{1e-7, w.at_1e7}}) {
      options.target_gap = target;
      const Outcome o = solve(*instance, "paper", "", options);
      EXPECT_EQ(o.result.status, want) << w.name << " at " << target << ": " << o.result.reason;
      EXPECT_NEAR(testing::metric(o, "objective_gap"), w.gap, 0.005 * w.gap);
      EXPECT_EQ(o.result.raw_status, "closed form");
      if (want == Status::kInaccurate) {
        EXPECT_NE(o.result.reason.find("a local polish from the answer reaches the reference"),
                  std::string::npos)
            << o.result.reason;
      }
    }
  }
}

// The readings documented in paper.h: every other combination of the printed equations'
// open choices misses Appendix II. Measured maximum coordinate errors on case 1: SL over
// pose 1 8.4e-4 (with Σδ 0.2114238), exact step 3 2.6e-5, linear step 5 5.2e-5, both 7.8e-5.
TEST(ChooPaper, OnlyTheFortranReadingReproducesAppendixII) {
  const Data data = load("choo1983_case1");
  const Eigen::Matrix3Xd want1 =
      points({{0.996223, 0.0, 3.037072}, {-1.026849, 0.0, -0.015392}, {3.030626, 0.0, -0.021680}});
  const Eigen::Matrix3Xd want2 =
      points({{-1.609437, 5.968923, 0.0}, {-1.983376, 2.326049, 0.0}, {1.612855, 4.204950, 0.0}});
  for (int bits = 0; bits < 8; ++bits) {
    const PaperReading reading{(bits & 1) != 0, (bits & 2) != 0, (bits & 4) != 0};
    const Correction c = paper_correction(data, reading).correction;
    const double err =
        std::max((c.pose1 - want1).cwiseAbs().maxCoeff(), (c.pose2 - want2).cwiseAbs().maxCoeff());
    if (bits == 0) {
      EXPECT_LE(err, kPrinted6);
    } else {
      EXPECT_GT(err, 2e-5) << "reading " << bits << " would also reproduce the appendix";
    }
  }
}

TEST(ChooPaper, SkipsOtherPointCountsAndFailsOnCollinearTriangles) {
  Data four = generate({.num_points = 4, .seed = 3});
  const PaperOutcome out4 = paper_correction(four);
  EXPECT_FALSE(out4.ok);
  EXPECT_NE(out4.reason.find("exactly 3 points"), std::string::npos);

  Data line = load("choo1983_case1");
  line.pose1 = points({{0, 0, 0}, {1, 1, 1}, {2, 2, 2}});
  const PaperOutcome outl = paper_correction(line);
  EXPECT_FALSE(outl.ok);
  EXPECT_NE(outl.reason.find("collinear"), std::string::npos);
}

// Through the problem interface: statuses and the paper's solver names.
TEST(ChooPaper, ProblemInterfaceReportsStatuses) {
  const ProblemEntry* entry = find_problem("rigid_correction");
  ASSERT_NE(entry, nullptr);
  std::ifstream in(std::string(KINBENCH_SOURCE_DIR) +
                   "/problems/rigid_correction/instances/choo1983_case1.json");
  const auto instance = entry->from_json(nlohmann::json::parse(in));
  const Outcome ok = solve(*instance, "paper", "", SolveOptions{});
  EXPECT_EQ(ok.result.status, Status::kInaccurate);  // the linearisation's gap, 2.9e-5
  EXPECT_EQ(ok.formulation, kClosedForm);
  EXPECT_NEAR(ok.solution["pose1"][0][2].get<double>(), 3.037072, kPrinted6);

  const auto four = entry->from_json(to_json(generate({.num_points = 4, .seed = 3})));
  const Outcome skipped = solve(*four, "paper", "", SolveOptions{});
  EXPECT_EQ(skipped.result.status, Status::kSkipped);
  EXPECT_FALSE(skipped.result.reason.empty());
}

}  // namespace
}  // namespace kinbench::rigid

// This problem's rows of the reproduction table (problems/reproduction.h): how many of its
// printed figures agree and disagree with kinbench's values (tests/reproduction_test.cc checks
// each figure's verdict against its note, for every problem).
namespace kinbench {
namespace {

TEST(ChooPaper, ReproductionTableAgreesExceptTheFourMisprints) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  ASSERT_TRUE(entry.figures);
  std::map<std::string, int> count;
  for (const auto& f : entry.figures(std::string(KINBENCH_SOURCE_DIR) + "/problems")) {
    EXPECT_EQ(f.problem, "rigid_correction");
    ++count[f.verdict()];
  }
  // Choo: 2 × Σδ, 36 Appendix II coordinates, the exact optimum; 4 Table 1 OCR misprints.
  EXPECT_EQ(count["agree"], 39);
  EXPECT_EQ(count["disagree"], 4);
  EXPECT_EQ(count["n/a"], 0);
}

}  // namespace
}  // namespace kinbench
