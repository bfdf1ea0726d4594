// The kinbench CLI end to end: valid solves print one JSON object; every kind of invalid input
// gives exit code 2, one line on stderr naming the file and the fault, nothing on stdout.
#include "cli/cli.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "bench/csv.h"
#include "tests/testing/faulty_solvers.h"
#include "tests/testing/scratch.h"

namespace {

namespace fs = std::filesystem;

using kinbench::testing::CliRun;
using kinbench::testing::slurp;

class Cli : public kinbench::testing::ScratchDirTest {
 protected:
  // Exit code 2, exactly one line on stderr containing the file name and `words`, no stdout.
  void expect_rejected(const std::string& text, const std::string& words,
                       const std::string& problem = "rigid_correction") {
    const fs::path f = write("bad.json", text);
    const CliRun r = run("solve --problem " + problem + " --input " + f.string());
    SCOPED_TRACE(text);
    EXPECT_EQ(r.code, 2);
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(f.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(words), std::string::npos) << r.err;
  }
};

const std::string kTriangle2 = R"("pose2": [[0,0,0],[1,0,0],[0,1,0]])";

TEST_F(Cli, SolvesThePaperCaseAndPrintsOneJsonObject) {
  const CliRun r = run("solve --problem rigid_correction --input " KINBENCH_SOURCE_DIR
                       "/problems/rigid_correction/instances/choo1983_case2.json --solver kabsch");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["solver"], "kabsch");
  EXPECT_EQ(j["formulation"], "closed_form");
  // Choo 1983 Sec. V: the exact optimum of case 2 has Σδ = 0.115532.
  EXPECT_NEAR(j["metrics"]["sum_delta"].get<double>(), 0.115532, 5e-7);
  for (const char* key : {"pose1", "pose2", "R", "t"}) EXPECT_TRUE(j["solution"].contains(key));
  EXPECT_TRUE(j.contains("iterations"));
}

// Issue 28: `solve`'s JSON is the results row's record (bench/record.h): the CSV's columns under
// the same names, in the same order (time_s was solve_time_s in the CSV), status first after
// the row's identity; then metrics, reference and solution.
TEST_F(Cli, SolvesJsonIsTheRowsRecordUnderTheCsvsNames) {
  const CliRun r = run("solve --problem rigid_correction --input " KINBENCH_SOURCE_DIR
                       "/problems/rigid_correction/instances/choo1983_case2.json --solver ceres "
                       "--time-limit 7 --max-iterations 90 --target-gap 1e-4");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::ordered_json::parse(r.out);
  std::vector<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.push_back(k);
  std::vector<std::string> expected;
  for (const auto& c : kinbench::csv_fixed_columns()) {
    if (c != "suite" && c != "trial" && c != "seed" && c != "noise") expected.push_back(c);
  }
  for (const char* extra : {"metrics", "reference", "solution"}) expected.push_back(extra);
  EXPECT_EQ(keys, expected);
  EXPECT_EQ(j["init"], "default");
  EXPECT_EQ(j["repeats"], 1);
  EXPECT_EQ(j["solve_time_min_s"], j["solve_time_s"]);
  EXPECT_EQ(j["time_limit_s"], 7.0);
  EXPECT_EQ(j["max_iterations"], 90);
  EXPECT_EQ(j["target_gap"], 1e-4);
  EXPECT_EQ(j["reference_objective"], j["reference"]["objective"]);
  EXPECT_TRUE(j["reference_certified"].is_boolean());
}

TEST_F(Cli, DefaultFormulationIsOneTheBackendTakes) {
  const CliRun r = run("solve --problem rigid_correction --input " KINBENCH_SOURCE_DIR
                       "/problems/rigid_correction/instances/choo1983_case1.json --solver ceres");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["formulation"], "reduced");
}

// --option passes a backend's native options (docs/backend-options.md): checked, written in
// canonical text beside the result; a bad one is exit 2 with one line naming the option and
// the backend, and nothing on stdout.
TEST_F(Cli, OptionPassesNativeOptionsToTheBackend) {
  const std::string solve = "solve --problem stewart_fk --input " KINBENCH_SOURCE_DIR
                            "/problems/stewart_fk/instances/lee_shim2001_table1.json ";
  const CliRun capped = run(solve + "--solver ipopt --option max_iter=2 --option tol=0.0000001");
  ASSERT_EQ(capped.code, 0) << capped.err;
  const auto j = nlohmann::json::parse(capped.out);
  EXPECT_EQ(j["status"], "max_iterations");
  EXPECT_EQ(j["solver_options"], "max_iter=2;tol=1e-07");
  EXPECT_EQ(j["iterations"], 2);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--solver ipopt --option mu_strategy=fast", "solver 'ipopt': Ipopt option 'mu_strategy'"},
      {"--solver ceres --option no_such=1", "solver 'ceres': unknown Ceres option 'no_such'"},
      {"--solver nlopt --option xtol_rel", "'xtol_rel' is not key=value"},
      {"--solver tiny --option cost_threshold=1 --option cost_threshold=2", "given twice"},
      {"--solver paper --option tol=1", "takes no options"},
  };
  for (const auto& [args, words] : bad) {
    const CliRun r = run(solve + args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find("--option"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(words), std::string::npos) << r.err;
  }
}

// Issue 27: a native option cannot lift kinbench's bounds. `--option maxtime=0` (NLopt's "no
// limit") ran 41 s against --time-limit 1; now it, and every time or iteration option above
// kinbench's, is one line on stderr, exit 2, before any solve. A value within is passed on.
TEST_F(Cli, ANativeOptionCannotLiftKinbenchsBounds) {
  const std::string solve = "solve --problem stewart_fk --input " KINBENCH_SOURCE_DIR
                            "/problems/stewart_fk/instances/lee_shim2001_table1.json ";
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--solver nlopt:cobyla --time-limit 1 --option maxtime=0", "'maxtime' = '0' is NLopt's"},
      {"--solver nlopt --time-limit 1 --option maxtime=1.5", "above kinbench's time limit, 1 s"},
      {"--solver nlopt --max-iterations 5 --option maxeval=51", "evaluation cap, 50"},
      {"--solver ceres --time-limit 1 --option max_solver_time_in_seconds=1e9",
       "'max_solver_time_in_seconds' = '1e+09' is above kinbench's time limit, 1 s"},
      {"--solver ceres --max-iterations 5 --option max_num_iterations=6",
       "above kinbench's iteration cap, 5"},
      {"--solver ipopt --time-limit 1 --option max_cpu_time=2", "above kinbench's time limit"},
      {"--solver ipopt --option resto.max_iter=1001", "'resto.max_iter' = '1001' is above"},
      {"--solver tiny --max-iterations 5 --option max_num_iterations=6", "iteration cap, 5"},
      {"--solver gsl --max-iterations 5 --option max_iterations=6", "iteration cap, 5"},
      {"--solver ceres --option num_threads=8", "one thread per solve"},
      // Build-dependent values: refused before any solve rather than failing every one.
      {"--solver ipopt --option linear_solver=ma57", "MA57 not available"},
      {"--solver ipopt --option linear_solver=ma97", "Ipopt cannot run these options"},
      {"--solver ceres --option linear_solver_type=ITERATIVE_SCHUR "
       "--option preconditioner_type=SUBSET",
       "SUBSET"},
  };
  for (const auto& [args, words] : bad) {
    const CliRun r = run(solve + args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_TRUE(r.out.empty()) << r.out;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find("kinbench: --option: solver '"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(words), std::string::npos) << args << ": " << r.err;
  }
  const CliRun within = run(solve + "--solver nlopt --time-limit 1 --option maxtime=0.5");
  ASSERT_EQ(within.code, 0) << within.err;
  EXPECT_EQ(nlohmann::json::parse(within.out)["solver_options"], "maxtime=0.5");
}

