// stewart_fk: reproduction of Lee & Shim (2001) Sec. 4, the elimination's properties, the
// backends, and a sweep over random geometries and poses.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <map>
#include <random>

#include "bench/solve.h"
#include "core/verdict.h"
#include "problems/registry.h"
#include "problems/reproduction.h"
#include "problems/rotation.h"
#include "problems/stewart_fk/paper.h"
#include "solvers/registry.h"
#include "tests/testing/derivative_check.h"
#include "tests/testing/outcomes.h"

namespace kinbench::stewart {
namespace {

Data load(const std::string& name) {
  std::ifstream in(std::string(KINBENCH_SOURCE_DIR) + "/problems/stewart_fk/instances/" + name +
                   ".json");
  return from_json(nlohmann::json::parse(in));
}

std::unique_ptr<Instance> instance_of(const Data& d) {
  return find_problem("stewart_fk")->from_json(to_json(d));
}

using testing::metric;

const Eigen::Vector3d kP(1, 2, 10), kC(1, 2, 3);  // Sec. 4: the stated pose

// Printed with 7 decimals: agreement within half a unit of the last digit.
constexpr double kPrinted7 = 5e-8;

void expect_printed(const Eigen::Vector3d& got, const Eigen::Vector3d& want, const char* what) {
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(got(k), want(k), kPrinted7) << what << "[" << k << "]";
}

// Table 1's lengths regenerated from the stated pose: all agree to rounding except L6, which
// prints 17.2568826848884 (L4's value) for 12.6806939873179.
TEST(LeeShimTable1, PrintedLengthsAgainstTheStatedPose) {
  const Data printed = load("lee_shim2001_table1_printed");
  const Eigen::Matrix<double, 7, 1> regenerated = leg_lengths(printed, kP, cayley_rotation(kC));
  for (int i = 0; i < 7; ++i) {
    if (i == 5) {
      EXPECT_NEAR(regenerated(i), 12.6806939873179, 1e-12);
      EXPECT_NEAR(printed.lengths(i) - regenerated(i), 4.576188697570, 1e-9);
    } else {
      // Printed with 15 significant digits: 1e-12 is their rounding at lengths of 10 to 17.
      EXPECT_NEAR(regenerated(i), printed.lengths(i), 1e-12) << "L" << i + 1;
    }
  }
  EXPECT_EQ(printed.lengths(5), printed.lengths(3));
}

// Sec. 4: "p0 = [0.99999999999936, 2.00000000000002, 10.0], c0 = [0.99999999999992,
// 2.00000000000003, 3.0]": the stated pose to 1e-9 (issue #4), here to 1e-11.
TEST(LeeShimTable1, PaperRecoversTheStatedPose) {
  const PaperSolution s = paper_solve(load("lee_shim2001_table1"));
  ASSERT_TRUE(s.ok) << s.reason;
  EXPECT_LT((s.p - kP).norm(), 1e-11);
  EXPECT_LT((s.c - kC).norm(), 1e-11);
  ASSERT_NE(s.polynomial[8], 0.0);  // degree 8: the roots below are all eight
}

// Table 2: c3 = 3 is a root ("2.99999999999999"). The other seven printed values are not roots
// of this instance's polynomial: ours are −3.58779, −1.89962, −1.40263, −0.22688, 0.86118 and
// 2.33984 ± 0.92454i (measured). Replacing the four common rows of M_6/M_7/M' (legs 2–5) by
// other legs leaves all eight unchanged (checked while writing this test), so they belong to the
// geometry and lengths, not to an arbitrary choice in the elimination; with everything else of
// Sec. 4 reproduced to the printed digits from this instance, Table 2's seven remain
// unexplained — they are recorded here as not agreeing.
TEST(LeeShimTable2, TrueRootPresentOtherPrintedRootsDisagree) {
  const PaperSolution s = paper_solve(load("lee_shim2001_table1"));
  ASSERT_TRUE(s.ok);
  double nearest = 1e300;
  for (const auto& r : s.roots)
    nearest = std::min(nearest, std::abs(r - std::complex<double>(3.0)));
  EXPECT_LT(nearest, 1e-9);
  auto relative_value = [&](std::complex<double> z) {
    std::complex<double> v = 0.0;
    double magnitude = 0.0;
    for (int i = 8; i >= 0; --i) {
      v = v * z + s.polynomial[i];
      magnitude = magnitude * std::abs(z) + std::abs(s.polynomial[i]);
    }
    return std::abs(v) / magnitude;
  };
  EXPECT_LT(relative_value(3.0), 1e-12);
  const std::complex<double> printed[] = {-0.884945990455167,
                                          1.38966565483335,
                                          -2.22097549463538,
                                          {-0.144234291873568, 2.13432456211199},
                                          {-0.186494697895484, 1.03361396089361}};
  for (const auto& z : printed) EXPECT_GT(relative_value(z), 1e-3) << z;  // not roots
}

// Sec. 4 with the sensor reading 12.47: p̄, c̄, D (Eq. 37); the perturbed solve at
// 12.471 (ε = 0.001) and D' (Eq. 38); one secant step L7'' (Eq. 39) and p̄'', c̄''.
TEST(LeeShimSensorCorrection, ReproducesEveryPrintedNumber) {
  const Data d = load("lee_shim2001_sensor_12.47");
  PaperSolution bar, bar1, bar2;
  const double D = sensor_mismatch(d, 12.47, &bar);
  expect_printed(bar.p, {0.7739088, 2.1838937, 10.4470925}, "p-bar");
  expect_printed(bar.c, {0.8911307, 1.9387967, 2.6742798}, "c-bar");
  EXPECT_NEAR(D, 9.5100684, kPrinted7);
  const double D1 = sensor_mismatch(d, 12.471, &bar1);
  expect_printed(bar1.p, {0.7653878, 2.1900731, 10.4625566}, "p-bar'");
  expect_printed(bar1.c, {0.8877729, 1.9369748, 2.6639949}, "c-bar'");
  EXPECT_NEAR(D1, 9.8473300, kPrinted7);
  const double l7 = 12.47 - D * 0.001 / (D1 - D);  // Eq. 36 / 39
  EXPECT_NEAR(l7, 12.4418021, kPrinted7);
  sensor_mismatch(d, l7, &bar2);
  expect_printed(bar2.p, {1.0004747, 1.9995639, 9.9989645}, "p-bar''");
  expect_printed(bar2.c, {1.0002796, 2.0001608, 3.0008186}, "c-bar''");
}

// "Iterating converges to the true L7": the theoretical 12.4418648119966 of Table 1.
TEST(LeeShimSensorCorrection, IterationConvergesToTheTrueSensorLength) {
  const CorrectedSolution c = paper_corrected(load("lee_shim2001_sensor_12.47"));
  ASSERT_TRUE(c.solution.ok) << c.solution.reason;
  EXPECT_NEAR(c.corrected_sensor_length, 12.4418648119966, 1e-10);
  EXPECT_LT((c.solution.p - kP).norm(), 1e-9);
  EXPECT_LT((c.solution.c - kC).norm(), 1e-9);
  EXPECT_LE(c.steps, 6);
  // Through the problem interface, with the steps and the corrected length in the solution.
  // The corrected pose fits legs 1-6 exactly and leaves the measured L7 = 12.47 its whole
  // error (0.028): least squares over the seven lengths spreads it and is lower, so the
  // correction is `inaccurate` against that reference (in its basin).
  const auto inst = instance_of(load("lee_shim2001_sensor_12.47"));
  const Outcome o = solve(*inst, "paper:corrected", "", {});
  EXPECT_EQ(o.result.status, Status::kInaccurate) << o.result.reason;
  EXPECT_FALSE(inst->reference().certified);  // the lengths fit no pose
  EXPECT_NEAR(o.objective, std::pow(12.47 - 12.4418648119966, 2), 1e-12);
  EXPECT_NEAR(o.solution["corrected_sensor_length"].get<double>(), 12.4418648119966, 1e-10);
}

// The table as printed fits no pose: never a clean `ok` from any solver.
TEST(LeeShimTable1, PrintedLengthsNeverGiveACleanOk) {
  const auto inst = instance_of(load("lee_shim2001_table1_printed"));
  std::vector<std::string> solvers = {"paper", "paper:corrected", "newton"};
  for (const auto& s : solver_registry()) solvers.push_back(s.name);
  for (const auto& solver : solvers) {
    for (const char* f : {"cayley", "rotvec"}) {
      const Outcome o = solve(*inst, solver, f, {});
      const bool clean_ok = o.result.status == Status::kOk && o.result.reason.empty();
      EXPECT_FALSE(clean_ok) << solver << " / " << f;
      if (o.result.status == Status::kOk) {
        // Said because kinbench's own best pose (the reference) leaves residuals.
        EXPECT_NE(o.result.reason.find("the lengths fit no pose exactly"), std::string::npos)
            << solver << ": " << o.result.reason;
        EXPECT_GT(metric(o, "leg_max"), 0.1);
      }
    }
  }
}

TEST(StewartJacobian, BothFormulationsMatchCentralDifferences) {
  const auto inst = instance_of(load("lee_shim2001_table1"));
  for (const char* f : {"cayley", "rotvec"}) {
    const auto p = inst->formulation(f);
    std::vector<double> x = inst->initial_guess(f, "truth-perturbed");
    EXPECT_TRUE(testing::derivatives_match(*p, x, {})) << f;
    EXPECT_TRUE(testing::ceres_cost_matches(*p, x)) << f;
  }
}

// From a start near the truth every backend and Newton-Raphson reach it.
TEST(StewartBackends, EveryBackendConvergesFromATruthPerturbedStart) {
  const auto inst = instance_of(load("lee_shim2001_table1"));
  for (const auto& s : solver_registry()) {
    for (const char* f : {"cayley", "rotvec"}) {
      SolveOptions options;
      options.initial_guess = inst->initial_guess(f, "truth-perturbed");
      const Outcome o = solve(*inst, s.name, f, options);
      if (s.name == "nlopt:cobyla" && o.result.status == Status::kMaxIterations) {
        // COBYLA's linear models crawl on this smooth least-squares problem: measured, the
        // 35000-evaluation budget ends 4e-5 (rotvec) and 0.25 (cayley) from the pose. That is
        // its honest result; it must not claim `ok`.
        continue;
      }
      // At the exact pose, or in its basin but stopped short by the backend's own test:
      // measured on rotvec, nlopt:lbfgs (ftol) at objective 2.2e-15 and tiny (its
      // COST_TOO_SMALL threshold, ½‖r‖² < machine epsilon in normalised units) at 1.6e-15,
      // residuals of about 1e-8 of the mean length where the floor asks for 1e-9: `inaccurate`.
      ASSERT_TRUE(o.result.status == Status::kOk || o.result.status == Status::kInaccurate)
          << s.name << " / " << f << ": " << o.result.reason;
      if (o.result.status == Status::kInaccurate) {
        EXPECT_TRUE(s.name == "nlopt:lbfgs" || s.name == "tiny") << s.name << " / " << f;
        EXPECT_LT(metric(o, "objective_gap"), 1e-4) << s.name << " / " << f;
      }
      // Consistent lengths: the solution is the pose, to the solvers' tolerances.
      EXPECT_LT(metric(o, "position_error"), 1e-6) << s.name << " / " << f;
      EXPECT_LT(metric(o, "leg_max"), 1e-6) << s.name << " / " << f;
    }
  }
  SolveOptions options;
  options.initial_guess = inst->initial_guess("rotvec", "truth-perturbed");
  const Outcome newton = solve(*inst, "newton", "", options);
  ASSERT_EQ(newton.result.status, Status::kOk) << newton.result.reason;
  EXPECT_LT(metric(newton, "position_error"), 1e-9);
}

// Issue #11: `generate --set seed=17 --set rotation_deg=60` with the truth removed. From the
// home pose ceres, ipopt, nlopt and tiny all stop at the same local minimum (largest leg
// residual 0.00697, objective 1.32e-4) while `paper` fits the lengths to rounding; before the
// verdicts that was `ok` with "the lengths fit no pose exactly". Seeds 15 and 52 (found by
// scanning seeds 1-60 with ceres from home) have local minima too, 15's at objective 2.3e-8.
// Consistent lengths get a certified reference (the exact pose), and a local minimum is
// `wrong_solution` with the reason "local minimum" for every backend that stops there.
TEST(StewartVerdict, LocalMinimaFromHomeAreWrongSolutions) {
  for (int seed : {15, 17, 52}) {
    Data d = generate(nlohmann::json{{"seed", seed}, {"rotation_deg", 60.0}});
    d.truth.reset();
    const auto inst = instance_of(d);
    const Reference& ref = inst->reference();
    EXPECT_TRUE(ref.certified) << seed;
    EXPECT_LT(ref.objective, 1e-20 * std::pow(length_scale(d), 2)) << seed;
    EXPECT_EQ(solve(*inst, "paper", "", {}).result.status, Status::kOk) << seed;
    int local = 0;
    for (const auto& s : solver_registry()) {
      for (const char* f : {"rotvec", "cayley"}) {
        const Outcome o = solve(*inst, s.name, f, {});  // from home
        SCOPED_TRACE(std::to_string(seed) + " " + s.name + " / " + f + ": " + o.result.reason);
        if (o.result.status == Status::kWrongSolution) {
          EXPECT_EQ(o.result.reason.rfind("local minimum: ", 0), 0u);
          EXPECT_GT(metric(o, "leg_max"), 1e-6 * length_scale(d));
          ++local;
        } else if (o.result.status == Status::kOk) {
          EXPECT_LT(metric(o, "leg_max"), 1e-8 * length_scale(d));
        }
        if (seed == 17 && std::string(f) == "rotvec" &&
            (s.name == "ceres" || s.name == "ipopt" || s.name == "nlopt" || s.name == "tiny")) {
          EXPECT_EQ(o.result.status, Status::kWrongSolution);
          EXPECT_NEAR(metric(o, "leg_max"), 0.00697, 5e-6);
        }
      }
    }
    EXPECT_GT(local, 0) << seed;
  }
}

// Consistent lengths on 100 random geometries: the reference is always the certified exact
// pose, found from the paper's candidates (the multi-start stops there).
TEST(StewartVerdict, ConsistentLengthsGetACertifiedExactReference) {
  for (int seed = 1; seed <= 100; ++seed) {
    const Data d = generate(nlohmann::json{{"seed", seed}, {"rotation_deg", 60.0}});
    const auto inst = instance_of(d);
    const Reference& ref = inst->reference();
    ASSERT_TRUE(ref.certified) << seed << ": " << ref.method;
    // The reference pose is the truth (or its mirror below the base, which has the same
    // lengths; the starts are all above it).
    EXPECT_LT((Eigen::Vector3d(ref.x[0], ref.x[1], ref.x[2]) - d.truth->p).norm(),
              1e-8 * length_scale(d))
        << seed;
  }
}

// Measured lengths: a multi-start reference, not certified, with its starts and the distinct
// minima it met; the note "the lengths fit no pose exactly" is kinbench's own finding.
TEST(StewartVerdict, MeasuredLengthsGetAMultiStartReference) {
  const auto inst = instance_of(load("lee_shim2001_sensor_12.47"));
  const Reference& ref = inst->reference();
  EXPECT_FALSE(ref.certified);
  EXPECT_GE(ref.starts, 19);  // candidates, truth, home and the 16 seeded poses
  EXPECT_GE(ref.distinct_minima, 1);
  const Outcome o = solve(*inst, "ceres", "rotvec", {});
  ASSERT_EQ(o.result.status, Status::kOk) << o.result.reason;
  EXPECT_NE(o.result.reason.find("the lengths fit no pose exactly"), std::string::npos);
  EXPECT_NEAR(o.objective, ref.objective, 1e-9 * ref.objective);
}

// Measured lengths at large rotations (issue 27, item 9): the reference's multi-start covers
// SO(3) (search.h) and must reach the global minimum that an independent search finds: 300
// Haar-random rotations (normalised Gaussian quaternions, seeded), each from home's position,
// with Ceres' LM of the verdict's polish (local_minimum), no code of search.h. Before, with 16
// random starts within 108° of home, seed 7 at 179.9° kept a reference of 4.74e-4 where the
// independent search finds 1.74e-4 (and 4.52e-4 against 2.57e-4 at 170°), so that any answer at
// the weaker minimum was `ok`. No row may be `ok` above the independent optimum.
TEST(StewartReference, MeasuredLengthsReachTheGlobalMinimumOfAnIndependentSearch) {
  std::mt19937_64 rng(2027);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (const auto& [seed, deg] :
       std::vector<std::pair<int, double>>{{7, 179.9}, {7, 170.0}, {3, 150.0}}) {
    const Data d = generate(
        nlohmann::json{{"seed", seed}, {"rotation_deg", deg}, {"noise", 0.03}, {"noise_all", 1}});
    const auto inst = instance_of(d);
    const Reference& ref = inst->reference();
    const auto problem = inst->formulation("rotvec");
    const double L = length_scale(d);
    const Eigen::Vector3d home =
        d.base.rowwise().mean() - d.platform.rowwise().mean() + Eigen::Vector3d(0, 0, L);
    double independent = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 300; ++k) {
      const Eigen::Quaterniond q =
          Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
      const Eigen::AngleAxisd aa(q);
      const Eigen::Vector3d w = aa.angle() * aa.axis();
      const LocalMinimum m =
          local_minimum(*problem, {home(0) / L, home(1) / L, home(2) / L, w(0), w(1), w(2)}, 100);
      independent = std::min(independent, L * L * m.squared_norm);
    }
    SCOPED_TRACE("seed " + std::to_string(seed) + " at " + std::to_string(deg) + " deg");
    EXPECT_FALSE(ref.certified);
    EXPECT_LE(ref.objective, independent * (1 + kDefaultTargetGap)) << ref.method;
    EXPECT_GE(ref.starts, 1024);
    EXPECT_GE(ref.best_hits, 2);
    ASSERT_FALSE(ref.minima.empty());
    EXPECT_NEAR(ref.minima.front().objective, ref.objective, 1e-9 * ref.objective);
    for (const auto& s : solver_registry()) {
      for (const char* f : {"rotvec", "cayley"}) {
        const Outcome o = solve(*inst, s.name, f, {});
        if (o.result.status == Status::kOk) {
          EXPECT_LE(o.objective, independent * (1 + kDefaultTargetGap))
              << s.name << " / " << f << ": " << o.result.reason;
        }
      }
    }
  }
}

// ≥ 200 seeded random non-symmetric geometries × poses (first joints off the origins, so the
// transform is exercised): every outcome of `paper` is a status; where it is ok the pose is the
// truth to 1e-8 of the size. Without the Newton polish of paper.cc the elimination alone misses
// this on seeds 99, 250 and 627 (position errors up to 3e-7 of the size, with leg residuals of
// the same size: the leg Jacobians are well conditioned, the rounding is the method's).
TEST(StewartRandom, PaperRecoversRandomPosesOrReportsWhy) {
  int ok = 0, failed = 0, polished = 0;
  for (int seed = 1; seed <= 1000; ++seed) {
    const Data d = generate(nlohmann::json{{"seed", seed}, {"rotation_deg", 60.0}});
    const Outcome o = solve(*instance_of(d), "paper", "", {});
    if (o.result.status == Status::kOk) {
      ++ok;
      EXPECT_LT(metric(o, "position_error"), 1e-8 * length_scale(d)) << "seed " << seed;
      EXPECT_LT(metric(o, "rotation_error_deg"), 1e-8 * 180 / M_PI) << "seed " << seed;
      polished += o.solution.value("polish_steps", 0) > 0;
    } else {
      ++failed;
      EXPECT_FALSE(o.result.reason.empty()) << "seed " << seed;
    }
  }
  std::cout << "paper on 1000 random geometries: " << ok << " ok, " << failed << " not ok, "
            << polished << " polished\n";
  EXPECT_GE(ok, 950);  // measured: see the printed line
}

// Lee & Shim Sec. 3.5: "if c1 = c2 = 0 is a real solution, c3 is a triple root; take it, and p_z
// from Eq. 33". A pure rotation about z, constructed on 20 seeded geometries at 37 yaw angles
// from −178° to 178° and three positions: every pose recovered to 1e-10 of the mean length by
// that branch. Before it (issue 27, item 12) rounding split the triple root, no candidate had
// c1 = c2 = 0, and `paper` selected a wrong pose on all but yaw 0 (10 of 100 in a first probe).
TEST(LeeShimSec35, PureRotationAboutZIsTheTripleRootBranch) {
  int triple = 0, total = 0;
  for (int seed = 1; seed <= 20; ++seed) {
    Data d = generate(nlohmann::json{{"seed", seed}});
    for (int k = 0; k < 37; ++k) {
      const double yaw = -178.0 + k * (356.0 / 36.0);
      for (const Eigen::Vector3d& p : {Eigen::Vector3d(0.1, -0.2, 1.2), Eigen::Vector3d(0, 0, 0.8),
                                       Eigen::Vector3d(-0.3, 0.25, 1.45)}) {
        const Eigen::Matrix3d R =
            Eigen::AngleAxisd(yaw * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
        d.truth = Truth{p, cayley_vector(R)};
        d.lengths = leg_lengths(d, p, R);
        const PaperSolution s = paper_solve(d);
        SCOPED_TRACE("seed " + std::to_string(seed) + " yaw " + std::to_string(yaw));
        ASSERT_TRUE(s.ok) << s.reason;
        EXPECT_LT((s.p - p).norm(), 1e-10 * length_scale(d));
        EXPECT_LT((s.R - R).norm(), 1e-10);
        triple += s.triple_root;
        ++total;
      }
    }
  }
  // Yaw 0 gives c3 = 0 exactly, a triple root that rounding need not split; every other angle
  // goes through the branch.
  EXPECT_GE(triple, total - 20 * 3);
}

// The same through the instance (verdicts) and Sec. 3.6: the sensor correction has nothing to
// correct (D = |p|² − L_1² is zero by construction of p_z, and the paper excludes c1 = c2 = 0
// from Sec. 3.6), so paper:corrected returns the Sec. 3.5 pose at once. At c1 = c2 = 0 that pose
// uses legs 1..6 only (c3 from G1, p from legs 1..5): an error of 1e-4 of the mean length in the
// sensor reading leaves it exact.
TEST(LeeShimSec35, VerdictsAndSensorCorrectionAtPureYaw) {
  Data d = generate(nlohmann::json{{"seed", 4}});
  const Eigen::Vector3d p(0.15, 0.05, 1.1);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(63.0 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  d.truth = Truth{p, cayley_vector(R)};
  d.lengths = leg_lengths(d, p, R);
  for (const char* solver : {"paper", "paper:corrected"}) {
    const Outcome o = solve(*instance_of(d), solver, "", {});
    EXPECT_EQ(o.result.status, Status::kOk) << solver << ": " << o.result.reason;
    EXPECT_LT(metric(o, "position_error"), 1e-10 * length_scale(d)) << solver;
  }
  const CorrectedSolution exact = paper_corrected(d);
  EXPECT_EQ(exact.steps, 0);
  EXPECT_TRUE(exact.solution.triple_root);

  d.lengths(6) += 1e-4 * length_scale(d);
  const PaperSolution s = paper_solve(d);
  ASSERT_TRUE(s.ok) << s.reason;
  EXPECT_TRUE(s.triple_root);
  EXPECT_LT((s.p - p).norm(), 1e-10 * length_scale(d));
  EXPECT_LT((s.R - R).norm(), 1e-10);
}

// Near a pure rotation about z (tilts of 1e-10 to 3e-2 rad about a horizontal axis, exact
// lengths, 50 geometries × 20 poses each) the triple root splits by more than rounding, and Eq.
// 30–32 divide by a c1 or c2 of the tilt's size. The Sec. 3.5 candidate, refined by Newton's
// method on legs 1..6 (paper.cc, polish_six_legs), and the regular candidates compete by the
// seven legs; a regular candidate whose polish on the six differenced equations does not
// converge is finished on legs 1..6. Measured: every pose to 1e-8 of the mean length (worst
// 9.2e-9, tilt 1e-3); asserted at twice that, for other builds' rounding. Before (issue 27, item
// 12) `paper` failed or selected a wrong pose on 995 to 1000 of 1000 at tilts up to 1e-5.
TEST(LeeShimSec35, NearPureYawTiltsAreRecovered) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (double tilt : {1e-10, 1e-8, 1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2}) {
    for (int seed = 1; seed <= 50; ++seed) {
      Data d = generate(nlohmann::json{{"seed", seed}});
      d.truth.reset();
      for (int k = 0; k < 20; ++k) {
        const double yaw = 179.0 * u(rng);
        const Eigen::Vector3d p(0.3 * u(rng), 0.3 * u(rng), 1.0 + 0.4 * u(rng));
        const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), 0).normalized();
        const Eigen::Matrix3d R = (Eigen::AngleAxisd(yaw * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(tilt, axis))
                                      .toRotationMatrix();
        d.lengths = leg_lengths(d, p, R);
        const PaperSolution s = paper_solve(d);
        SCOPED_TRACE("tilt " + std::to_string(tilt) + " seed " + std::to_string(seed));
        ASSERT_TRUE(s.ok) << s.reason;
        EXPECT_LT((s.p - p).norm(), 2e-8 * length_scale(d));
        EXPECT_LT((s.R - R).norm(), 2e-8);
      }
    }
  }
}

// The fast root finder (Aberth–Ehrlich) against the balanced companion matrix's eigenvalues on
// the polynomials of 200 random instances and of Table 1: the same eight roots, each to 1e-8
// of its size (roots of a degree-8 polynomial are conditioned no better than that).
TEST(StewartRoots, AberthAgreesWithTheCompanionEigenvalues) {
  std::vector<Data> instances = {load("lee_shim2001_table1")};
  for (int seed = 1; seed <= 200; ++seed) {
    instances.push_back(generate(nlohmann::json{{"seed", seed}, {"rotation_deg", 60.0}}));
  }
  for (const auto& d : instances) {
    const PaperSolution s = paper_solve(d);
    ASSERT_TRUE(s.ok) << d.name << ": " << s.reason;
    std::array<double, 9> coefficients;
    std::copy(s.polynomial.begin(), s.polynomial.end(), coefficients.begin());
    const auto fast = polynomial_roots(coefficients);
    const auto reference = polynomial_roots(coefficients, /*force_companion=*/true);
    ASSERT_EQ(fast.size(), 8u);
    ASSERT_EQ(reference.size(), 8u);
    for (const auto& r : reference) {
      double nearest = 1e300;
      for (const auto& f : fast) nearest = std::min(nearest, std::abs(f - r));
      EXPECT_LT(nearest, 1e-8 * (1.0 + std::abs(r))) << d.name << " root " << r;
    }
  }
}

// A half turn has an infinite Cayley vector: the root c3 runs to infinity and the leading
// coefficient of Eq. 28 vanishes. Measured: |s8| 5e-11 at 170°, 3e-13 at 179.9°, 5e-25 at
// 180° (relative to the largest coefficient: below 1e-12 only at 180°). paper_solve then turns
// the platform frame about z and solves again (paper.h).
TEST(StewartDegenerate, HalfTurnIsSolvedAfterAPreRotation) {
  const Data base = generate(nlohmann::json{{"seed", 5}});
  const Eigen::Vector3d p(0.1, -0.2, 1.2), axis = Eigen::Vector3d(0.3, 0.2, 0.9).normalized();
  for (double deg : {179.9, 180.0}) {
    Data d = base;
    d.truth.reset();
    d.lengths = leg_lengths(d, p, Eigen::AngleAxisd(deg * M_PI / 180, axis).toRotationMatrix());
    const PaperSolution s = paper_solve(d);
    ASSERT_TRUE(s.ok) << s.reason;
    EXPECT_LT((s.p - p).norm(), 1e-9) << deg;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(deg * M_PI / 180, axis).toRotationMatrix();
    EXPECT_LT((s.R - R).norm(), 1e-9) << deg;
    EXPECT_EQ(s.pre_rotation, deg < 180.0 ? 0.0 : kPreRotation);
  }
}

// A special geometry: legs 2-5 with b_i = a_i make the 4×4 block of Eq. 31 rank 2; the
// method cannot separate p from q there and says so.
TEST(StewartDegenerate, SingularBlockOfLegsTwoToFiveFailsWithTheReason) {
  Data d = generate(nlohmann::json{{"seed", 3}});
  for (int i = 1; i <= 4; ++i) d.platform.col(i) = d.base.col(i);
  d.truth.reset();
  d.lengths = leg_lengths(d, Eigen::Vector3d(0.1, 0.2, 1.1), cayley_rotation({0.1, -0.2, 0.3}));
  const PaperSolution s = paper_solve(d);
  EXPECT_FALSE(s.ok);
  EXPECT_NE(s.reason.find("4x4 block"), std::string::npos) << s.reason;
  const Outcome o = solve(*instance_of(d), "paper", "", {});
  EXPECT_EQ(o.result.status, Status::kFailed);
}

// Noise on all seven lengths (σ = 1e-3, 40 seeds): least squares over the seven lengths
// (ceres, rotvec, from a truth-perturbed start) against the paper's correction of L7 alone,
// which trusts legs 1–6 exactly. Measured: the correction fails on 22 seeds (no real
// candidate, or the secant step undefined); where it converges, least squares is closer to the
// truth on 17 of 18, mean position error 0.0069 against 0.0345.
TEST(StewartNoise, LeastSquaresBeatsTheSensorCorrectionWhenEveryLengthIsNoisy) {
  double ls_sum = 0.0, corrected_sum = 0.0;
  int both = 0, ls_better = 0;
  for (int seed = 1; seed <= 40; ++seed) {
    const Data d = generate(nlohmann::json{{"seed", seed}, {"noise", 1e-3}, {"noise_all", 1}});
    const auto inst = instance_of(d);
    SolveOptions options;
    options.initial_guess = inst->initial_guess("rotvec", "truth-perturbed");
    const Outcome ls = solve(*inst, "ceres", "rotvec", options);
    const Outcome corrected = solve(*inst, "paper:corrected", "", {});
    ASSERT_EQ(ls.result.status, Status::kOk) << "seed " << seed << ": " << ls.result.reason;
    // The correction gives a pose (it is never the least-squares optimum, so `inaccurate` or
    // `wrong_solution` against it), or none.
    if (!corrected.solution.contains("p")) {
      EXPECT_FALSE(corrected.result.reason.empty()) << "seed " << seed;
      continue;
    }
    ++both;
    const double a = metric(ls, "position_error"), b = metric(corrected, "position_error");
    ls_sum += a;
    corrected_sum += b;
    ls_better += a < b ? 1 : 0;
  }
  ASSERT_GT(both, 10);
  EXPECT_LT(ls_sum, corrected_sum);
  EXPECT_GE(ls_better, both * 3 / 4);
}

// A smooth trajectory solved step by step with the previous step's result as the initial guess
// (init `previous`): the iterative solvers track the true pose, and so does `paper`, which
// needs no guess.
TEST(StewartTrajectory, PreviousPoseInitialGuessTracksTheTruth) {
  const auto steps = generate_trajectory(nlohmann::json{{"seed", 11}, {"rotation_deg", 40.0}}, 30);
  ASSERT_EQ(steps.size(), 30u);
  for (const char* solver : {"ceres", "newton", "ipopt"}) {
    std::vector<double> previous;
    for (size_t k = 0; k < steps.size(); ++k) {
      const auto inst = instance_of(steps[k]);
      SolveOptions options;
      options.initial_guess = k == 0 ? inst->initial_guess("rotvec", "truth-perturbed") : previous;
      const Outcome o = solve(*inst, solver, "rotvec", options);
      ASSERT_EQ(o.result.status, Status::kOk) << solver << " step " << k << ": " << o.result.reason;
      EXPECT_LT(metric(o, "position_error"), 1e-8) << solver << " step " << k;
      previous = o.result.x;
    }
  }
  for (const auto& d : steps) {
    EXPECT_EQ(solve(*instance_of(d), "paper", "", {}).result.status, Status::kOk) << d.name;
  }
}

}  // namespace
}  // namespace kinbench::stewart

