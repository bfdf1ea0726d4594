// Native backend options (issue 15, docs/backend-options.md): each backend checks them against
// its own table, writes them in one canonical text, applies them over the settings it derives
// from SolveOptions, and records the settings it runs with; no solve inherits another's.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>

#include "bench/solve.h"
#include "bench/suite.h"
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

// A generated rigid_correction instance of `points` markers (`reduced`: 6 + 3·points
// parameters).
std::shared_ptr<const Instance> rigid(int points) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  return entry.from_json(generate_instance(entry, {{"points", points}}));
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

// Issue 27: a native iteration cap above kinbench's (SolveOptions::max_iterations) does not lift
// it. It is refused up front (check_solver_limits) and, given to solve() anyway, held at
// kinbench's: stewart Table 1 from home needs 20 iterations and more, kinbench allows 1.
TEST_P(EveryBackendOptions, ANativeIterationCapAboveKinbenchsIsHeldAtKinbenchs) {
  const std::map<std::string, std::string> caps = {
      {"ceres", "max_num_iterations"},
      {"ceres:dogleg", "max_num_iterations"},
      {"nlopt", "maxeval"},
      {"nlopt:lbfgs", "maxeval"},
      {"nlopt:cobyla", "maxeval"},
      {"ipopt", "max_iter"},
      {"ipopt:lbfgs", "max_iter"},
      {"tiny", "max_num_iterations"},
      {"gsl", "max_iterations"},
      {"gsl:dogleg", "max_iterations"},
  };
  ASSERT_TRUE(caps.count(GetParam())) << "add the backend's iteration cap to this table";
  const std::string key = caps.at(GetParam());
  SolveOptions options;
  options.max_iterations = 1;
  options.backend_options = {{key, "1000000"}};
  BackendOptions given = options.backend_options;
  ASSERT_EQ(check(GetParam(), &given), "");
  const std::string why = check_solver_limits(GetParam(), given, options);
  // COBYLA's cap, 5·(n + 1)·max_iterations, depends on the size: held in the solve, which says so.
  const bool cobyla = GetParam() == "nlopt:cobyla";
  if (cobyla) {
    EXPECT_EQ(why, "");
  } else {
    EXPECT_NE(why.find("'" + key + "' = '1000000' is above kinbench's"), std::string::npos) << why;
  }
  const Outcome held = solve(*stewart_table1(), GetParam(), "rotvec", options);
  EXPECT_EQ(held.result.status, Status::kMaxIterations) << held.result.reason;
  if (cobyla) {
    EXPECT_NE(held.result.reason.find("kinbench's cap of 35 evaluations for 6 parameters"),
              std::string::npos)
        << held.result.reason;
  }
  // A value within the bound is passed on.
  SolveOptions within = options;
  within.max_iterations = 1000;
  EXPECT_EQ(check_solver_limits(GetParam(), {{key, "1000"}}, within), "");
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

namespace kinbench {
namespace {

// Issue 27: `--option maxtime=0` (NLopt's "no limit") ran 41 s against `--time-limit 1`. A
// native time limit above kinbench's is refused up front and, given to solve() anyway, held at
// kinbench's: each of these solves takes far longer than its limit, and ends `timeout`.
TEST(BackendBounds, ANativeTimeLimitAboveKinbenchsIsHeldAtKinbenchs) {
  struct Case {
    std::string solver, key;
    int points;
    double limit_s;
  };
  const std::vector<Case> cases = {
      {"nlopt:cobyla", "maxtime", 100, 0.05},               // 306 parameters: minutes
      {"ceres", "max_solver_time_in_seconds", 2000, 1e-3},  // 6006: 45 ms
      {"ipopt", "max_cpu_time", 300, 1e-3},                 // 906: 80 ms
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.solver);
    SolveOptions options;
    options.time_limit_s = c.limit_s;
    options.backend_options = {{c.key, "1000000"}};
    BackendOptions given = options.backend_options;
    ASSERT_EQ(check(c.solver, &given), "");
    const std::string why = check_solver_limits(c.solver, given, options);
    EXPECT_NE(why.find("is above kinbench's time limit"), std::string::npos) << why;
    const Outcome o = solve(*rigid(c.points), c.solver, "reduced", options);
    EXPECT_EQ(o.result.status, Status::kTimeout) << o.result.reason << " " << o.result.raw_status;
    // Within the bound, it is passed on.
    SolveOptions within = options;
    within.time_limit_s = 2e6;
    EXPECT_EQ(check_solver_limits(c.solver, given, within), "");
  }
}

// NLopt's 0 is "no limit", for time and evaluations alike: refused, not silently replaced.
TEST(BackendBounds, NloptsNoLimitIsRefused) {
  for (const char* solver : {"nlopt", "nlopt:lbfgs", "nlopt:cobyla"}) {
    for (const char* key : {"maxtime", "maxeval"}) {
      BackendOptions o = {{key, "0"}};
      const std::string why = check(solver, &o), words = key + std::string("' = '0' is NLopt's");
      EXPECT_NE(why.find(words), std::string::npos) << solver << ": " << why;
    }
  }
}

// What one iteration may do or store, threads, debugging aids and settings the algorithm or the
// build cannot use: refused up front, one sentence naming the option.
TEST(BackendBounds, OptionsThatEscapeTheBoundsOrTheBuildAreRefused) {
  const std::vector<std::tuple<std::string, BackendOptions, std::string>> cases = {
      {"ceres", {{"num_threads", "64"}}, "'num_threads' = '64' is outside [1, 1]: one thread"},
      {"ceres", {{"max_num_line_search_step_size_iterations", "100000"}}, "outside [0, 200]"},
      {"ceres", {{"max_num_line_search_direction_restarts", "1000"}}, "outside [0, 100]"},
      {"ceres", {{"max_linear_solver_iterations", "1000000"}}, "outside [0, 5000]"},
      {"ceres", {{"min_linear_solver_iterations", "100000"}}, "outside [0, 5000]"},
      {"ceres", {{"max_num_refinement_iterations", "1000"}}, "outside [0, 100]"},
      {"ceres", {{"check_gradients", "true"}}, "'check_gradients' = 'true' is a debugging aid"},
      // With ITERATIVE_SCHUR, Options::IsValid lets SUBSET through and Ceres aborts the process.
      {"ceres",
       {{"linear_solver_type", "ITERATIVE_SCHUR"}, {"preconditioner_type", "SUBSET"}},
       "'preconditioner_type' = 'SUBSET' needs residual_blocks_for_subset_preconditioner"},
      {"nlopt", {{"vector_storage", "20"}}, "'vector_storage' applies to nlopt:lbfgs only"},
      {"nlopt:cobyla", {{"vector_storage", "20"}}, "applies to nlopt:lbfgs only"},
      {"nlopt:lbfgs", {{"initial_step", "0.5"}}, "'initial_step' applies to nlopt:cobyla only"},
      {"ipopt", {{"linear_solver", "ma57"}}, "MA57 not available"},
      {"ipopt:lbfgs", {{"linear_solver", "pardiso"}}, "Pardiso not available"},
      {"ipopt", {{"linear_solver", "custom"}}, "CUSTOM not available"},
      // Ipopt's loader of MA97 ends the process (exit 1) where libhsl.so is missing: the trial
      // runs in a child, and says so.
      {"ipopt", {{"linear_solver", "ma97"}}, "Ipopt cannot run these options (a trial solve"},
      {"ipopt", {{"nlp_scaling_method", "equilibration-based"}}, "exit code 1"},  // MC19
      {"ipopt", {{"nlp_scaling_method", "user-scaling"}}, "get_scaling_parameters"},
      {"ipopt", {{"warm_start_same_structure", "yes"}}, "Unrecoverable_Exception"},
      {"ipopt", {{"alpha_for_y", "acceptor"}}, "not valid for this line search"},
      {"ipopt", {{"dependency_detector", "ma28"}}, "MA28 not available"},
      {"ipopt", {{"linear_system_scaling", "mc19"}}, "Invalid_Option"},
      {"ipopt", {{"ma57_pivtol", "0.1"}}, "applies to the linear solver ma57"},
      {"ipopt", {{"pardiso_order", "amd"}}, "applies to the linear solver pardiso"},
      {"ipopt", {{"wsmp_iterative", "yes"}}, "applies to the linear solver wsmp"},
      {"ipopt", {{"warm_start_init_point", "yes"}}, "no starting multipliers"},
      {"ipopt", {{"derivative_test", "first-order"}}, "outside the time limit"},
      {"ipopt", {{"jacobian_approximation", "finite-difference-values"}}, "exact Jacobians"},
      {"ipopt", {{"skip_finalize_solution_call", "yes"}}, "finalize_solution"},
      {"ipopt:lbfgs", {{"hessian_approximation", "exact"}}, "use the backend 'ipopt'"},
      {"ipopt", {{"max_soc", "100000"}}, "'max_soc' = '100000' is above 100"},
      {"ipopt", {{"max_refinement_steps", "100000"}}, "is above 100"},
      {"ipopt", {{"quality_function_max_section_steps", "100000"}}, "is above 100"},
      {"ipopt", {{"mumps_mem_percent", "100000"}}, "is above 1000, Ipopt's own default"},
      // Ipopt's registry answers for any prefix; Ipopt reads only its restoration phase's.
      {"ipopt", {{"foo.tol", "1e-6"}}, "unknown Ipopt option 'foo.tol'"},
      {"ipopt", {{"resto.print_level", "5"}}, "kinbench's"},
      {"ipopt", {{"resto.derivative_test", "first-order"}}, "outside the time limit"},
  };
  for (const auto& [solver, given, words] : cases) {
    BackendOptions o = given;
    const std::string why = check(solver, &o);
    EXPECT_NE(why.find(words), std::string::npos)
        << solver << " " << canonical_options(given) << ": '" << why << "'";
  }
  // What the build has, and values within the caps, pass.
  const std::vector<std::pair<std::string, BackendOptions>> fine = {
      {"ipopt", {{"linear_solver", "mumps"}, {"mumps_pivtol", "1e-4"}, {"max_soc", "8"}}},
      {"ipopt", {{"resto.tol", "1e-6"}, {"dependency_detector", "mumps"}}},
      {"ipopt:lbfgs", {{"limited_memory_max_history", "20"}}},
      {"ceres", {{"num_threads", "1"}, {"max_linear_solver_iterations", "1000"}}},
      {"ceres", {{"linear_solver_type", "SPARSE_NORMAL_CHOLESKY"}}},
      {"nlopt:lbfgs", {{"vector_storage", "20"}}},
      {"nlopt:cobyla", {{"initial_step", "0.5"}}},
  };
  for (const auto& [solver, given] : fine) {
    BackendOptions o = given;
    EXPECT_EQ(check(solver, &o), "") << solver << " " << canonical_options(given);
  }
}

// A dense linear solver asked for where the structure chose a sparse one builds the whole
// Jacobian (2000 markers: 12000 × 6006, 577 MB, 3.8 s against a 1 s limit), line-search BFGS a
// dense inverse Hessian: Ceres then declines as the dense backends do.
TEST(BackendBounds, ADenseCeresSolverOnALargeSparseProblemDeclines) {
  SolveOptions options;
  options.time_limit_s = 1.0;
  options.backend_options = {{"linear_solver_type", "DENSE_QR"}};
  const Outcome o = solve(*rigid(2000), "ceres", "reduced", options);
  EXPECT_EQ(o.result.status, Status::kSkipped) << o.result.reason;
  EXPECT_NE(o.result.reason.find("dense"), std::string::npos) << o.result.reason;
  // Line-search BFGS keeps a dense 6006 × 6006 inverse Hessian (7.8 s against 1 s before).
  options.backend_options = {{"minimizer_type", "LINE_SEARCH"},
                             {"line_search_direction_type", "BFGS"}};
  const Outcome bfgs = solve(*rigid(2000), "ceres", "reduced", options);
  EXPECT_EQ(bfgs.result.status, Status::kSkipped) << bfgs.result.reason;
  EXPECT_NE(bfgs.result.reason.find("inverse Hessian"), std::string::npos) << bfgs.result.reason;
  // Without the option, the structure's Schur complement solves it.
  const Outcome free = solve(*rigid(2000), "ceres", "reduced", SolveOptions{});
  EXPECT_EQ(free.result.status, Status::kOk) << free.result.reason;
}

// L-BFGS's stored vectors are held at max(default, 1310720 / n) (option_table.h): NLopt
// allocated and zeroed 2·n·vector_storage doubles before its clock started (906 parameters and
// vector_storage = 100000: 720 MB). Measured in a child process's peak memory.
TEST(BackendBounds, AnLbfgsHistoryCannotExhaustMemory) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator and shadow change peak memory";
#endif
  const auto instance = rigid(300);
  (void)instance->reference();
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    SolveOptions options;
    options.time_limit_s = 30;
    options.backend_options = {{"vector_storage", "100000"}};
    const Outcome o = solve(*instance, "nlopt:lbfgs", "reduced", options);
    _exit(o.result.status == Status::kOk ? 0 : 3);
  }
  int status = 0;
  struct rusage usage {};
  ASSERT_EQ(wait4(pid, &status, 0, &usage), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_LT(usage.ru_maxrss, 200 * 1024) << "peak kB";  // 720 MB before
}

// A suite's solver table that would lift the group's bounds is refused when the suite is read,
// naming the group, the table and the bound.
TEST(BackendBounds, ASuitesSolverTableCannotLiftTheGroupsBounds) {
  const std::string kim =
      std::string(KINBENCH_SOURCE_DIR) + "/problems/circle_fit/instances/kim_output1.json";
  auto doc = [&](const nlohmann::json& options, double group_limit) {
    nlohmann::json group = {
        {"problem", "circle_fit"},
        {"files", {kim}},
        {"solvers", {{{"name", "nlopt"}, {"label", "nlopt:x"}, {"options", options}}}}};
    if (group_limit > 0) group["time_limit_s"] = group_limit;
    return nlohmann::json{{"time_limit_s", 10}, {"max_iterations", 50}, {"group", {group}}};
  };
  const std::vector<std::tuple<nlohmann::json, double, std::string>> refused = {
      {{{"maxtime", 11}}, 0, "'maxtime' = '11' is above kinbench's time limit, 10 s"},
      {{{"maxtime", 3}}, 2, "'maxtime' = '3' is above kinbench's time limit, 2 s"},
      {{{"maxeval", 501}}, 0, "'maxeval' = '501' is above kinbench's evaluation cap, 500"},
      {{{"maxtime", 0}}, 0, "'no limit'"},
  };
  for (const auto& [options, limit, words] : refused) {
    try {
      (void)suite_from_json(doc(options, limit), "s.toml", KINBENCH_SOURCE_DIR);
      ADD_FAILURE() << options.dump() << " was accepted";
    } catch (const SuiteError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("s.toml: group 1"), std::string::npos) << what;
      EXPECT_NE(what.find(words), std::string::npos) << what;
    }
  }
  EXPECT_NO_THROW(
      suite_from_json(doc({{"maxtime", 2}, {"maxeval", 500}}, 2), "s.toml", KINBENCH_SOURCE_DIR));
}

}  // namespace
}  // namespace kinbench