// A suite's solver table is refused up front the same way: exit 2, one line, nothing written.
TEST_F(Cli, ASuitesSolverTableCannotLiftItsBounds) {
  const fs::path suite = write("s.toml", R"(time_limit_s = 1
[[group]]
problem = "stewart_fk"
files = [")" KINBENCH_SOURCE_DIR R"(/problems/stewart_fk/instances/lee_shim2001_table1.json"]
solvers = [{ name = "nlopt", label = "nlopt:forever", options = { maxtime = 0 } }]
)");
  const CliRun r =
      run("run --suite " + suite.string() + " --out " + (dir_ / "out").string() + " --no-progress");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("'maxtime' = '0' is NLopt's 'no limit'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out" / "results.csv"));
}

// Issue 28: `run --suite` honours --repeats, --time-limit, --max-iterations and --target-gap
// as overrides of the suite's values and its groups', records them in meta.json and in the
// suite's hash, and checks the solver tables against the overridden bounds. Before: `run
// --suite paper --repeats 1 --time-limit 1` ran every row with 5 repeats and a 10 s limit.
TEST_F(Cli, RunSuiteOverridesReplaceTheSuitesAndTheGroupsSettings) {
  const std::string table1 =
      KINBENCH_SOURCE_DIR "/problems/stewart_fk/instances/lee_shim2001_table1.json";
  const fs::path suite = write("o.toml", R"(repeats = 2
time_limit_s = 5
[[group]]
problem = "stewart_fk"
repeats = 3
time_limit_s = 4
target_gap = 1e-3
files = [")" + table1 + R"("]
solvers = ["paper", { name = "nlopt", label = "nlopt:short", options = { maxtime = 2 } }]
)");
  const auto run_suite = [&](const std::string& out, const std::string& flags) {
    return run("run --suite " + suite.string() + " --no-progress --out " + (dir_ / out).string() +
               flags);
  };
  const CliRun plain = run_suite("plain", "");
  ASSERT_EQ(plain.code, 0) << plain.err;
  const CliRun over =
      run_suite("over", " --repeats 1 --time-limit 2.5 --max-iterations 50 --target-gap 1e-5");
  ASSERT_EQ(over.code, 0) << over.err;
  const auto meta = [&](const std::string& out) {
    return nlohmann::json::parse(slurp(dir_ / out / "meta.json"));
  };
  const auto m = meta("over");
  EXPECT_EQ(m["repeats"], 1);
  EXPECT_EQ(m["time_limit_s"], 2.5);
  EXPECT_EQ(m["max_iterations"], 50);
  EXPECT_EQ(m["target_gap"], 1e-5);
  EXPECT_EQ(
      m["suite"]["overrides"],
      nlohmann::json(
          {{"repeats", 1}, {"time_limit_s", 2.5}, {"max_iterations", 50}, {"target_gap", 1e-5}}));
  EXPECT_EQ(meta("plain")["suite"]["overrides"], nlohmann::json::object());
  EXPECT_NE(m["suite"]["hash"], meta("plain")["suite"]["hash"]);
  // Every row of the overridden run was timed once; the plain run's rows three times (the
  // group's value).
  for (const auto& [out, repeats] : {std::pair{"over", "1"}, std::pair{"plain", "3"}}) {
    size_t complete = 0;
    const auto records = kinbench::csv_parse(slurp(dir_ / out / "results.csv"), &complete);
    // The header, paper, nlopt:short on cayley and on rotvec.
    ASSERT_EQ(records.size(), 4u) << out;
    const auto& cols = records[0];
    const auto at = std::find(cols.begin(), cols.end(), "repeats") - cols.begin();
    ASSERT_LT(static_cast<size_t>(at), cols.size());
    for (size_t i = 1; i < records.size(); ++i) EXPECT_EQ(records[i][at], repeats) << out;
  }
  // A solver table's option is checked against the overridden bound: maxtime = 2 lifts a 1 s
  // limit (exit 2, one line, nothing written).
  const CliRun lifted = run_suite("lifted", " --time-limit 1");
  EXPECT_EQ(lifted.code, 2) << lifted.err;
  EXPECT_EQ(std::count(lifted.err.begin(), lifted.err.end(), '\n'), 1) << lifted.err;
  EXPECT_NE(lifted.err.find("maxtime"), std::string::npos) << lifted.err;
  EXPECT_FALSE(fs::exists(dir_ / "lifted"));
  // A resume with other overrides is another suite: refused.
  const CliRun resumed = run_suite("over", " --resume --repeats 2");
  EXPECT_EQ(resumed.code, 2) << resumed.err;
}

// Issue 28: `run --suite` selects with --problem, --solver and --instance (globs); a glob that
// selects nothing is refused in one line, as is a flag that cannot apply. Before: --problem and
// --solver with --suite were refused, --instance did not exist.
TEST_F(Cli, RunSuiteSelectsProblemsSolversAndInstances) {
  const std::string out = (dir_ / "sel").string();
  const CliRun r =
      run("run --suite paper --problem 'stewart*' --solver 'paper*' --instance "
          "lee_shim2001_table1 --repeats 1 --no-progress --out " +
          out);
  ASSERT_EQ(r.code, 0) << r.err;
  size_t complete = 0;
  const auto records = kinbench::csv_parse(slurp(fs::path(out) / "results.csv"), &complete);
  ASSERT_GE(records.size(), 3u);  // the header, paper, paper:corrected
  const auto& cols = records[0];
  const auto col = [&](const char* name) {
    return std::find(cols.begin(), cols.end(), name) - cols.begin();
  };
  std::set<std::string> solvers;
  for (size_t i = 1; i < records.size(); ++i) {
    EXPECT_EQ(records[i][col("problem")], "stewart_fk");
    EXPECT_EQ(records[i][col("instance")], "lee_shim2001_table1");
    solvers.insert(records[i][col("solver")]);
  }
  EXPECT_EQ(solvers, (std::set<std::string>{"paper", "paper:corrected"}));
  const auto meta = nlohmann::json::parse(slurp(fs::path(out) / "meta.json"));
  EXPECT_EQ(meta["suite"]["filters"], nlohmann::json({{"problem", {"stewart*"}},
                                                      {"solver", {"paper*"}},
                                                      {"instance", {"lee_shim2001_table1"}}}));
  for (const auto& [args, words] : std::vector<std::pair<std::string, std::string>>{
           {"--suite paper --solver cerse", "--solver: 'cerse' selects nothing of "},
           {"--suite paper --instance nothing_like_it", "--instance: 'nothing_like_it' selects"},
           {"--suite paper --input x.json", "--input: applies to an ad hoc run"},
           {"--problem rigid_correction --input x.json --instance a", "--instance: selects"},
           {"--problem rigid_correction --problem circle_fit --input x.json",
            "--problem: an ad hoc run is of one problem"}}) {
    const CliRun bad = run("run " + args + " --no-progress --out " + (dir_ / "bad").string());
    EXPECT_EQ(bad.code, 2) << args << ": " << bad.err;
    EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << bad.err;
    EXPECT_NE(bad.err.find(words), std::string::npos) << args << ": " << bad.err;
    EXPECT_FALSE(fs::exists(dir_ / "bad")) << args;
  }
}