namespace kinbench::stewart {
namespace {

// Scale: Table 1's platform in units 1e-6 and 1e6 times smaller or larger gives the same pose
// relative to the scale, and the same verdicts, from `paper` (whose Eq. 28 coefficients are
// products of dozens of lengths: before paper.cc worked in units of the mean length, they
// overflowed at 1e9 and underflowed at 1e-9) and from least squares.
TEST(StewartScale, SameRelativePoseAndVerdictsAt1eMinus6And1e6) {
  const Data table1 = load("lee_shim2001_table1");
  for (double s : {1e-6, 1e6, 1e-9, 1e9}) {
    Data d = table1;
    d.base *= s;
    d.platform *= s;
    d.lengths *= s;
    d.truth->p *= s;
    const auto inst = instance_of(d);
    for (const char* solver : {"paper", "paper:corrected", "ceres"}) {
      SCOPED_TRACE(std::string(solver) + " at scale " + std::to_string(s));
      SolveOptions options;
      if (std::string(solver) == "ceres")
        options.initial_guess = inst->initial_guess("rotvec", "home");
      const Outcome o =
          solve(*inst, solver, std::string(solver) == "ceres" ? "rotvec" : "", options);
      ASSERT_EQ(o.result.status, Status::kOk) << o.result.reason;
      EXPECT_LT(metric(o, "position_error"), 1e-8 * s * length_scale(table1));
      EXPECT_LT(metric(o, "rotation_error_deg"), 1e-6);
    }
  }
}

}  // namespace
}  // namespace kinbench::stewart

// This problem's rows of the reproduction table (problems/reproduction.h): how many of its
// printed figures agree and disagree with kinbench's values (tests/reproduction_test.cc checks
// each figure's verdict against its note, for every problem).
namespace kinbench {
namespace {

TEST(LeeShimReproduction, TableAgreesExceptL6AndTable2sOtherRoots) {
  const ProblemEntry& entry = *find_problem("stewart_fk");
  ASSERT_TRUE(entry.figures);
  std::map<std::string, int> count;
  for (const auto& f : entry.figures(std::string(KINBENCH_SOURCE_DIR) + "/problems")) {
    EXPECT_EQ(f.problem, "stewart_fk");
    ++count[f.verdict()];
  }
  // Lee & Shim: 6 lengths, p0, c0, the true root, p̄, c̄, D, p̄', c̄', D', L7'', p̄'', c̄'',
  // the converged L7; L6 and Table 2's other seven roots disagree.
  EXPECT_EQ(count["agree"], 6 + 6 + 1 + 6 + 1 + 6 + 1 + 1 + 6 + 1);
  EXPECT_EQ(count["disagree"], 1 + 7);
  EXPECT_EQ(count["n/a"], 0);
}

}  // namespace
}  // namespace kinbench
