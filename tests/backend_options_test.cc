// Native backend options (issue 15, docs/backend-options.md): each backend checks them against
// its own table, writes them in one canonical text, applies them over the settings it derives
// from SolveOptions, and records the settings it runs with; no solve inherits another's.
#include <gtest/gtest.h>

#include <fstream>

#include "bench/solve.h"
#include "problems/registry.h"
#include "solvers/registry.h"
#include "tests/testing/outcomes.h"

namespace kinbench {
namespace {

std::shared_ptr<const Instance> stewart_table1() {
  std::ifstream in(std::string(KINBENCH_SOURCE_DIR) +
                   "/problems/stewart_fk/instances/lee_shim2001_table1.json");
  return find_problem("stewart_fk")->from_json(nlohmann::json::parse(in));
}

std::string check(const std::string& solver, BackendOptions* options) {
  return find_solver(solver)->make()->check_options(options);
}

class EveryBackendOptions : public ::testing::TestWithParam<std::string> {};

TEST_P(EveryBackendOptions, AnUnknownOptionIsRefusedByName) {
  BackendOptions o = {{"no_such_option", "1"}};
  const std::string why = check(GetParam(), &o);
  EXPECT_NE(why.find("unknown"), std::string::npos) << why;
  EXPECT_NE(why.find("'no_such_option'"), std::string::npos) << why;
}

TEST_P(EveryBackendOptions, NoOptionsAreValid) {
  BackendOptions none;
  EXPECT_EQ(check(GetParam(), &none), "");
}

// What meta.json records is what the backend accepts back, unchanged: its canonical text is
// a fixed point, so a recorded setting given again makes the same row.
TEST_P(EveryBackendOptions, EffectiveOptionsAreAcceptedBackUnchanged) {
  const auto backend = find_solver(GetParam())->make();
  SolveOptions options;
  options.max_iterations = 77;
  options.time_limit_s = 3.5;
  const BackendOptions effective = backend->effective_options(options);
  ASSERT_FALSE(effective.empty()) << "a backend with options records its settings";
  BackendOptions again = effective;
  EXPECT_EQ(backend->check_options(&again), "");
  EXPECT_EQ(again, effective);
  // SolveOptions' iteration cap and time limit are among them, in the backend's own names
  // (COBYLA's evaluation cap depends on the size; TinySolver and GSL have no clock: kinbench
  // checks the time between their iterations).
  const std::set<std::string> no_clock = {"tiny", "gsl", "gsl:dogleg"};
  SolveOptions other = options;
  other.max_iterations = 78;
  EXPECT_EQ(backend->effective_options(other) != effective, GetParam() != "nlopt:cobyla");
  other = options;
  other.time_limit_s = 4.5;
  EXPECT_EQ(backend->effective_options(other) != effective, !no_clock.count(GetParam()));
}

// Each backend's own iteration cap, given as a native option, ends a solve that needs more
// iterations (stewart Table 1 from home: 20 and more) with `max_iterations`.
TEST_P(EveryBackendOptions, TheNativeIterationCapTakesEffect) {
  const std::map<std::string, BackendOptions> caps = {
      {"ceres", {{"max_num_iterations", "1"}}},
      {"ceres:dogleg", {{"max_num_iterations", "1"}}},
      {"nlopt", {{"maxeval", "2"}}},
      {"nlopt:lbfgs", {{"maxeval", "2"}}},
      {"nlopt:cobyla", {{"maxeval", "2"}}},
      {"ipopt", {{"max_iter", "1"}}},
      {"ipopt:lbfgs", {{"max_iter", "1"}}},
      {"tiny", {{"max_num_iterations", "1"}}},
      {"gsl", {{"max_iterations", "1"}}},
      {"gsl:dogleg", {{"max_iterations", "1"}}},
  };
  ASSERT_TRUE(caps.count(GetParam())) << "add the backend's iteration cap to this table";
  const auto instance = stewart_table1();
  SolveOptions options;
  options.backend_options = caps.at(GetParam());
  const Outcome capped = solve(*instance, GetParam(), "rotvec", options);
  EXPECT_EQ(capped.result.status, Status::kMaxIterations) << capped.result.reason;
  // And the same solve without it goes further.
  const Outcome free = solve(*instance, GetParam(), "rotvec", SolveOptions{});
  EXPECT_GT(free.result.iterations, capped.result.iterations);
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryBackendOptions,
                         ::testing::ValuesIn(testing::backend_names()), testing::backend_test_name);

TEST(BackendOptions, ValuesAreRewrittenInCanonicalText) {
  BackendOptions ceres = {{"linear_solver_type", "dense_normal_cholesky"},
                          {"function_tolerance", "0.00000001"},
                          {"jacobi_scaling", "0"},
                          {"max_num_iterations", "+12"}};
  ASSERT_EQ(check("ceres", &ceres), "");
  EXPECT_EQ(canonical_options(ceres),
            "function_tolerance=1e-08;jacobi_scaling=false;linear_solver_type=DENSE_NORMAL_"
            "CHOLESKY;max_num_iterations=12");
  BackendOptions ipopt = {{"mu_strategy", "ADAPTIVE"}, {"tol", "1E-9"}, {"max_iter", "010"}};
  ASSERT_EQ(check("ipopt", &ipopt), "");
  EXPECT_EQ(canonical_options(ipopt), "max_iter=10;mu_strategy=adaptive;tol=1e-09");
}

TEST(BackendOptions, IllTypedOrOutOfRangeValuesAreRefusedNamingTheOption) {
  const std::vector<std::tuple<std::string, BackendOptions, std::string>> cases = {
      {"ceres", {{"linear_solver_type", "QR"}}, "'linear_solver_type' = 'QR'"},
      {"ceres", {{"function_tolerance", "1e-8x"}}, "not a finite number"},
      {"ceres", {{"max_num_iterations", "1.5"}}, "not an integer"},
      {"ceres", {{"use_nonmonotonic_steps", "maybe"}}, "not true or false"},
      {"ceres", {{"max_num_iterations", "-1"}}, "max_num_iterations"},  // Options::IsValid
      {"ipopt", {{"tol", "-1"}}, "'tol' = '-1' is outside its range"},
      {"ipopt", {{"mu_strategy", "fast"}}, "'mu_strategy' = 'fast' is not one of its values"},
      {"ipopt", {{"max_iter", "nan"}}, "not an integer"},
      {"ipopt", {{"print_level", "5"}}, "kinbench's"},
      {"ipopt", {{"output_file", "x.txt"}}, "kinbench's"},
      {"nlopt", {{"xtol_rel", "-1"}}, "'xtol_rel' = '-1' is outside"},
      {"nlopt", {{"maxeval", "inf"}}, "not an integer"},
      {"tiny", {{"cost_threshold", "nan"}}, "not a finite number"},
      {"tiny", {{"bad;key", "1"}}, "bad;key"},
      {"tiny", {{"cost_threshold", "1;max_num_iterations=2"}}, "';'"},
  };
  for (const auto& [solver, given, words] : cases) {
    BackendOptions o = given;
    const std::string why = check(solver, &o);
    EXPECT_NE(why.find(words), std::string::npos) << solver << ": '" << why << "'";
  }
}

// Ipopt's application is reused across solves: a capped solve must not cap the next.
TEST(BackendOptions, IpoptOptionsDoNotLeakIntoTheNextSolve) {
  const auto instance = stewart_table1();
  SolveOptions capped;
  capped.backend_options = {{"max_iter", "1"}};
  EXPECT_EQ(solve(*instance, "ipopt", "rotvec", capped).result.status, Status::kMaxIterations);
  const Outcome next = solve(*instance, "ipopt", "rotvec", SolveOptions{});
  EXPECT_EQ(next.result.status, Status::kOk) << next.result.reason;
  EXPECT_GT(next.result.iterations, 1);
}

TEST(BackendOptions, DirectSolversTakeNone) {
  const ProblemEntry& entry = *find_problem("stewart_fk");
  BackendOptions o = {{"tol", "1"}};
  EXPECT_NE(check_solver_options(entry, "paper", &o).find("takes no options"), std::string::npos);
  BackendOptions none;
  EXPECT_EQ(check_solver_options(entry, "paper", &none), "");
  SolveOptions options;
  options.backend_options = o;
  const Outcome out = solve(*stewart_table1(), "paper", "", options);
  EXPECT_EQ(out.result.status, Status::kError);
}

TEST(BackendOptions, CanonicalTextIsSortedByKey) {
  EXPECT_EQ(canonical_options({}), "");
  EXPECT_EQ(canonical_options({{"b", "2"}, {"a", "x y"}}), "a=x y;b=2");
  EXPECT_NE(check_option_text("a=b", "1"), "");
  EXPECT_NE(check_option_text("a b", "1"), "");
  EXPECT_NE(check_option_text("", "1"), "");
  EXPECT_NE(check_option_text("a", "1\n"), "");
  EXPECT_EQ(check_option_text("a", "x = y"), "");
}

}  // namespace
}  // namespace kinbench