// Issue 28: meta.json accumulates a run's sessions. Before: a --resume that had nothing left to
// do overwrote meta.json, and the report's header said "0 rows, wall time 0.195 s".
TEST_F(Cli, AResumeAppendsItsSessionToMetaJson) {
  const std::string args =
      "run --problem rigid_correction --solver kabsch --solver paper --repeats 1 --no-progress "
      "--input " KINBENCH_SOURCE_DIR
      "/problems/rigid_correction/instances/choo1983_case1.json --out " +
      (dir_ / "out").string();
  ASSERT_EQ(run(args).code, 0);
  const CliRun again = run(args + " --resume");
  ASSERT_EQ(again.code, 0) << again.err;
  const auto meta = nlohmann::json::parse(slurp(dir_ / "out" / "meta.json"));
  ASSERT_TRUE(meta["sessions"].is_array()) << meta.dump();
  ASSERT_EQ(meta["sessions"].size(), 2u);
  EXPECT_EQ(meta["sessions"][0]["rows_written"], 2);
  EXPECT_EQ(meta["sessions"][1]["rows_written"], 0);
  EXPECT_EQ(meta["sessions"][1]["status"], "complete");
  EXPECT_EQ(meta["totals"]["sessions"], 2);
  EXPECT_EQ(meta["totals"]["rows_written"], 2);
  EXPECT_EQ(meta["csv_rows"], 2);
  EXPECT_DOUBLE_EQ(meta["totals"]["wall_time_s"].get<double>(),
                   meta["sessions"][0]["wall_time_s"].get<double>() +
                       meta["sessions"][1]["wall_time_s"].get<double>());
  EXPECT_EQ(meta["rows_written"], 0);  // the last session's own count, as before
}

// `kinbench solve` runs its solve in a forked worker under `run`'s watchdog (issue 27): a hang
// is stopped at the time limit plus 5 s and printed as status `timeout`, a crash as `crash`, in
// the JSON of every solve, exit 0. cli_main in a child process, with the test's faulty backends
// registered (the kinbench binary has none).
class CliWatchdog : public kinbench::testing::ScratchDirTest {
 protected:
  CliRun run_in_process(const std::vector<std::string>& args) {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    std::fflush(nullptr);
    const pid_t pid = fork();
    if (pid == 0) {
      if (!std::freopen(out.c_str(), "w", stdout) || !std::freopen(err.c_str(), "w", stderr)) {
        _exit(99);
      }
      kinbench::testing::register_faulty_solvers();
      std::vector<std::string> words = {"kinbench"};
      words.insert(words.end(), args.begin(), args.end());
      std::vector<char*> argv;
      for (auto& w : words) argv.push_back(w.data());
      argv.push_back(nullptr);
      const int code = kinbench::cli_main(static_cast<int>(words.size()), argv.data());
      std::fflush(nullptr);
      _exit(code);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }
  std::vector<std::string> solve(const std::string& solver) const {
    return {"solve",
            "--problem",
            "rigid_correction",
            "--input",
            KINBENCH_SOURCE_DIR "/problems/rigid_correction/instances/choo1983_case1.json",
            "--solver",
            solver,
            "--formulation",
            "reduced",
            "--time-limit",
            "0.2"};
  }
};

TEST_F(CliWatchdog, AHangingOrCrashingSolveIsAResultInTheSameJson) {
  const CliRun ok = run_in_process(solve("ceres"));
  ASSERT_EQ(ok.code, 0) << ok.err;
  const auto normal = nlohmann::json::parse(ok.out);
  EXPECT_EQ(normal["status"], "ok");
  for (const auto& [solver, status, words] :
       std::vector<std::tuple<std::string, std::string, std::string>>{
           {"test:hang", "timeout", "outran the watchdog (5.2 s"},
           {"test:crash", "crash", "the worker died of signal"}}) {
    SCOPED_TRACE(solver);
    const CliRun r = run_in_process(solve(solver));
    ASSERT_EQ(r.code, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["status"], status);
    EXPECT_NE(j["reason"].get<std::string>().find(words), std::string::npos) << j["reason"];
    EXPECT_EQ(j["solver"], solver);
    EXPECT_EQ(j["formulation"], "reduced");
    EXPECT_EQ(j["problem"], "rigid_correction");
    // The instance's reference, computed before the solve ran out, stays in the answer.
    ASSERT_TRUE(j["reference"].is_object()) << r.out;
    EXPECT_EQ(j["reference"]["objective"], normal["reference"]["objective"]);
    // The same keys as any solve's.
    std::vector<std::string> keys, normal_keys;
    for (const auto& [k, v] : j.items()) keys.push_back(k);
    for (const auto& [k, v] : normal.items()) normal_keys.push_back(k);
    EXPECT_EQ(keys, normal_keys);
  }
}

TEST_F(Cli, ASkippedSolveIsAResultNotAnError) {
  const CliRun r = run("solve --problem rigid_correction --input " KINBENCH_SOURCE_DIR
                       "/problems/rigid_correction/instances/choo1983_case1.json --solver ceres "
                       "--formulation constrained");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["status"], "skipped");
}

TEST_F(Cli, MalformedJson) { expect_rejected(R"({"pose1": [[1,2,3],)", "malformed JSON"); }

TEST_F(Cli, NotAnObject) { expect_rejected("[1, 2, 3]", "not a JSON object"); }

TEST_F(Cli, NonNumber) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,"x",0],[0,1,0]], )" + kTriangle2 + "}",
                  "\"pose1\"[1][1] is not a number");
}

TEST_F(Cli, NaNLiteral) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,NaN,0],[0,1,0]], )" + kTriangle2 + "}",
                  "malformed JSON");
}

TEST_F(Cli, InfinityLiteral) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,Infinity,0],[0,1,0]], )" + kTriangle2 + "}",
                  "malformed JSON");
}

TEST_F(Cli, Overflow) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,1e400,0],[0,1,0]], )" + kTriangle2 + "}", "overflow");
}

TEST_F(Cli, MismatchedCounts) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]], )" + kTriangle2 + "}",
                  "\"pose1\" has 4 points but \"pose2\" has 3");
}

TEST_F(Cli, FewerThanThreePoints) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,0,0]], "pose2": [[0,0,0],[1,0,0]]})",
                  "at least 3 points");
}

TEST_F(Cli, AllPointsCoincident) {
  expect_rejected(R"({"pose1": [[1,2,3],[1,2,3],[1,2,3]], )" + kTriangle2 + "}",
                  "all points of pose1 coincide");
}

// Coincident to within rounding of large coordinates is coincident too (relative threshold).
TEST_F(Cli, CoincidentUpToRoundingAtLargeCoordinates) {
  expect_rejected(R"({"pose1": [[1e9,0,0],[1e9,1e-9,0],[1e9,0,1e-9]], )" + kTriangle2 + "}",
                  "coincide");
}

TEST_F(Cli, MissingKey) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,0,0],[0,1,0]]})", "missing key \"pose2\"");
}

TEST_F(Cli, PointWithTwoCoordinates) {
  expect_rejected(R"({"pose1": [[0,0,0],[1,0],[0,1,0]], )" + kTriangle2 + "}",
                  "\"pose1\"[1] is not a point");
}

TEST_F(Cli, WrongProblemTag) {
  expect_rejected(
      R"({"problem": "circle_fit", "pose1": [[0,0,0],[1,0,0],[0,1,0]], )" + kTriangle2 + "}",
      "expected \"rigid_correction\"");
}

TEST_F(Cli, HugeCoordinatesWhoseSquaresOverflow) {
  expect_rejected(R"({"pose1": [[0,0,0],[1e200,0,0],[0,1,0]], )" + kTriangle2 + "}",
                  "beyond 1e100 are not supported");
}

TEST_F(Cli, APoseCollapsedRelativeToTheOther) {
  expect_rejected(
      R"({"pose1": [[0,0,0],[1e-10,0,0],[0,1e-10,0]], "pose2": [[0,0,0],[1,0,0],[0,1,0]]})",
      "all points of pose1 coincide");
}

// Command-line faults: one line on stderr, exit code 2, nothing on stdout.
TEST_F(Cli, CommandLineFaultsAreOneLineAndExitTwo) {
  const fs::path f =
      write("ok.json", R"({"pose1": [[0,0,0],[1,0,0],[0,1,0]], )" + kTriangle2 + "}");
  const std::string in = " --input " + f.string();
  for (const std::string& args :
       {std::string("solve --problem rigid_correction"),             // no --input
        "solve --problem rigid_correction --bogus 1" + in,           // unknown option
        "solve --problem rigid_correction --max-iterations 0" + in,  // out of range
        "solve --problem rigid_correction --time-limit nan" + in,    // NaN
        "solve --problem rigid_correction --target-gap nan" + in,
        "solve --problem rigid_correction --target-gap -1" + in,
        "solve --problem rigid_correction --solver paper --formulation reduced" + in,
        "solve --problem rigid_correction --formulation sideways --solver ceres" + in,
        std::string("list --problem nosuch"),
        std::string("generate --problem rigid_correction --set points=2"),
        std::string("generate --problem rigid_correction --set rotation_deg=inf"),
        std::string("check-backend no-such-backend"),
        std::string("check-backend ceres --problem nosuch"),
        std::string("check-backend ceres --time-limit 0"), std::string("check-backend"),
        std::string("")}) {
    const CliRun r = run(args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_TRUE(r.out.empty()) << args << ": " << r.out;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("kinbench: ", 0), 0u) << args << ": " << r.err;
  }
}

// `kinbench check-backend`: the conformance table (bench/conformance.h), one line per check,
// then the counts; exit 0 when none failed.
TEST_F(Cli, CheckBackendPrintsATableOfChecks) {
  const CliRun r = run("check-backend ceres --problem rigid_correction");
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(r.out.rfind("verdict ", 0), 0u) << r.out;
  for (const char* check : {"reaches-reference", "optimal-start", "iteration-cap", "time-limit",
                            "trace", "wrong-size-guess", "declines", "model:throws"}) {
    EXPECT_NE(r.out.find(check), std::string::npos) << check;
  }
  EXPECT_NE(r.out.find("rigid_correction/reduced"), std::string::npos);
  EXPECT_EQ(r.out.find("circle_fit/"), std::string::npos) << "--problem filters";
  EXPECT_NE(r.out.find("ceres: "), std::string::npos);
  EXPECT_NE(r.out.find(" 0 failed"), std::string::npos) << r.out;
}

TEST_F(Cli, RunRejectsAnOutputThatIsAFile) {
  const fs::path file = write("a_file", "x");
  const CliRun r = run("run --problem rigid_correction --solver kabsch --input " KINBENCH_SOURCE_DIR
                       "/problems/rigid_correction/instances/choo1983_case1.json --out " +
                       file.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("cannot create the output directory"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

// Issue 13: `--shard 1/1` wrote results.csv, which the merge glob results.shard-*-of-N.csv of
// docs/cluster.md missed. A sharded run is named as a shard for every N; only a run without
// --shard writes results.csv.
TEST_F(Cli, AShardOfOneIsNamedAsAShard) {
  const std::string run_args =
      "run --problem rigid_correction --solver kabsch --repeats 1 --no-progress "
      "--input " KINBENCH_SOURCE_DIR
      "/problems/rigid_correction/instances/choo1983_case1.json --out ";
  const fs::path sharded = dir_ / "sharded", whole = dir_ / "whole";
  ASSERT_EQ(run(run_args + sharded.string() + " --shard 1/1").code, 0);
  EXPECT_TRUE(fs::exists(sharded / "results.shard-1-of-1.csv"));
  EXPECT_TRUE(fs::exists(sharded / "meta.shard-1-of-1.json"));
  EXPECT_FALSE(fs::exists(sharded / "results.csv"));
  ASSERT_EQ(run(run_args + whole.string()).code, 0);
  EXPECT_TRUE(fs::exists(whole / "results.csv"));
  EXPECT_TRUE(fs::exists(whole / "meta.json"));
}

TEST_F(Cli, GenerateWritesAnInstanceTheSolverReads) {
  const CliRun g =
      run("generate --problem rigid_correction --set points=7 --set noise=0 --set seed=5");
  ASSERT_EQ(g.code, 0) << g.err;
  const fs::path f = write("gen.json", g.out);
  const CliRun r = run("solve --problem rigid_correction --solver kabsch --input " + f.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto truth = nlohmann::json::parse(g.out)["truth"];
  // Noise-free: kabsch recovers the generator's motion to rounding.
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(j["solution"]["t"][i].get<double>(), truth["t"][i].get<double>(), 1e-12);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(j["solution"]["R"][i][k].get<double>(), truth["R"][i][k].get<double>(), 1e-12);
    }
  }
}

// The verdict through the CLI: `reference` is printed, `--target-gap` moves the verdict of the
// same answer (Choo's case 1: objective gap 2.9e-5), and the backend's claim stays in
// raw_status.
TEST_F(Cli, SolvePrintsTheReferenceAndTheTargetGapMovesTheVerdict) {
  const std::string in =
      " --input " KINBENCH_SOURCE_DIR "/problems/rigid_correction/instances/choo1983_case1.json";
  CliRun r = run("solve --problem rigid_correction" + in);
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "inaccurate");
  EXPECT_EQ(j["raw_status"], "closed form");
  EXPECT_EQ(j["reference"]["method"], "kabsch");
  EXPECT_TRUE(j["reference"]["certified"].get<bool>());
  EXPECT_EQ(j["reference"]["x"].size(), 6u);
  EXPECT_NEAR(j["metrics"]["objective_gap"].get<double>(), 2.91e-5, 1e-7);
  EXPECT_EQ(j["metrics"]["feasible"], 1.0);
  r = run("solve --problem rigid_correction --target-gap 1e-4" + in);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["status"], "ok");
}

// `generate` writes the reference it computed; reading the file back checks it, and a file
// whose reference does not match its x is unusable input.
TEST_F(Cli, GeneratedReferencesAreCheckedWhenReadBack) {
  const CliRun g =
      run("generate --problem circle_fit --set points=7 --set noise=0.05 --set seed=3");
  ASSERT_EQ(g.code, 0) << g.err;
  auto doc = nlohmann::json::parse(g.out);
  ASSERT_TRUE(doc.contains("reference"));
  EXPECT_FALSE(doc["reference"]["certified"].get<bool>());  // noisy: best of the starts
  EXPECT_EQ(doc["reference"]["x"].size(), 7u);
  const CliRun r = run("solve --problem circle_fit --solver ceres --input " +
                       write("gen.json", doc.dump()).string());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "ok") << j["reason"];
  EXPECT_EQ(j["reference"]["objective"], doc["reference"]["objective"]);
  doc["reference"]["objective"] = 2.0 * doc["reference"]["objective"].get<double>();
  expect_rejected(doc.dump(), "\"reference\".\"objective\" is", "circle_fit");
  doc["reference"] = {{"objective", 1.0}, {"x", {1, 2, 3}}};
  expect_rejected(doc.dump(), "\"reference\".\"x\" must hold 7 numbers", "circle_fit");
}

// circle_fit: the invalid and degenerate inputs of issue #3.
TEST_F(Cli, CircleFitRejectsDegenerateInput) {
  const struct {
    const char* doc;
    const char* words;
  } cases[] = {
      {R"({"points": [[0,0,0],[1,1,0]]})", "at least 3 points"},
      {R"({"points": [[1,0,0],[0,1,0],[1,0,0]]})", "start and end coincide"},
      {R"({"points": [[0,0,0],[1,1,1],[2,2,2],[3,3,3]]})", "collinear"},
      {R"({"points": [[1,0,0],[0,1,0],[0,1,0],[-1,0,0]]})", "points 1 and 2 coincide"},
      {R"({"points": [[1,0,0],[0,NaN,0],[-1,0,0]]})", "malformed JSON"},
      {R"({"points": [[1,0,0],[0,1e999,0],[-1,0,0]]})", "overflow"},
      {R"({"points": [[1,0,0],[0,1,0],[-1,0,0]], "step": -1})", "\"step\" must be positive"},
      {R"({"points": [[1,0,0],[0,1,0],[-1,0,0]], "step": "fine"})", "\"step\" is not a number"},
      {R"({"points": [[1,0,0],[0,1],[-1,0,0]]})", "\"points\"[1] is not a point"},
      {R"({"problem": "stewart_fk", "points": [[1,0,0],[0,1,0],[-1,0,0]]})",
       "expected \"circle_fit\""},
  };
  for (const auto& c : cases) expect_rejected(c.doc, c.words, "circle_fit");
  // "Coincide" is relative to the coordinates' magnitude (docs/instances.md): a radius of 1e-4
  // at 1e8 is below 1e-12 of it, so its points coincide; a radius of 1e-2 there is a circle.
  expect_rejected(R"({"points": [[100000000.0001,1e8,0],[1e8,100000000.0001,0],
                  [99999999.9999,1e8,0]]})",
                  "all points coincide", "circle_fit");
  const fs::path f = write("ok.json", R"({"points": [[100000000.01,1e8,0],[1e8,100000000.01,0],
                           [99999999.99,1e8,0]]})");
  EXPECT_EQ(run("solve --problem circle_fit --solver direct --input " + f.string()).code, 0);
}

// The degeneracy verdicts are relative: the same nearly-collinear points at 1e-6 and 1e6 get
// the same verdict.
TEST_F(Cli, CircleFitVerdictsDoNotDependOnUnits) {
  for (double s : {1e-6, 1.0, 1e6}) {
    for (double bulge : {1e-12, 1e-3}) {  // collinear to rounding, then a real (flat) arc
      std::ostringstream doc;
      doc.precision(17);
      doc << "{\"points\": [[0,0,0],[" << s << "," << bulge * s << ",0],[" << 2 * s << ",0,0]]}";
      const fs::path f = write("scaled_circle.json", doc.str());
      const CliRun r = run("solve --problem circle_fit --solver direct --input " + f.string());
      EXPECT_EQ(r.code, bulge < 1e-9 ? 2 : 0) << "scale " << s << " bulge " << bulge << r.err;
    }
  }
}

TEST_F(Cli, CircleFitStepOptionSetsThePathSpacing) {
  const std::string input =
      " --input " KINBENCH_SOURCE_DIR "/problems/circle_fit/instances/arc120_n9_noise.json";
  const CliRun r = run("solve --problem circle_fit --solver direct --step 0.1" + input);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const double length = j["solution"]["radius"].get<double>() *
                        j["solution"]["sweep_deg"].get<double>() * M_PI / 180.0;
  EXPECT_EQ(j["solution"]["path"].size(), static_cast<size_t>(std::ceil(length / 0.1)) + 1);
  EXPECT_EQ(run("solve --problem circle_fit --step -1" + input).code, 2);
  EXPECT_EQ(run("solve --problem rigid_correction --step 1 --input " KINBENCH_SOURCE_DIR
                "/problems/rigid_correction/instances/choo1983_case1.json")
                .code,
            2);
}

// stewart_fk: invalid, inconsistent and degenerate input (issue #4).
TEST_F(Cli, StewartRejectsInvalidInput) {
  const std::string base = R"("base": [[0,0,0],[6,0,0],[6,3,0],[5,6,0],[0,6,0],[-2,4,0],[2,3,0]])";
  const std::string platform =
      R"("platform": [[0,0,0],[4,0,0],[5,2,0],[4,5,0],[1,5,0],[-1,2,0],[2,2,0]])";
  const std::string lengths = R"("lengths": [10.2, 13.9, 15.4, 17.2, 15.6, 12.6, 12.4])";
  const struct {
    std::string doc;
    const char* words;
  } cases[] = {
      {"{" + base + "," + platform + R"(, "lengths": [10, 13, 15, 17, 15, -12, 12]})",
       "\"lengths\"[5] must be positive"},
      {"{" + base + "," + platform + R"(, "lengths": [10, 13, 15, 17, 15, 0, 12]})",
       "must be positive"},
      {"{" + base + "," + platform + R"(, "lengths": [10, 13, 15, 17, 15, 12]})", "must hold 7"},
      {"{" + base + "," + platform + R"(, "lengths": [10, 13, NaN, 17, 15, 12, 12]})",
       "malformed JSON"},
      {R"({"base": [[0,0,0],[6,0,0],[6,3,0],[5,6,0],[0,6,0],[-2,4,0]], )" + platform + "," +
           lengths + "}",
       "\"base\" has 6 joints, expected 7"},
      {R"({"base": [[0,0,0],[6,0,0],[6,3,0.5],[5,6,0],[0,6,0],[-2,4,0],[2,3,0]], )" + platform +
           "," + lengths + "}",
       "joint 3 of \"base\" is off the plane z = 0"},
      {"{" + base +
           R"(, "platform": [[0,0,0],[4,0,0],[4,0,0],[4,5,0],[1,5,0],[-1,2,0],[2,2,0]], )" +
           lengths + "}",
       "joints 2 and 3 of \"platform\" coincide"},
      {"{" + base + "," + platform + "}", "missing key \"lengths\""},
  };
  for (const auto& c : cases) expect_rejected(c.doc, c.words, "stewart_fk");
}

TEST_F(Cli, StewartSolvesThePaperInstanceAndTakesAnInitialGuessKind) {
  const std::string input =
      " --input " KINBENCH_SOURCE_DIR "/problems/stewart_fk/instances/lee_shim2001_table1.json";
  CliRun r = run("solve --problem stewart_fk" + input);
  ASSERT_EQ(r.code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["solver"], "paper");
  // Sec. 4: p = [1, 2, 10].
  EXPECT_NEAR(j["solution"]["p"][2].get<double>(), 10.0, 1e-9);
  r = run("solve --problem stewart_fk --solver ceres --init truth-perturbed" + input);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["status"], "ok");
  EXPECT_EQ(run("solve --problem stewart_fk --solver ceres --init sideways" + input).code, 2);
  EXPECT_EQ(run("solve --problem stewart_fk --solver paper --init home" + input).code, 2);
}

// `kinbench compare` is analysis/compare.py with the same arguments and its exit code
// (issue 29, item 4): two copies of the analysis fixture (2 instances x 3 configurations).
TEST_F(Cli, CompareRunsCompareDotPyAndReturnsItsExitCode) {
  const std::string fixture = slurp(KINBENCH_SOURCE_DIR "/analysis/tests/fixture/results.csv");
  ASSERT_FALSE(fixture.empty());
  fs::create_directories(dir_ / "old");
  fs::create_directories(dir_ / "new");
  write("old/results.csv", fixture);
  write("new/results.csv", fixture);
  const std::string runs = (dir_ / "old").string() + " " + (dir_ / "new").string();
  CliRun r = run("compare " + runs + " --time-ratio 1.5");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("6 rows in both runs; 0 only in the old run, 0 only in the new run"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.err.find("compare.py: no regression"), std::string::npos) << r.err;
  // kabsch's first row ok -> wrong_solution: a status regression, exit 1.
  std::string changed = fixture;
  const std::string ok = "kabsch,,0,1,0.01,none,ok,";
  ASSERT_NE(changed.find(ok), std::string::npos);
  changed.replace(changed.find(ok), ok.size(), "kabsch,,0,1,0.01,none,wrong_solution,");
  write("new/results.csv", changed);
  r = run("compare " + runs);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.out.find("ok \u2192 wrong_solution"), std::string::npos) << r.out;
  // Unusable input and a bad option: compare.py's one line, exit 2.
  r = run("compare " + (dir_ / "old").string() + " " + (dir_ / "missing").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("missing"), std::string::npos) << r.err;
  r = run("compare " + runs + " --time-ratio 0.5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--time-ratio"), std::string::npos) << r.err;
  // Installed, the program's own <prefix>/share/kinbench/analysis/compare.py is run.
  fs::create_directories(dir_ / "prefix/bin");
  fs::create_directories(dir_ / "prefix/share/kinbench/analysis");
  fs::copy_file(KINBENCH_CLI, dir_ / "prefix/bin/kinbench");
  write("prefix/share/kinbench/analysis/compare.py",
        "import sys\nprint('installed', *sys.argv[1:])\nsys.exit(3)\n");
  const std::string out = (dir_ / "out").string();
  const int status = std::system(
      ((dir_ / "prefix/bin/kinbench").string() + " compare a b --seed 1 >" + out + " 2>&1")
          .c_str());
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 3);
  EXPECT_EQ(slurp(out), "installed a b --seed 1\n");
}

TEST_F(Cli, MissingFile) {
  const CliRun r = run("solve --problem rigid_correction --input " + (dir_ / "nope.json").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("cannot open"), std::string::npos);
}

TEST_F(Cli, UnknownSolverAndProblem) {
  const fs::path f =
      write("ok.json", R"({"pose1": [[0,0,0],[1,0,0],[0,1,0]], )" + kTriangle2 + "}");
  CliRun r = run("solve --problem rigid_correction --input " + f.string() + " --solver magic");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown solver 'magic'"), std::string::npos) << r.err;
  r = run("solve --problem nonsense --input " + f.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown problem"), std::string::npos) << r.err;
}

// Tiny and huge bodies are valid, and the answer scales with them: Σδ / s is the same at
// s = 1e-6, 1 and 1e6 (to 1e-9 relative: the solvers' tolerances, not the units, set it).
TEST_F(Cli, ScaledInstancesGiveTheSameRelativeResult) {
  for (const char* solver : {"paper", "kabsch", "ceres", "ipopt"}) {
    double reference = 0.0;
    for (double s : {1.0, 1e-6, 1e6}) {
      std::ostringstream doc;
      doc.precision(17);
      doc << R"({"pose1": [[0,0,0],[)" << s << ",0,0],[0," << s << R"(,0]], "pose2": [[0,0,0],[)"
          << 1.01 * s << ",0,0],[0," << 0.99 * s << ",0]]}";
      const fs::path f = write("scaled.json", doc.str());
      const CliRun r = run("solve --problem rigid_correction --solver " + std::string(solver) +
                           " --input " + f.string());
      ASSERT_EQ(r.code, 0) << r.err;
      const auto j = nlohmann::json::parse(r.out);
      // Choo's linearised closed form is 4.2e-6 above the optimum on this triangle, at every
      // scale: the same verdict everywhere.
      EXPECT_EQ(j["status"], std::string(solver) == "paper" ? "inaccurate" : "ok")
          << solver << " at scale " << s << ": " << j["reason"];
      EXPECT_TRUE(j["reference"]["certified"].get<bool>());
      const double relative = j["metrics"]["sum_delta"].get<double>() / s;
      if (s == 1.0) {
        reference = relative;
        EXPECT_GT(reference, 0.0);
      } else {
        EXPECT_NEAR(relative, reference, 1e-9 * reference) << solver << " at scale " << s;
      }
    }
  }
}

TEST_F(Cli, RunWritesTheCsvWithTheFixedColumnsFirst) {
  const fs::path csv = dir_ / "out" / "results.csv";
  const CliRun r =
      run("run --problem rigid_correction --repeats 1 --solver kabsch --solver ceres "
          "--no-progress --input " KINBENCH_SOURCE_DIR
          "/problems/rigid_correction/instances/choo1983_case1.json --out " +
          (dir_ / "out").string());
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream lines(slurp(csv));
  std::string header, row;
  std::getline(lines, header);
  EXPECT_EQ(header,
            "suite,problem,instance,formulation,solver,solver_options,trial,seed,noise,init,status,"
            "reason,raw_status,"
            "iterations,evaluations,jacobian_evaluations,setup_time_s,solve_time_s,solve_time_min_"
            "s,solve_time_q1_s,solve_time_q3_s,solve_time_max_s,solve_times_s,repeats,objective,"
            "reference_objective,reference_certified,reference_hits,objective_floor,target_gap,"
            "time_limit_s,max_iterations,param_points,param_size,param_"
            "rotation_deg,param_translation,"
            "metric_objective_gap,metric_feasible,metric_sum_delta,metric_f0,"
            "metric_max_distance_mismatch,metric_point_error,metric_rotation_error_deg");
  int rows = 0;
  while (std::getline(lines, row)) ++rows;
  EXPECT_EQ(rows, 2);  // kabsch; ceres on reduced (it takes no equalities: no constrained row)
  EXPECT_TRUE(fs::exists(dir_ / "out" / "meta.json"));
  // The CLI records its own library (CLI11) beside the harness's; no caller set.
  const auto meta = nlohmann::json::parse(slurp(dir_ / "out" / "meta.json"));
  EXPECT_FALSE(meta["versions"].value("cli11", "").empty()) << meta["versions"];
  EXPECT_TRUE(meta["caller"].is_null());
  // A second run into the same directory does not clobber it.
  const CliRun again = run(
      "run --problem rigid_correction --solver kabsch --no-progress --input " KINBENCH_SOURCE_DIR
      "/problems/rigid_correction/instances/choo1983_case1.json --out " +
      (dir_ / "out").string());
  EXPECT_EQ(again.code, 2);
  EXPECT_NE(again.err.find("--resume"), std::string::npos) << again.err;
}

// Issue 27: what an error line says about unusable input, whatever its size or depth.
class CliInput : public Cli {
 protected:
  // Exit 2, one line on stderr starting "kinbench: ", nothing on stdout, the line short.
  void expect_one_short_line(const CliRun& r, const std::string& words, const std::string& what) {
    SCOPED_TRACE(what);
    EXPECT_EQ(r.code, 2) << r.err.substr(0, 300);
    EXPECT_TRUE(r.out.empty()) << r.out.substr(0, 300);
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err.substr(0, 300);
    EXPECT_EQ(r.err.rfind("kinbench: ", 0), 0u) << r.err.substr(0, 300);
    EXPECT_LT(r.err.size(), 600u) << r.err.substr(0, 300);
    EXPECT_NE(r.err.find(words), std::string::npos) << r.err.substr(0, 300);
  }
  const std::string case1_ =
      KINBENCH_SOURCE_DIR "/problems/rigid_correction/instances/choo1983_case1.json";
  std::string kabsch_run(const std::string& out) {
    return "run --problem rigid_correction --solver kabsch --repeats 1 --no-progress --input " +
           case1_ + " --out " + (dir_ / out).string();
  }
};

// JSON nested 100,000 deep (200 KB) killed solve and run with SIGSEGV: printing or copying it
// recursed. Every JSON kinbench reads is refused past 64 levels before it is built: instance
// files (solve, run), JSON suites, the meta.json beside --resume and a shard's for merge.
TEST_F(CliInput, JsonNestedDeeperThan64IsRefusedBeforeItIsBuilt) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  const fs::path instance = write("deep.json", R"({"problem": )" + deep + "}");
  expect_one_short_line(run("solve --problem rigid_correction --input " + instance.string()),
                        "nested deeper than 64", "solve");
  expect_one_short_line(run("run --problem rigid_correction --no-progress --input " +
                            instance.string() + " --out " + (dir_ / "o1").string()),
                        "nested deeper than 64", "run");
  const fs::path suite = write("deep_suite.json", R"({"name": )" + deep + R"(, "group": []})");
  expect_one_short_line(run("run --suite " + suite.string() + " --out " + (dir_ / "o2").string()),
                        "nested deeper than 64", "a JSON suite");
  // 64 levels are still JSON: the fault is then the value's, not the depth's.
  const fs::path deep64 =
      write("deep64.json", R"({"problem": )" + std::string(63, '[') + std::string(63, ']') + "}");
  const CliRun r64 = run("solve --problem rigid_correction --input " + deep64.string());
  EXPECT_EQ(r64.err.find("nested deeper"), std::string::npos) << r64.err;
  expect_one_short_line(r64, "\"problem\" is [[[", "64 levels");

  // A key of the meta.json beside --resume.
  ASSERT_EQ(run(kabsch_run("r")).code, 0);
  const fs::path meta = dir_ / "r" / "meta.json";
  std::string text = slurp(meta);
  text.insert(text.find('{') + 1, R"("deep": )" + deep + ",");
  write("r/meta.json", text);
  expect_one_short_line(run(kabsch_run("r") + " --resume"), "nested deeper than 64", "--resume");

  // A shard's meta file for merge --require-complete.
  for (const char* k : {"1", "2"}) ASSERT_EQ(run(kabsch_run("s") + " --shard " + k + "/2").code, 0);
  const fs::path shard_meta = dir_ / "s" / "meta.shard-1-of-2.json";
  text = slurp(shard_meta);
  text.insert(text.find('{') + 1, R"("shard_extra": )" + deep + ",");
  write("s/meta.shard-1-of-2.json", text);
  expect_one_short_line(
      run("merge --require-complete " + (dir_ / "s").string() + "/results.shard-1-of-2.csv " +
          (dir_ / "s").string() + "/results.shard-2-of-2.csv"),
      "nested deeper than 64", "merge");
}

// A 3 MB value was echoed whole into one error line. Every quoted value is an excerpt of 80
// characters with an ellipsis: JSON values and tokens, TOML keys, CLI values, CSV cells.
TEST_F(CliInput, EchoedValuesAreExcerptsOf80Characters) {
  const std::string big(3000000, 'x');
  const std::string solve = "solve --problem rigid_correction --input ";
  expect_one_short_line(run(solve + write("v.json", R"({"problem": ")" + big + "\"}").string()),
                        "\"" + std::string(80, 'x') + "\u2026\"", "a JSON value");
  expect_one_short_line(run(solve + write("s.json", R"({"pose1": ")" + big).string()),
                        "missing closing quote", "an unterminated string");
  expect_one_short_line(
      run(solve + write("n.json", R"({"pose1": 1)" + std::string(3000000, '0') + "e400}").string()),
      "number overflow", "an overflowing number");
  expect_one_short_line(
      run(solve + write("k.json", "{\"" + big + "\": 1, \"" + big + "\": 2}").string()),
      "appears twice", "a key twice");
  // A suite's unknown key, and a CSV cell resume reads back.
  const fs::path suite = write("big.toml", "[[group]]\nproblem = \"rigid_correction\"\n" +
                                               std::string(200000, 'k') + " = 1\n");
  expect_one_short_line(run("run --suite " + suite.string() + " --out " + (dir_ / "o").string()),
                        "unknown key '" + std::string(80, 'k') + "\u2026'", "a TOML key");
  ASSERT_EQ(run(kabsch_run("r")).code, 0);
  std::string csv = slurp(dir_ / "r" / "results.csv");
  const auto row = csv.find('\n') + 1;
  const auto trial = csv.find(",0,", csv.find("kabsch", row));
  csv.replace(trial, 3, "," + std::string(200000, '7') + "x,");
  write("r/results.csv", csv);
  expect_one_short_line(run(kabsch_run("r") + " --resume"),
                        "column 'trial': '" + std::string(80, '7') + "\u2026'", "a CSV cell");
  // A command-line value (100 kB: below the kernel's limit on one argument).
  expect_one_short_line(run(solve + case1_ + " --solver " + std::string(100000, 's')),
                        "unknown solver", "--solver");
  // A backend's native option, key or value: each backend quotes what it refuses, and a long
  // one as an excerpt. Before: the whole value, capped at 2000 characters by the line's bound.
  const std::string value(3000, 'v'), shown = std::string(80, 'v') + "\u2026";
  for (const std::string& option :
       {"ipopt --option linear_solver=" + value, "nlopt:lbfgs --option vector_storage=" + value,
        "ceres --option linear_solver_type=" + value, "ceres --option " + value + "=1",
        "ipopt --option max_cpu_time=" + value}) {
    expect_one_short_line(run(solve + case1_ + " --solver " + option), shown, option.substr(0, 40));
  }
}

// Garbage that was accepted silently: an option given as '', NaN, a key given twice.
TEST_F(CliInput, EmptyValuesNaNAndRepeatedKeysAreRefused) {
  const std::string merge_in = (dir_ / "r" / "results.csv").string();
  ASSERT_EQ(run(kabsch_run("r")).code, 0);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {kabsch_run("a") + " --memory-limit nan", "--memory-limit: must be a finite number"},
      {kabsch_run("b") + " --shard ''", "--shard: is empty"},
      {"solve --problem rigid_correction --input " + case1_ + " --solver ''", "--solver: is empty"},
      {"solve --problem rigid_correction --input " + case1_ + " --solver ceres --formulation ''",
       "--formulation: is empty"},
      {"solve --problem rigid_correction --input " + case1_ + " --solver ceres --init ''",
       "--init: is empty"},
      {"list --problem ''", "--problem: is empty"},
      {"check-backend ceres --problem ''", "--problem: is empty"},
      {"merge " + merge_in + " --out ''", "--out: is empty"},
      {"reproduce --out ''", "--out: is empty"},
      {"submit --suite paper --shards 2 --dry-run --out " + (dir_ / "sub").string() +
           " --partition ''",
       "--partition: is empty"},
      {"generate --problem rigid_correction --set seed=1 --set seed=2", "'seed' is given twice"},
      {"generate --problem rigid_correction --set seed=9007199254740993", "not exactly a double"},
      {kabsch_run("c") + " --input " + case1_, "--input: '" + case1_ + "' is given twice"},
      {kabsch_run("d") + " --solver kabsch", "--solver: 'kabsch' is given twice"},
      {"solve --problem stewart_fk --solver ceres --input " KINBENCH_SOURCE_DIR
       "/problems/stewart_fk/instances/lee_shim2001_table1.json --init 'truth-perturbed: 2'",
       "expected truth-perturbed:f"},
  };
  for (const auto& [args, words] : cases) expect_one_short_line(run(args), words, args);
  for (const char* d : {"a", "b", "c", "d"}) EXPECT_FALSE(fs::exists(dir_ / d)) << d;
}

// Every KINBENCH_* variable the program reads is parsed strictly; an unusable value is one line
// naming the variable and the value (KINBENCH_MAX_INPUT_MB=lots used to mean the default).
TEST_F(CliInput, KinbenchEnvironmentVariablesAreParsedStrictly) {
  struct Var {
    const char* name;
    std::string value, words;
  };
  const std::vector<Var> vars = {
      {"KINBENCH_MAX_INPUT_MB", "lots", "KINBENCH_MAX_INPUT_MB='lots'"},
      {"KINBENCH_MAX_INPUT_MB", "", "KINBENCH_MAX_INPUT_MB=''"},
      {"KINBENCH_MAX_INPUT_MB", " 5", "KINBENCH_MAX_INPUT_MB=' 5'"},
      {"KINBENCH_MAX_INPUT_MB", "nan", "KINBENCH_MAX_INPUT_MB='nan'"},
      {"KINBENCH_MAX_INPUT_MB", "-1", "KINBENCH_MAX_INPUT_MB='-1'"},
      {"KINBENCH_DATA_DIR", (dir_ / "nowhere").string(), "KINBENCH_DATA_DIR='"},
      {"KINBENCH_SBATCH_TIMEOUT_S", "soon", "KINBENCH_SBATCH_TIMEOUT_S='soon'"},
      {"KINBENCH_SBATCH_TIMEOUT_S", "0x10", "KINBENCH_SBATCH_TIMEOUT_S='0x10'"},
      {"KINBENCH_SBATCH_TIMEOUT_S", std::string(500, '9') + "z", "\u2026"},
  };
  // Set for one run of the CLI, unset afterwards whatever the test's checks say.
  struct Scoped {
    const char* name;
    Scoped(const char* n, const std::string& value) : name(n) { ::setenv(n, value.c_str(), 1); }
    ~Scoped() { ::unsetenv(name); }
  };
  for (const auto& v : vars) {
    const Scoped set(v.name, v.value);
    expect_one_short_line(run("solve --problem rigid_correction --input " + case1_), v.words,
                          std::string(v.name) + "=" + v.value.substr(0, 20));
  }
  const Scoped valid("KINBENCH_MAX_INPUT_MB", "0.5");  // a valid value still applies
  EXPECT_EQ(run("solve --problem rigid_correction --input " + case1_).code, 0);
}

// design.md: an --out that cannot be written is exit 2, for every command that takes one (merge,
// reproduce and submit said 1), found before any work; nothing is left behind.
TEST_F(CliInput, AnOutputThatCannotBeWrittenIsExitTwoForEveryCommand) {
  ASSERT_EQ(run(kabsch_run("r")).code, 0);
  const std::string csv = (dir_ / "r" / "results.csv").string();
  const fs::path file = write("a_file", "x");
  for (const std::string& out :
       {(dir_ / "missing" / "dir" / "x.csv").string(), (file / "x.csv").string()}) {
    expect_one_short_line(run("merge " + csv + " --out " + out), "--out: ", "merge " + out);
    expect_one_short_line(run("reproduce --out " + out), "--out: ", "reproduce " + out);
  }
  // (run makes a missing output directory; one under a file it cannot make)
  expect_one_short_line(
      run("run --problem rigid_correction --solver kabsch --no-progress --input " + case1_ +
          " --out " + (file / "out").string()),
      "cannot create the output directory", "run");
  expect_one_short_line(run("merge " + csv + " --out " + dir_.string()), "is a directory",
                        "merge into a directory");
  expect_one_short_line(run("reproduce --out " + dir_.string()), "is a directory",
                        "reproduce into a directory");
  // submit: the directory must be made and written before sbatch is asked (no sbatch here).
  expect_one_short_line(run("submit --suite paper --shards 2 --out " + (file / "sub").string()),
                        "--out: ", "submit");
  EXPECT_FALSE(fs::exists(dir_ / "missing"));
}

// The seed range: one range in the code (the generator's `seed`), in the suite's message, in
// `generate`'s, in docs/suites.md and docs/instances.md (the suite said [0, 9e+15], the docs
// [0, 2⁵³], generate [0, 9007199254740992]).
TEST_F(CliInput, TheSeedRangeIsOneRangeInCodeMessagesAndDocs) {
  const std::string range = "[0, 9007199254740992]";
  const CliRun g = run("generate --problem rigid_correction --set seed=2.5");
  expect_one_short_line(g, "seed must be an integer in " + range + ", not 2.5", "generate");
  const fs::path suite = write("seed.toml",
                               "[[group]]\nproblem = \"rigid_correction\"\nsolvers = "
                               "[\"kabsch\"]\n[group.generate]\nseed = 2.5\n");
  const CliRun s = run("run --suite " + suite.string() + " --out " + (dir_ / "o").string());
  expect_one_short_line(s, "seed must be an integer in " + range + ", not 2.5", "suite seed 2.5");
  const fs::path last = write("last.toml",
                              "[[group]]\nproblem = \"rigid_correction\"\nsolvers = "
                              "[\"kabsch\"]\n[group.generate]\nseed = 9007199254740991\ntrials = "
                              "3\n");
  expect_one_short_line(run("run --suite " + last.string() + " --out " + (dir_ / "o").string()),
                        "must be an integer in " + range, "the last trial's seed");
  for (const char* doc : {"/docs/suites.md", "/docs/instances.md"}) {
    EXPECT_NE(slurp(std::string(KINBENCH_SOURCE_DIR) + doc).find(range), std::string::npos) << doc;
  }
}

// An instance file's name is the rows' instance column and part of their key: never empty.
TEST_F(CliInput, AnEmptyInstanceNameIsRefused) {
  expect_rejected(R"({"name": "", "pose1": [[0,0,0],[1,0,0],[0,1,0]], )" + kTriangle2 + "}",
                  "\"name\" is empty");
  expect_rejected(R"({"name": 5, "pose1": [[0,0,0],[1,0,0],[0,1,0]], )" + kTriangle2 + "}",
                  "\"name\" is not a string");
}

}  // namespace
