// The benchmark harness (issue #5): suite parsing and expansion, worker isolation (crash,
// hang, throw), resume, shards + merge, Ctrl-C, trajectories with init `previous`.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "bench/csv.h"
#include "bench/memory.h"
#include "bench/meta.h"
#include "bench/runner.h"
#include "bench/solve.h"
#include "bench/suite.h"
#include "problems/registry.h"
#include "testing/faulty_solvers.h"
#include "testing/scratch.h"

extern char** environ;

namespace kinbench {
namespace {

// Where `name` is in a CSV header (the header's size when it is missing).
size_t column_of(const std::vector<std::string>& header, const std::string& name) {
  return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
}
namespace fs = std::filesystem;

using testing::CliRun;
using testing::slurp;

class Harness : public testing::ScratchDirTest {
 protected:
  Suite suite(const std::string& toml) {
    return read_suite(write("suite.toml", toml).string(), dir_.string());
  }
  RunOptions options(const std::string& out) {
    RunOptions o;
    o.out_dir = (dir_ / out).string();
    o.progress = false;
    return o;
  }

  // status by row key, checking that the file is whole and every row has the header's width.
  std::map<std::string, std::string> rows(const fs::path& csv) {
    const std::string text = slurp(csv);
    size_t complete = 0;
    const auto records = csv_parse(text, &complete);
    EXPECT_EQ(complete, text.size()) << csv;
    std::map<std::string, std::string> out;
    if (records.empty()) return out;
    const auto& h = records.front();
    auto col = [&](const char* name) {
      return static_cast<size_t>(std::find(h.begin(), h.end(), name) - h.begin());
    };
    for (size_t i = 1; i < records.size(); ++i) {
      const auto& r = records[i];
      EXPECT_EQ(r.size(), h.size()) << csv << " row " << i;
      if (r.size() != h.size()) continue;
      const RowId id{r[col("problem")], r[col("instance")],       r[col("formulation")],
                     r[col("solver")],  r[col("solver_options")], std::stoi(r[col("trial")]),
                     r[col("seed")],    r[col("noise")],          r[col("init")]};
      EXPECT_TRUE(out.emplace(id.key(), r[col("status")]).second) << "duplicate row " << i;
    }
    return out;
  }
};

constexpr const char* kCase1 =
    KINBENCH_SOURCE_DIR "/problems/rigid_correction/instances/choo1983_case1.json";

TEST_F(Harness, ExpandsGridsTrialsSolversFormulationsAndInits) {
  const Suite s = suite(R"(
name = "t"
repeats = 2
[[group]]
problem = "circle_fit"
solvers = ["direct", "ceres*"]
[group.generate]
trials = 3
seed = 40
points = [5, 9]
sweep_deg = [60, 120, 240]
noise = 0.01
)");
  EXPECT_EQ(s.name, "t");
  EXPECT_EQ(s.settings.repeats, 2);
  const auto jobs = expand(s);
  // 2 × 3 grid points × 3 trials = 18 instances; direct (1) + ceres, ceres:dogleg on the
  // unconstrained formulation only (the constrained one has equalities): 3 jobs each.
  EXPECT_EQ(jobs.size(), 18u * 3u);
  std::set<std::string> instances, seeds;
  for (const auto& j : jobs) {
    ASSERT_EQ(j.rows.size(), 1u);
    instances.insert(j.rows[0].instance);
    seeds.insert(j.rows[0].seed);
    EXPECT_EQ(j.rows[0].noise, "0.01");
    EXPECT_EQ(j.settings.repeats, 2);
  }
  EXPECT_EQ(instances.size(), 6u);
  EXPECT_TRUE(instances.count("synthetic:points=9:sweep_deg=240")) << *instances.begin();
  EXPECT_EQ(seeds, (std::set<std::string>{"40", "41", "42"}));
  // The same suite expands the same way (the shards rely on it).
  const auto again = expand(s);
  ASSERT_EQ(again.size(), jobs.size());
  for (size_t i = 0; i < jobs.size(); ++i) EXPECT_EQ(jobs[i].rows[0].key(), again[i].rows[0].key());
}

// Issue 28: a row's settings are resolved once, for its job: the command line's overrides, then
// its group's keys, then the suite's, then the defaults (core/settings.h). A group may set
// max_iterations too. And the noise column is the noise the instance was generated with (the
// checked parameter, its default where the grid leaves it out): before, a grid without noise
// gave rows an empty noise column though rigid_correction's generator added sigma 0.01.
TEST_F(Harness, EachJobHasItsGroupsSettingsAndItsInstancesNoise) {
  const std::string text = R"(
repeats = 2
time_limit_s = 3
[[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
repeats = 4
max_iterations = 7
target_gap = 1e-3
[group.generate]
points = 5
[[group]]
problem = "circle_fit"
solvers = ["direct"]
time_limit_s = 0.5
[group.generate]
points = 6
noise = 0.002
)";
  const auto by_group = [](const std::vector<Job>& jobs) {
    std::map<int, Job> first;
    for (const auto& j : jobs) first.emplace(j.group, j);
    return first;
  };
  auto jobs = by_group(expand(suite(text)));
  ASSERT_EQ(jobs.size(), 2u);
  const RowSettings& a = jobs.at(0).settings;
  EXPECT_EQ(a.repeats, 4);
  EXPECT_EQ(a.time_limit_s, 3.0);
  EXPECT_EQ(a.max_iterations, 7);
  EXPECT_EQ(a.target_gap, 1e-3);
  const RowSettings& b = jobs.at(1).settings;
  EXPECT_EQ(b.repeats, 2);
  EXPECT_EQ(b.time_limit_s, 0.5);
  EXPECT_EQ(b.max_iterations, kDefaultMaxIterations);
  EXPECT_EQ(b.target_gap, kDefaultTargetGap);
  // The generator's default noise (rigid_correction: 0.01), checked, is the row's noise.
  EXPECT_EQ(jobs.at(0).rows[0].noise, "0.01");
  EXPECT_EQ(jobs.at(0).params["noise"].get<double>(), 0.01);
  EXPECT_EQ(jobs.at(1).rows[0].noise, "0.002");
  // Overrides replace the group's keys and the suite's.
  SuiteOverrides over;
  over.repeats = 1;
  over.target_gap = 1e-8;
  const Suite overridden = read_suite(write("suite.toml", text).string(), dir_.string(), over);
  jobs = by_group(expand(overridden));
  for (const auto& [g, j] : jobs) {
    EXPECT_EQ(j.settings.repeats, 1) << g;
    EXPECT_EQ(j.settings.target_gap, 1e-8) << g;
  }
  EXPECT_EQ(jobs.at(0).settings.max_iterations, 7);
  EXPECT_EQ(jobs.at(1).settings.time_limit_s, 0.5);
}

// Issue 14: a generated row carries its generator's parameters as data (param_<key>, every
// parameter including the defaults), an instance file's row leaves them empty; nothing is
// parsed from names.
TEST_F(Harness, GeneratedRowsCarryTheirParametersAsColumns) {
  const Suite s = suite(std::string(R"(
repeats = 1
[[group]]
problem = "circle_fit"
solvers = ["direct"]
[group.generate]
points = [7]
sweep_deg = [90]
radius = 2.5
[[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
files = [")") + kCase1 + R"("]
)");
  const CsvColumns columns{suite_params(s), suite_metrics(s)};
  // Registry order: rigid_correction's, then circle_fit's not seen yet; no seed, no noise.
  EXPECT_EQ(columns.params, (std::vector<std::string>{"points", "size", "rotation_deg",
                                                      "translation", "radius", "sweep_deg"}));
  const auto jobs = expand(s);
  ASSERT_EQ(jobs.size(), 2u);
  std::string text = csv_header(columns) + "\n";
  for (const auto& job : jobs) {
    for (const auto& r : execute_job(job, "t", columns)) text += r + "\n";
  }
  const auto records = csv_parse(text, nullptr);
  ASSERT_EQ(records.size(), 3u);
  const auto& h = records[0];
  auto at = [&](size_t row, const std::string& column) {
    const auto it = std::find(h.begin(), h.end(), column);
    EXPECT_NE(it, h.end()) << column;
    return it == h.end() ? std::string("?") : records[row][it - h.begin()];
  };
  EXPECT_EQ(at(1, "problem"), "circle_fit");
  EXPECT_EQ(at(1, "param_points"), "7");
  EXPECT_EQ(at(1, "param_sweep_deg"), "90");
  EXPECT_EQ(at(1, "param_radius"), "2.5");
  EXPECT_EQ(at(1, "param_size"), "");  // not a circle_fit parameter
  EXPECT_EQ(at(2, "problem"), "rigid_correction");
  for (const auto& p : columns.params) EXPECT_EQ(at(2, "param_" + p), "") << p;
}

TEST_F(Harness, JsonSuitesReadLikeToml) {
  const fs::path p = write("s.json", R"({"name": "j", "group": [{"problem": "rigid_correction",
      "files": [")" + std::string(kCase1) +
                                         R"("], "solvers": ["paper", "kabsch"]}]})");
  const Suite s = read_suite(p.string(), dir_.string());
  EXPECT_EQ(expand(s).size(), 2u);
  EXPECT_EQ(s.hash.rfind("fnv1a64:", 0), 0u);
}

TEST_F(Harness, SuiteErrorsNameTheFileAndTheFault) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[[group]\nproblem = 1", "malformed TOML"},
      {"name = \"x\"", "no [[group]]"},
      {"[[group]]\nproblem = \"nope\"\nfiles = []", "unknown problem 'nope'"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvrs = [\"x\"]", "unknown key 'solvrs'"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [\"cerez*\"]\n[group.generate]",
       "solver 'cerez*' matches none"},
      {"[[group]]\nproblem = \"circle_fit\"\n[group.generate]\nsweep = [1]",
       "unknown parameter 'sweep'"},
      {"[[group]]\nproblem = \"circle_fit\"\n[group.generate]\nnoise = [\"a\"]",
       "not a finite number"},
      {"[[group]]\nproblem = \"circle_fit\"\nfiles = [\"none/*.json\"]", "no file matches"},
      {"[[group]]\nproblem = \"circle_fit\"\n[group.generate]\nsteps = 3", "no trajectories"},
      {"[[group]]\nproblem = \"stewart_fk\"\ninit = [\"previous\"]\n[group.generate]",
       "needs trajectories"},
      {"repeats = 0\n[[group]]\nproblem = \"circle_fit\"\n[group.generate]", "'repeats' = 0"},
      {"[[group]]\nproblem = \"circle_fit\"", "neither 'files' nor 'generate'"},
      // Solver tables (docs/suites.md, "Solver configurations").
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [{ name = \"ceres\", options = { "
       "max_num_iterations = 5 } }]\n[group.generate]",
       "needs a 'label'"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [{ name = \"ipopt\", label = "
       "\"ipopt:lbfgs\" }]\n[group.generate]",
       "another solver's name"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [{ name = \"ceres\", label = \"fast\" "
       "}]\n[group.generate]",
       "label 'fast' is not 'ceres' or 'ceres:<suffix>'"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [{ name = \"ceres\", label = "
       "\"ceres:x\", options = { max_num_iteration = 5 } }]\n[group.generate]",
       "unknown Ceres option 'max_num_iteration'"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [{ name = \"ipopt\", label = "
       "\"ipopt:x\", options = { tol = \"small\" } }]\n[group.generate]",
       "'tol' = 'small' is not a finite number"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [{ name = \"paper\" }]\n[group.generate]",
       "direct method"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [{ name = \"tiny\", label = \"tiny:a\" }, "
       "{ name = \"tiny\", label = \"tiny:a\", options = { cost_threshold = 0.0 } }]\n"
       "[group.generate]",
       "two solver entries are labelled 'tiny:a'"},
      {"[[group]]\nproblem = \"circle_fit\"\nsolvers = [3]\n[group.generate]",
       "not a name or a table"},
      // Issue 27: garbage that was accepted silently (an empty list meant "all"; seed 2.5 was 2;
      // -0 and 0 were two noise levels of one instance).
      {"[[group]]\nproblem = \"rigid_correction\"\nsolvers = []\n[group.generate]",
       "'solvers' is an empty list"},
      {"[[group]]\nproblem = \"rigid_correction\"\nformulations = []\n[group.generate]",
       "'formulations' is an empty list"},
      {"[[group]]\nproblem = \"rigid_correction\"\nfiles = []\n[group.generate]",
       "'files' is an empty list"},
      {"[[group]]\nproblem = \"rigid_correction\"\ninit = [\"\"]\n[group.generate]",
       "'init' holds an empty string"},
      {"[[group]]\nproblem = \"rigid_correction\"\nsolvers = [\"\"]\n[group.generate]",
       "'solvers' holds an empty string"},
      {"[[group]]\nproblem = \"rigid_correction\"\nsolvers = [\"kabsch\", \"kabsch\"]\n"
       "[group.generate]",
       "'solvers' lists 'kabsch' twice"},
      {"[[group]]\nproblem = \"rigid_correction\"\nformulations = [\"reduced\", \"reduced\"]\n"
       "[group.generate]",
       "'formulations' lists 'reduced' twice"},
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\nseed = 2.5",
       "seed must be an integer in [0, 9007199254740992], not 2.5"},
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\nseed = -1",
       "seed must be an integer in [0, 9007199254740992], not -1"},
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\nseed = 9007199254740992\n"
       "trials = 2",
       "seed + trials - 1 = 9007199254740993, must be an integer in [0, 9007199254740992]"},
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\nseed = 9007199254740993",
       "not exactly a double"},
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\nnoise = [-0.0, 0.0]",
       "'noise' lists 0 twice"},
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\npoints = [6, 6.0]",
       "'points' lists 6 twice"},
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\nnoise = []",
       "'noise' is an empty list"},
      {"name = \"\"\n[[group]]\nproblem = \"rigid_correction\"\n[group.generate]",
       "'name' is empty"},
      {"description = 5\n[[group]]\nproblem = \"rigid_correction\"\n[group.generate]",
       "'description' is not a string"},
      // A grid point as a whole: size 1e-5 with the noise of the grid, not the default.
      {"[[group]]\nproblem = \"rigid_correction\"\n[group.generate]\nsize = [1e-5, 1]\n"
       "noise = 1e-3",
       "at noise = 0.001, size = 1e-05, seed = 1: noise must be a number in [0, 10·size] (size = "
       "1e-05), not 0.001"},
  };
  for (const auto& [text, words] : cases) {
    SCOPED_TRACE(text);
    try {
      (void)suite(text);
      ADD_FAILURE() << "no error";
    } catch (const SuiteError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("suite.toml"), std::string::npos) << what;
      EXPECT_NE(what.find(words), std::string::npos) << what;
    }
  }
  // A typo in an init kind fits no instance: an error, not a silently empty group.
  const Suite s = suite(
      "[[group]]\nproblem = \"stewart_fk\"\nsolvers = [\"ceres\"]\ninit = [\"hom\"]\n"
      "[group.generate]");
  EXPECT_THROW(
      {
        try {
          (void)expand(s);
        } catch (const SuiteError& e) {
          EXPECT_NE(std::string(e.what()).find("init 'hom'"), std::string::npos) << e.what();
          throw;
        }
      },
      SuiteError);
}

// Issue 27: a [group.generate] grid is checked point by point as a whole, by the checker of
// `kinbench generate` (checked_generator_params): size = 1e-5 with noise = 1e-7 was refused
// as "noise must be ... (size = 1e-05), not 0.01", the default noise against the grid's size.
TEST_F(Harness, GridPointsAreCheckedAsWholesWithTheirOwnRelatedValues) {
  const Suite s = suite(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
[group.generate]
size = 1e-5
noise = [0.0, 1e-7, 1e-4]
[[group]]
problem = "circle_fit"
solvers = ["direct"]
[group.generate]
radius = [1e-3, 1e3]
noise = 0.005
[[group]]
problem = "stewart_fk"
solvers = ["paper"]
[group.generate]
radius = 1e-4
noise = 2e-5
)");
  const auto jobs = expand(s);
  ASSERT_EQ(jobs.size(), 3u + 2u + 1u);
  EXPECT_EQ(jobs[1].params["size"].get<double>(), 1e-5);
  EXPECT_EQ(jobs[1].params["noise"].get<double>(), 1e-7);

  // The read-time check (without enumerating the product) accepts a grid exactly when every
  // one of its points passes the generator's checker: random grids around the bounds.
  const ProblemEntry& rigid = *find_problem("rigid_correction");
  std::mt19937 rng(27);
  std::uniform_int_distribution<int> count(1, 3);
  std::uniform_real_distribution<double> log10_size(-6, 2), ratio(0, 12);
  int accepted = 0, refused = 0;
  for (int trial = 0; trial < 400; ++trial) {
    GeneratorGrid grid;
    std::vector<double> sizes, noises;
    for (int i = count(rng); i > 0; --i) sizes.push_back(std::pow(10.0, log10_size(rng)));
    for (int i = count(rng); i > 0; --i) noises.push_back(ratio(rng) * sizes[i % sizes.size()]);
    grid.emplace_back("size", sizes);
    grid.emplace_back("noise", noises);
    bool every_point = true;
    for (double size : sizes) {
      for (double noise : noises) {
        try {
          (void)checked_generator_params(rigid, {{"size", size}, {"noise", noise}});
        } catch (const InputError&) {
          every_point = false;
        }
      }
    }
    bool grid_passes = true;
    try {
      check_generator_grid(rigid, grid);
    } catch (const InputError&) {
      grid_passes = false;
    }
    EXPECT_EQ(grid_passes, every_point) << "trial " << trial;
    (every_point ? accepted : refused) += 1;
  }
  EXPECT_GT(accepted, 50);  // both kinds of grid were drawn
  EXPECT_GT(refused, 50);
}

// -0 and 0 are one value: a grid value -0.0 is written 0 in the instance name, the noise and
// param_ columns (it was "synthetic:rotation_deg=-0", a key apart from 0's).
TEST_F(Harness, NegativeZeroIsZeroInKeysAndWrittenValues) {
  const Suite s = suite(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
[group.generate]
rotation_deg = -0.0
noise = -0.0
)");
  const auto jobs = expand(s);
  ASSERT_EQ(jobs.size(), 1u);
  EXPECT_EQ(jobs[0].rows[0].instance, "synthetic:rotation_deg=0");
  EXPECT_EQ(jobs[0].rows[0].noise, "0");
  EXPECT_FALSE(std::signbit(jobs[0].params["rotation_deg"].get<double>()));
  const CsvColumns columns{suite_params(s), suite_metrics(s)};
  const std::string row = execute_job(jobs[0], "t", columns).front();
  const auto records = csv_parse(csv_header(columns) + "\n" + row + "\n", nullptr);
  EXPECT_EQ(records[1][column_of(records[0], "param_rotation_deg")], "0");
  EXPECT_EQ(row.find("-0,"), std::string::npos) << row;
}

// A solver table runs its backend with native options under its label: the rows' solver
// column is the label, solver_options the options' canonical text (part of the row id), and
// meta.json records the configuration and every backend's effective settings.
TEST_F(Harness, SolverTablesRunABackendWithOptionsUnderALabel) {
  const Suite s = suite(std::string(R"(name = "tables"
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["ceres", { name = "ceres", label = "ceres:normal", options = { linear_solver_type = "dense_normal_cholesky", max_num_iterations = 50 } }, { name = "tiny", label = "tiny:capped", options = { max_num_iterations = 1 } }]
formulations = ["reduced"]
files = [")") + kCase1 + "\"]\n");
  const auto jobs = expand(s);
  ASSERT_EQ(jobs.size(), 3u);
  EXPECT_EQ(jobs[1].solver, "ceres:normal");
  EXPECT_EQ(jobs[1].backend, "ceres");
  EXPECT_EQ(jobs[1].rows[0].solver_options,
            "linear_solver_type=DENSE_NORMAL_CHOLESKY;max_num_iterations=50");
  EXPECT_NE(jobs[0].rows[0].key(), jobs[1].rows[0].key());
  const RunSummary summary = run_suite(s, options("out"));
  ASSERT_EQ(summary.rows_written, 3);
  const auto records = csv_parse(slurp(summary.csv_path), nullptr);
  const size_t solver = column_of(records[0], "solver"), status = column_of(records[0], "status"),
               opts = column_of(records[0], "solver_options");
  std::map<std::string, std::pair<std::string, std::string>> by_solver;
  for (size_t i = 1; i < records.size(); ++i) {
    by_solver[records[i][solver]] = {records[i][opts], records[i][status]};
  }
  EXPECT_EQ(by_solver["ceres"], std::make_pair(std::string(), std::string("ok")));
  EXPECT_EQ(by_solver["ceres:normal"].first,
            "linear_solver_type=DENSE_NORMAL_CHOLESKY;max_num_iterations=50");
  EXPECT_EQ(by_solver["ceres:normal"].second, "ok");
  EXPECT_EQ(by_solver["tiny:capped"].second, "max_iterations");
  const auto meta = nlohmann::json::parse(slurp(summary.meta_path));
  EXPECT_EQ(meta["backends"]["ceres"]["defaults"]["linear_solver_type"], "DENSE_QR");
  EXPECT_EQ(meta["backends"]["ipopt"]["defaults"]["mumps_mem_percent"], "10");
  EXPECT_EQ(meta["backends"]["tiny"]["defaults"]["max_num_iterations"], "1000");
  ASSERT_EQ(meta["solver_configurations"].size(), 2u);
  EXPECT_EQ(meta["solver_configurations"][0]["label"], "ceres:normal");
  EXPECT_EQ(meta["solver_configurations"][0]["backend"], "ceres");
}

// A row's solves (solve_timed): the warm-up and the repeats run the backend alone on one
// formulation, the last is judged; the Outcome is the one a single solve gives, and the times
// are the repeats'. A skipped warm-up is not repeated; a direct solver is solved whole.
TEST(SolveTimed, JudgesTheLastOfTheRepeatsAsASingleSolveWould) {
  const ProblemEntry& entry = *find_problem("circle_fit");
  const auto instance =
      entry.from_json(generate_instance(entry, {{"sweep_deg", 120}, {"noise", 0.01}, {"seed", 3}}));
  SolveOptions options;
  for (const char* solver : {"ceres", "ipopt", "direct", "paper"}) {
    SCOPED_TRACE(solver);
    const std::string formulation =
        std::string(solver) == "ceres" || std::string(solver) == "ipopt" ? "reduced" : "";
    const Outcome once = solve(*instance, solver, formulation, options);
    std::vector<double> times = {42.0};
    const Outcome timed = solve_timed(*instance, solver, formulation, options, 3, &times);
    ASSERT_EQ(times.size(), 3u);
    for (double t : times) EXPECT_GE(t, 0.0);
    EXPECT_EQ(timed.result.status, once.result.status);
    EXPECT_EQ(timed.result.reason, once.result.reason);
    EXPECT_EQ(timed.result.iterations, once.result.iterations);
    EXPECT_EQ(timed.objective, once.objective);
    EXPECT_EQ(timed.metrics, once.metrics);
    EXPECT_EQ(timed.solution, once.solution);
  }
  // Ceres cannot take the constrained formulation: skipped at the warm-up, never repeated.
  std::vector<double> times;
  const Outcome skipped_once = solve_timed(*instance, "ceres", "constrained", options, 5, &times);
  EXPECT_EQ(skipped_once.result.status, Status::kSkipped);
  EXPECT_TRUE(times.empty());
}

// The harness leaves the solution fields out (solution_details; circle_fit's circle and sampled
// arc path); the verdict, the objective and the metrics do not depend on them.
TEST(SolveTimed, SolutionDetailsAreOnlyWhatIsPrinted) {
  const ProblemEntry& entry = *find_problem("circle_fit");
  const auto instance =
      entry.from_json(generate_instance(entry, {{"sweep_deg", 90}, {"noise", 0.0}, {"seed", 4}}));
  SolveOptions printed, harness;
  harness.solution_details = false;
  const Outcome a = solve(*instance, "ceres", "reduced", printed);
  const Outcome b = solve(*instance, "ceres", "reduced", harness);
  for (const char* field : {"center", "normal", "radius", "sweep_deg", "path", "path_step"}) {
    EXPECT_TRUE(a.solution.contains(field)) << field;
    EXPECT_FALSE(b.solution.contains(field)) << field;
  }
  EXPECT_EQ(a.result.status, Status::kOk);
  EXPECT_EQ(b.result.status, a.result.status);
  EXPECT_EQ(b.metrics, a.metrics);
  EXPECT_EQ(b.objective, a.objective);
}

// The three isolation cases: a crash (signal), a hang (past the watchdog), a throw. Each is a
// row with its status; the solves after them still run.
// Workers are persistent (bench/worker_pool.h): a worker that crashed, hung or failed is
// replaced, one that ran jobs_per_worker jobs retired, and each job's rows are its own, in any
// interleaving of faulty and sound jobs, with one worker or two.
TEST_F(Harness, PersistentWorkersAreReplacedAndRecycled) {
  testing::register_faulty_solvers();
  const Suite s = suite(std::string(R"(
repeats = 1
time_limit_s = 0.2
[[group]]
problem = "rigid_correction"
formulations = ["reduced"]
solvers = ["kabsch", "test:crash", "ceres", "test:throw", "test:hang", "tiny"]
files = [")") + kCase1 + "\", \"" +
                        KINBENCH_SOURCE_DIR +
                        "/problems/rigid_correction/instances/choo1983_case2.json\"]\n");
  for (const int jobs : {1, 2}) {
    for (const int per_worker : {1, 2, 1000}) {
      SCOPED_TRACE("jobs " + std::to_string(jobs) + ", jobs per worker " +
                   std::to_string(per_worker));
      RunOptions o = options("out" + std::to_string(jobs) + "_" + std::to_string(per_worker));
      o.grace_s = 0.5;
      o.jobs = jobs;
      o.jobs_per_worker = per_worker;
      const RunSummary summary = run_suite(s, o);
      ASSERT_EQ(summary.rows_written, 12);
      const auto records = csv_parse(slurp(summary.csv_path), nullptr);
      const size_t solver = column_of(records[0], "solver"),
                   status = column_of(records[0], "status");
      std::map<std::string, std::multiset<std::string>> by_solver;
      for (size_t i = 1; i < records.size(); ++i) {
        by_solver[records[i][solver]].insert(records[i][status]);
      }
      EXPECT_EQ(by_solver["kabsch"], (std::multiset<std::string>{"ok", "ok"}));
      EXPECT_EQ(by_solver["ceres"], (std::multiset<std::string>{"ok", "ok"}));
      EXPECT_EQ(by_solver["tiny"], (std::multiset<std::string>{"ok", "ok"}));
      EXPECT_EQ(by_solver["test:crash"], (std::multiset<std::string>{"crash", "crash"}));
      EXPECT_EQ(by_solver["test:throw"], (std::multiset<std::string>{"error", "error"}));
      EXPECT_EQ(by_solver["test:hang"], (std::multiset<std::string>{"timeout", "timeout"}));
    }
  }
}

TEST_F(Harness, FaultySolversBecomeRowsAndTheRunGoesOn) {
  testing::register_faulty_solvers();
  const Suite s = suite(std::string(R"(
repeats = 1
time_limit_s = 0.2
[[group]]
problem = "rigid_correction"
formulations = ["reduced"]
solvers = ["test:crash", "test:hang", "test:throw", "kabsch", "ceres"]
files = [")") + kCase1 + "\"]\n");
  RunOptions o = options("out");
  o.grace_s = 0.5;
  o.jobs = 2;
  const auto t0 = std::chrono::steady_clock::now();
  const RunSummary summary = run_suite(s, o);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_FALSE(summary.interrupted);
  EXPECT_EQ(summary.rows_written, 5);
  EXPECT_LT(wall, 10.0);  // the hang was cut at (1 + 1) × 0.2 s + 0.5 s
  std::map<std::string, std::string> by_solver;
  const std::string text = slurp(summary.csv_path);
  const auto records = csv_parse(text, nullptr);
  const size_t solver = column_of(records[0], "solver"), status = column_of(records[0], "status"),
               reason = column_of(records[0], "reason");
  for (size_t i = 1; i < records.size(); ++i) {
    by_solver[records[i][solver]] = records[i][status];
    if (records[i][solver] == "test:crash") {
      // SIGSEGV (11); under AddressSanitizer its handler reports and aborts (SIGABRT, 6).
      EXPECT_TRUE(records[i][reason].find("signal 11") != std::string::npos ||
                  records[i][reason].find("signal 6") != std::string::npos)
          << records[i][reason];
    }
    if (records[i][solver] == "test:throw") {
      EXPECT_NE(records[i][reason].find("the faulty test solver throws"), std::string::npos);
    }
  }
  EXPECT_EQ(by_solver["test:crash"], "crash");
  EXPECT_EQ(by_solver["test:hang"], "timeout");
  EXPECT_EQ(by_solver["test:throw"], "error");
  EXPECT_EQ(by_solver["kabsch"], "ok");
  EXPECT_EQ(by_solver["ceres"], "ok");
  // Every row, the harness's own included, carries the instance's reference (kabsch's F0 of
  // Choo's case 1, 0.007502...): analysis counts a crash as a target not reached.
  const int reference = static_cast<int>(
      std::find(records[0].begin(), records[0].end(), "reference_objective") - records[0].begin());
  ASSERT_LT(reference, static_cast<int>(records[0].size()));
  for (size_t i = 1; i < records.size(); ++i) {
    EXPECT_NEAR(std::stod(records[i][reference]), 0.007502003, 1e-9) << records[i][solver];
  }
  const auto meta = nlohmann::json::parse(slurp(summary.meta_path));
  EXPECT_EQ(meta["references"]["rigid_correction"]["instances"], 1);
  EXPECT_EQ(meta["references"]["rigid_correction"]["certified"], 1);
  EXPECT_GT(meta["references"]["rigid_correction"]["total_time_s"].get<double>(), 0.0);
  EXPECT_EQ(meta["target_gap"], 1e-6);
  EXPECT_EQ(meta["status"], "complete");
  for (const char* key : {"git", "compiler", "flags", "build_type", "versions", "cpu", "started",
                          "command_line", "suite", "seeds"}) {
    EXPECT_TRUE(meta.contains(key)) << key;
  }
  EXPECT_EQ(meta["suite"]["hash"], s.hash);
  EXPECT_FALSE(meta["versions"]["ceres"].get<std::string>().empty());
}

const char* kSmall = R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["paper", "kabsch", "ceres"]
[group.generate]
trials = 3
seed = 7
points = [4, 6]
noise = [0.0, 0.01]
[[group]]
problem = "stewart_fk"
solvers = ["paper", "ceres"]
formulations = ["rotvec"]
init = ["home", "truth-perturbed"]
[group.generate]
trials = 2
noise = 0.001
)";

TEST_F(Harness, ResumeRunsOnlyTheMissingRowsAndMendsATornLastRow) {
  const Suite s = suite(kSmall);
  const RunSummary full = run_suite(s, options("full"));
  const auto reference = rows(full.csv_path);
  ASSERT_EQ(static_cast<int>(reference.size()), full.rows_written);
  // rigid: 4 grid points × 3 trials × (paper, kabsch, ceres on reduced); stewart: 2 trials ×
  // (paper, ceres from two inits).
  ASSERT_EQ(reference.size(), 4u * 3u * 3u + 2u * 3u);

  // Keep the header, six rows and most of the seventh (a crash mid-write).
  const std::string text = slurp(full.csv_path);
  size_t cut = 0;
  for (int line = 0; line < 7; ++line) cut = text.find('\n', cut) + 1;
  const size_t torn = text.find('\n', cut) - 10;
  fs::create_directories(dir_ / "partial");
  std::ofstream(dir_ / "partial" / "results.csv", std::ios::binary) << text.substr(0, torn);
  fs::copy_file(full.meta_path, dir_ / "partial" / "meta.json");  // what the crashed run left

  RunOptions again = options("partial");
  EXPECT_THROW(run_suite(s, again), SuiteError);  // exists, no --resume: never clobbered
  again.resume = true;
  const RunSummary resumed = run_suite(s, again);
  EXPECT_EQ(resumed.jobs_resumed, 6);
  EXPECT_EQ(resumed.rows_written, full.rows_written - 6);
  const auto mended = rows(resumed.csv_path);
  EXPECT_EQ(mended.size(), reference.size());
  for (const auto& [key, status] : reference) EXPECT_EQ(mended.count(key), 1u);
  // Resuming a complete run does nothing.
  const RunSummary nothing = run_suite(s, again);
  EXPECT_EQ(nothing.rows_written, 0);
}

// A torn row in the middle of the CSV (a killed run, then rows appended after it): resume drops
// it and reruns its job, and the file is again one that merge accepts. Before (issue #12): the
// torn row stayed, and merge rejected the file.
TEST_F(Harness, ResumeDropsATornMiddleRowAndMergeAcceptsTheFile) {
  const Suite s = suite(kSmall);
  const RunSummary full = run_suite(s, options("full"));
  const auto reference = rows(full.csv_path);
  std::string text = slurp(full.csv_path);
  size_t third = 0;
  for (int line = 0; line < 3; ++line) third = text.find('\n', third) + 1;
  const size_t end = text.find('\n', third);
  text.erase(third + (end - third) / 2, end - third - (end - third) / 2);  // half of row 3
  fs::create_directories(dir_ / "torn");
  std::ofstream(dir_ / "torn" / "results.csv", std::ios::binary) << text;
  fs::copy_file(full.meta_path, dir_ / "torn" / "meta.json");
  int duplicates = 0;
  EXPECT_THROW(merge_csv({(dir_ / "torn" / "results.csv").string()}, &duplicates), SuiteError);
  RunOptions again = options("torn");
  again.resume = true;
  const RunSummary resumed = run_suite(s, again);
  EXPECT_EQ(resumed.rows_written, 1);
  EXPECT_EQ(rows(resumed.csv_path), reference);
  EXPECT_NO_THROW(merge_csv({resumed.csv_path}, &duplicates));
}

// --resume continues rows made from the same inputs only: an instance file or the suite changed
// since, and it refuses, naming what changed. Before (issue #12): exit 0, old and new rows
// mixed.
TEST_F(Harness, ResumeRefusesRowsMadeFromOtherInputs) {
  const fs::path instance = write("case1.json", slurp(kCase1));
  const std::string text = std::string(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["kabsch", "paper"]
files = [")") + instance.string() +
                           "\"]\n";
  const Suite s = suite(text);
  RunOptions o = options("out");
  ASSERT_EQ(run_suite(s, o).rows_written, 2);
  o.resume = true;
  EXPECT_EQ(run_suite(s, o).rows_written, 0);  // the same inputs: nothing to do
  auto doc = nlohmann::json::parse(slurp(instance));
  doc["pose1"][0][0] = 1.5;
  std::ofstream(instance) << doc.dump();
  try {
    run_suite(suite(text), o);
    ADD_FAILURE() << "resumed rows of another instance";
  } catch (const SuiteError& e) {
    EXPECT_NE(std::string(e.what()).find("instance file " + instance.string() + " changed"),
              std::string::npos)
        << e.what();
  }
  std::ofstream(instance) << slurp(kCase1);
  try {
    run_suite(suite("repeats = 3" + text.substr(text.find('\n', 1))), o);
    ADD_FAILURE() << "resumed rows of another suite";
  } catch (const SuiteError& e) {
    EXPECT_NE(std::string(e.what()).find("the suite changed"), std::string::npos) << e.what();
  }
}

// A CSV written before a column was added (issue 17: raw_status) has another header: --resume
// refuses it as it refuses any other schema, and merge refuses to mix it with a new one.
TEST_F(Harness, ResumeAndMergeRefuseACsvOfAnEarlierSchema) {
  const Suite s = suite(std::string(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["kabsch", "ceres"]
files = [")") + kCase1 + "\"]\n");
  const RunSummary full = run_suite(s, options("full"));
  const auto records = csv_parse(slurp(full.csv_path), nullptr);
  ASSERT_EQ(records.size(), 3u);
  const size_t raw = column_of(records[0], "raw_status");
  ASSERT_LT(raw, records[0].size());
  std::string old;  // the same rows without raw_status
  for (auto record : records) {
    record.erase(record.begin() + static_cast<std::ptrdiff_t>(raw));
    old += csv_line(record) + "\n";
  }
  fs::create_directories(dir_ / "old");
  std::ofstream(dir_ / "old" / "results.csv", std::ios::binary) << old;
  fs::copy_file(full.meta_path, dir_ / "old" / "meta.json");
  RunOptions o = options("old");
  o.resume = true;
  try {
    run_suite(s, o);
    ADD_FAILURE() << "resumed a CSV of another schema";
  } catch (const SuiteError& e) {
    EXPECT_NE(std::string(e.what()).find("another kinbench version"), std::string::npos)
        << e.what();
  }
  int duplicates = 0;
  EXPECT_THROW(merge_csv({full.csv_path, (dir_ / "old" / "results.csv").string()}, &duplicates),
               SuiteError);
}

// meta.json records the versions of the libraries kinbench links, each backend's own
// (SolverEntry::libraries, an external GSL backend's gsl among them), what a layer above
// registered, and the caller (issue 17); the existing keys stay.
class DeclinesEverything final : public Solver {
 public:
  std::string unsupported_reason(const FormulationTraits&) const override { return "test only"; }
  SolveResult solve(const AnyProblem&, const SolveOptions&) const override {
    return skipped("test only");
  }
};

TEST_F(Harness, MetaRecordsLibraryVersionsAndTheCaller) {
  const nlohmann::json before = build_and_machine_info();
  EXPECT_TRUE(before["caller"].is_null());
  for (const char* key :
       {"eigen", "ceres", "nlopt", "ipopt", "nlohmann_json", "tomlplusplus", "suitesparse"}) {
    EXPECT_TRUE(before["versions"].contains(key)) << key;
  }
  EXPECT_FALSE(before["versions"].contains("cli11"));  // the CLI's: cli_main registers it
  for (const auto& [name, file] : before["library_files"].items()) {
    EXPECT_TRUE(before["versions"].contains(name)) << name;
    EXPECT_TRUE(fs::exists(file.get<std::string>())) << file;
  }
  if (find_solver("test:gsl") == nullptr) {
    register_solver({"test:gsl",
                     "test only: a backend on GSL that declines everything",
                     [] { return std::make_unique<DeclinesEverything>(); },
                     {{"gsl", "2.7.1"}, {"eigen", "0.0.1"}}});
  }
  register_library_version({"mytoolkit", "1.2.3"});
  set_caller_info({"mytool", "0.9", "abc123"});
  const Suite s = suite(std::string(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
files = [")") + kCase1 + "\"]\n");
  const RunSummary summary = run_suite(s, options("out"));
  set_caller_info({});
  const auto meta = nlohmann::json::parse(slurp(summary.meta_path));
  const nlohmann::json& v = meta["versions"];
  EXPECT_EQ(v["gsl"], "2.7.1");
  EXPECT_EQ(v["mytoolkit"], "1.2.3");
  EXPECT_EQ(v["ceres"], before["versions"]["ceres"]);
  // Another version of a library already recorded stands beside it, named by its backend.
  EXPECT_EQ(v["eigen"], before["versions"]["eigen"].get<std::string>() + " | test:gsl: 0.0.1");
  EXPECT_EQ(meta["backends"]["test:gsl"]["libraries"]["gsl"], "2.7.1");
  EXPECT_EQ(meta["backends"]["ceres"]["libraries"]["ceres"], before["versions"]["ceres"]);
  EXPECT_EQ(meta["caller"],
            (nlohmann::json{{"name", "mytool"}, {"version", "0.9"}, {"commit", "abc123"}}));
  EXPECT_TRUE(build_and_machine_info()["caller"].is_null());  // cleared
  for (const char* key : {"git", "compiler", "flags", "build_type", "cpu", "os", "host"}) {
    EXPECT_TRUE(meta.contains(key)) << key;
  }
}

// reason and raw_status hold any text (a library's message with commas, quotes, line breaks):
// quoted, they read back as written and the row keeps the header's width.
TEST(Csv, ReasonAndRawStatusHoldAnyText) {
  Outcome o;
  o.solver = "ceres";
  o.formulation = "reduced";
  o.result.status = Status::kFailed;
  o.result.reason = "a, \"quoted\" reason\nover two lines";
  o.result.raw_status = "FAILURE: \"x\", y\r\nz,";
  const RowId id{"rigid_correction", "case", "reduced", "ceres", "", 0, "", "", "default"};
  const CsvColumns columns{{}, {"objective_gap"}};
  const std::string text = csv_header(columns) + "\n" +
                           csv_row("t", id, RowTiming{{0.0}, {}}, o, nullptr, columns) + "\n";
  size_t complete = 0;
  const auto records = csv_parse(text, &complete);
  EXPECT_EQ(complete, text.size());
  ASSERT_EQ(records.size(), 2u);
  ASSERT_EQ(records[1].size(), records[0].size());
  EXPECT_EQ(records[1][column_of(records[0], "reason")], o.result.reason);
  EXPECT_EQ(records[1][column_of(records[0], "raw_status")], o.result.raw_status);
  EXPECT_EQ(records[1][column_of(records[0], "status")], "failed");
}

// Issue 27: text cells that a spreadsheet would run as formulas (= + - @, tab, CR) get an
// apostrophe in front, and so does a text that starts with one; the reader takes it off.
// Number cells are never escaped (a negative gap stays a number).
TEST(Csv, TextCellsAreEscapedAgainstFormulasAndReadBackAsTheirValues) {
  Outcome o;
  o.result.status = Status::kFailed;
  o.result.reason = "-1 is not a step";
  o.result.raw_status = "@FAILURE";
  o.metrics = {{"objective_gap", -3e-16}};
  const RowId id{"rigid_correction",
                 "=HYPERLINK(\"http://x\")",
                 "reduced",
                 "ceres",
                 "+opt=1",
                 0,
                 "",
                 "",
                 "\tinit"};
  const CsvColumns columns{{}, {"objective_gap"}};
  const std::string text = csv_header(columns) + "\n" +
                           csv_row("'quoted", id, RowTiming{{0.0}, {}}, o, nullptr, columns);
  const auto records = csv_parse(text + "\n", nullptr);
  ASSERT_EQ(records.size(), 2u);
  const auto& h = records[0];
  const auto cell = [&](const char* c) { return records[1][column_of(h, c)]; };
  EXPECT_EQ(cell("instance"), "'=HYPERLINK(\"http://x\")");
  EXPECT_EQ(cell("reason"), "'-1 is not a step");
  EXPECT_EQ(cell("raw_status"), "'@FAILURE");
  EXPECT_EQ(cell("solver_options"), "'+opt=1");
  EXPECT_EQ(cell("init"), "'\tinit");
  EXPECT_EQ(cell("suite"), "''quoted");
  EXPECT_EQ(cell("metric_objective_gap"), "-3e-16");
  for (const char* c : {"suite", "instance", "reason", "raw_status", "solver_options", "init"}) {
    for (const char* bad : {"=", "+", "-", "@", "\t", "\r"}) {
      EXPECT_NE(cell(c).rfind(bad, 0), 0u) << c << ": " << cell(c);
    }
  }
  EXPECT_EQ(csv_text_value(cell("instance")), id.instance);
  EXPECT_EQ(csv_text_value(cell("suite")), "'quoted");
  EXPECT_EQ(csv_text_value(cell("init")), "\tinit");
  EXPECT_EQ(csv_text_value("'plain"), "'plain");  // not kinbench's escape: its own value
  EXPECT_EQ(csv_text_value("=old"), "=old");      // an earlier kinbench's cell
  for (const std::string t : {"", "'", "''", "'=", "=", "x", "'x", "-", "@@", "\r\n"}) {
    EXPECT_EQ(csv_text_value(csv_text_cell(t)), t) << t;  // reversible
  }
  // The key of the row read back is the key of the row id written.
  const IdColumns c = id_columns(h, "t");
  EXPECT_EQ(row_key(records[1], c), id.key());
}

// An instance named like a formula: its rows are escaped in the CSV, and --resume finds them
// (the key is built from the values), so nothing runs twice; merge copies them unchanged.
TEST_F(Harness, FormulaNamedInstancesResumeAndMergeAsTheyWereWritten) {
  std::string names;
  for (const char* name : {"=cmd|' /C calc'!A0", "+1", "-x", "@SUM(A1)", "'quoted"}) {
    auto doc = nlohmann::json::parse(slurp(kCase1));
    doc["name"] = name;
    const fs::path f = write("i" + std::to_string(names.size()) + ".json", doc.dump());
    names += (names.empty() ? "\"" : ", \"") + f.string() + "\"";
  }
  const Suite s = suite(
      "name = \"=suite\"\nrepeats = 1\n[[group]]\nproblem = "
      "\"rigid_correction\"\nsolvers = [\"kabsch\"]\nfiles = [" +
      names + "]\n");
  RunOptions o = options("f");
  const RunSummary first = run_suite(s, o);
  ASSERT_EQ(first.rows_written, 5);
  const std::string text = slurp(first.csv_path);
  EXPECT_NE(text.find("\n'=suite,rigid_correction,'=cmd"), std::string::npos) << text;
  EXPECT_NE(text.find(",''quoted,"), std::string::npos) << text;
  o.resume = true;
  const RunSummary again = run_suite(s, o);
  EXPECT_EQ(again.rows_written, 0);
  EXPECT_EQ(again.jobs_resumed, again.jobs_total);
  int duplicates = 0;
  EXPECT_EQ(merge_csv({first.csv_path}, &duplicates), text);
}

// Every cell --resume and merge read back must parse completely: a trial `0abc` was read as
// trial 0 (atoi), so merge dropped a "duplicate" and resume skipped a job.
TEST_F(Harness, ResumeAndMergeRefuseCellsThatDoNotParse) {
  const Suite s = suite(kSmall);
  const RunSummary full = run_suite(s, options("full"));
  const std::string text = slurp(full.csv_path);
  const auto records = csv_parse(text, nullptr);
  const auto& h = records[0];
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"trial", "0abc"},        {"trial", "-1"},         {"trial", "99999999999"},
      {"iterations", "5x"},     {"evaluations", ""},     {"repeats", "1.5"},
      {"objective", "1.5xyz"},  {"solve_time_s", "nan"}, {"metric_objective_gap", "1e999"},
      {"seed", "7 "},           {"noise", "0.01abc"},    {"status", "okk"},
      {"param_points", "4four"}};
  for (const auto& [column, value] : cases) {
    SCOPED_TRACE(column + " = '" + value + "'");
    std::vector<std::vector<std::string>> edited = records;
    edited[2][column_of(h, column)] = value;
    std::string bad;
    for (const auto& r : edited) bad += csv_line(r) + "\n";
    fs::create_directories(dir_ / "bad");
    write("bad/results.csv", bad);
    fs::copy_file(full.meta_path, dir_ / "bad" / "meta.json", fs::copy_options::overwrite_existing);
    const std::string words = "row 3, column '" + column + "'";
    try {
      merge_csv({(dir_ / "bad" / "results.csv").string()}, nullptr);
      ADD_FAILURE() << "merge accepted it";
    } catch (const SuiteError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
    RunOptions o = options("bad");
    o.resume = true;
    try {
      run_suite(s, o);
      ADD_FAILURE() << "resume accepted it";
    } catch (const SuiteError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
}

// merge --require-complete: a shard meta must describe its own CSV, with counts read without
// wrapping. Each tampering below was accepted before (issue 27).
TEST_F(Harness, TamperedShardMetasAreRefused) {
  const Suite s = suite(kSmall);
  std::vector<std::string> parts;
  for (int k = 1; k <= 2; ++k) {
    RunOptions o = options("shards");
    o.shard = k;
    o.shards = 2;
    parts.push_back(run_suite(s, o).csv_path);
  }
  EXPECT_NO_THROW(require_complete_shards(parts));
  const fs::path meta1 = dir_ / "shards" / "meta.shard-1-of-2.json";
  const fs::path meta2 = dir_ / "shards" / "meta.shard-2-of-2.json";
  const std::string good1 = slurp(meta1), good2 = slurp(meta2), csv2 = slurp(parts[1]);
  const auto doc2 = nlohmann::json::parse(good2);
  EXPECT_EQ(doc2["csv_rows"].get<std::int64_t>(), static_cast<std::int64_t>(rows(parts[1]).size()));
  auto refused = [&](const std::string& why) {
    try {
      require_complete_shards(parts);
      ADD_FAILURE() << "accepted; expected: " << why;
    } catch (const SuiteError& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
    write("shards/meta.shard-1-of-2.json", good1);
    write("shards/meta.shard-2-of-2.json", good2);
    write("shards/results.shard-2-of-2.csv", csv2);
  };
  auto with = [&](const fs::path& meta, const std::string& pointer, const std::string& json) {
    auto doc = nlohmann::json::parse(slurp(meta));
    doc[nlohmann::json::json_pointer(pointer)] = nlohmann::json::parse(json);
    write(fs::relative(meta, dir_).string(), doc.dump(2));
  };
  // 2^32 + 2 read into an int is 2: shard 2 of 2 again.
  with(meta2, "/shard/k", "4294967298");
  refused("no valid shard k/n");
  with(meta1, "/shard/n", "4294967298");
  with(meta2, "/shard/n", "4294967298");
  refused("no valid shard k/n");
  with(meta2, "/shard/k", "18446744073709551618");  // 2^64 + 2: not even an integer
  refused("no valid shard k/n");
  with(meta2, "/shard/k", "2.0");
  refused("no valid shard k/n");
  // A complete meta beside a truncated CSV (every row cut, or only the last one).
  write("shards/results.shard-2-of-2.csv", csv2.substr(0, csv2.find('\n') + 1));
  refused("holds 0 rows, but");
  write("shards/results.shard-2-of-2.csv", csv2.substr(0, csv2.rfind('\n', csv2.size() - 2) + 1));
  refused(" rows, but");
  with(meta2, "/csv_rows", "-1");
  refused("no valid csv_rows");
  {
    auto doc = nlohmann::json::parse(good2);
    doc.erase("csv_rows");  // a meta file from before csv_rows
    write("shards/meta.shard-2-of-2.json", doc.dump(2));
    refused("no valid csv_rows");
  }
  // The metas swapped: each k once, but not the k of the CSV beside it.
  write("shards/meta.shard-1-of-2.json", good2);
  write("shards/meta.shard-2-of-2.json", good1);
  refused("says shard 2 of 2, but it is the meta file of results.shard-1-of-2.csv");
  with(meta1, "/status", "[\"complete\"]");
  refused("/status is not a text");
  with(meta1, "/suite/hash", "null");
  refused("no /suite/hash");
  EXPECT_NO_THROW(require_complete_shards(parts));  // restored
}

TEST_F(Harness, ShardsMergeToTheFullRun) {
  const Suite s = suite(kSmall);
  const std::string reference_csv = run_suite(s, options("full")).csv_path;
  const auto reference = rows(reference_csv);
  std::vector<std::string> parts;
  size_t total = 0;
  for (int k = 1; k <= 3; ++k) {
    RunOptions o = options("shards");
    o.shard = k;
    o.shards = 3;
    const RunSummary part = run_suite(s, o);
    EXPECT_EQ(fs::path(part.csv_path).filename(),
              "results.shard-" + std::to_string(k) + "-of-3.csv");
    EXPECT_TRUE(fs::exists(part.meta_path));
    total += rows(part.csv_path).size();
    parts.push_back(part.csv_path);
  }
  EXPECT_EQ(total, reference.size());  // a partition: no row twice, none missing
  // merge --require-complete: every shard once, each meta complete at its top level.
  EXPECT_NO_THROW(require_complete_shards(parts));
  auto refused = [&](const std::vector<std::string>& paths, const std::string& why) {
    try {
      require_complete_shards(paths);
      ADD_FAILURE() << "accepted; expected: " << why;
    } catch (const SuiteError& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  refused({parts[0], parts[2]}, "shards missing from the merge: 2 (of 3)");
  refused({parts[0], parts[1], parts[2], parts[1]}, "shard 2 again");
  refused({parts[0], reference_csv}, "shard 1 of 1, but");  // a whole run is 1 of 1
  refused({parts[0], write("x.csv", "a\n").string()}, "not a results");
  {
    // An interrupted shard whose earlier_runs entry says complete is still interrupted.
    const fs::path meta = fs::path(parts[1]).parent_path() / "meta.shard-2-of-3.json";
    auto doc = nlohmann::json::parse(slurp(meta));
    doc["earlier_runs"] = nlohmann::json::array({{{"status", "complete"}}});
    doc["status"] = "interrupted";
    write(fs::relative(meta, dir_).string(), doc.dump(2));
    refused(parts, "meta.shard-2-of-3.json: the run is \"interrupted\", not complete");
    doc["status"] = "complete";
    doc["suite"]["hash"] = "fnv1a64:0";
    write(fs::relative(meta, dir_).string(), doc.dump(2));
    refused(parts, "shards of different suites");
  }
  parts.push_back(parts.front());  // a duplicate file: its rows are dropped
  int duplicates = 0;
  const fs::path merged = write("merged.csv", merge_csv(parts, &duplicates));
  EXPECT_EQ(duplicates, static_cast<int>(rows(parts.front()).size()));
  const auto all = rows(merged);
  EXPECT_EQ(all.size(), reference.size());
  for (const auto& [key, status] : reference) {
    ASSERT_EQ(all.count(key), 1u);
    EXPECT_EQ(all.at(key), status);  // deterministic solves: the same verdicts
  }
  // A header that differs is refused, naming the file.
  const fs::path other = write("other.csv", "suite,problem\nx,y\n");
  try {
    merge_csv({parts[0], other.string()}, nullptr);
    ADD_FAILURE() << "no error";
  } catch (const SuiteError& e) {
    EXPECT_NE(std::string(e.what()).find("other.csv"), std::string::npos);
  }
}

TEST_F(Harness, TrajectoriesStartEachStepFromThePrevious) {
  const Suite s = suite(R"(
repeats = 1
[[group]]
problem = "stewart_fk"
solvers = ["ceres", "newton", "paper"]
formulations = ["rotvec"]
init = ["previous"]
[group.generate]
steps = 12
noise = 0.0
)");
  const auto jobs = expand(s);
  ASSERT_EQ(jobs.size(), 3u);
  for (const auto& j : jobs) {
    EXPECT_TRUE(j.trajectory);
    ASSERT_EQ(j.rows.size(), 12u);
    EXPECT_EQ(j.rows[11].instance, "trajectory:step=11");
    EXPECT_EQ(j.rows[0].init, j.solver == "paper" ? "none" : "previous");
  }
  // ceres along the trajectory, from the previous step and (for comparison) from home.
  auto iterations_of = [&](const Job& job) {
    const auto out = execute_job(job, "t", {suite_params(s), suite_metrics(s)});
    std::string text = csv_header({suite_params(s), suite_metrics(s)}) + "\n";
    for (const auto& r : out) text += r + "\n";
    const auto records = csv_parse(text, nullptr);
    const auto& h = records.front();
    const size_t status = std::find(h.begin(), h.end(), "status") - h.begin();
    const size_t iterations = std::find(h.begin(), h.end(), "iterations") - h.begin();
    std::vector<int> its;
    for (size_t i = 1; i < records.size(); ++i) {
      EXPECT_EQ(records[i][status], "ok") << job.init << " step " << i - 1;
      its.push_back(std::stoi(records[i][iterations]));
    }
    return its;
  };
  const auto ceres =
      std::find_if(jobs.begin(), jobs.end(), [](const Job& j) { return j.solver == "ceres"; });
  ASSERT_NE(ceres, jobs.end());
  const auto previous = iterations_of(*ceres);
  Job from_home = *ceres;
  from_home.init = "home";
  const auto home = iterations_of(from_home);
  ASSERT_EQ(previous.size(), 12u);
  ASSERT_EQ(home.size(), 12u);
  for (size_t k = 1; k < 12; ++k) {
    EXPECT_LT(previous[k], home[k]) << "step " << k;  // a warm start, step after step
  }
}

// Ctrl-C: the run stops, the CSV holds only whole rows, meta.json says so, and --resume
// completes it.
TEST_F(Harness, InterruptLeavesAValidCsvThatResumeCompletes) {
  const fs::path suite_file = write("slow.toml", R"(
repeats = 3
[[group]]
problem = "rigid_correction"
solvers = ["ipopt:lbfgs", "ipopt"]
[group.generate]
trials = 12
points = 8
noise = 0.01
)");
  const std::string out = (dir_ / "out").string();
  std::vector<std::string> args = {KINBENCH_CLI, "run", "--suite",      suite_file.string(),
                                   "--out",      out,   "--no-progress"};
  auto spawn = [&](const std::vector<std::string>& a) {
    std::vector<char*> argv;
    for (const auto& s : a) argv.push_back(const_cast<char*>(s.c_str()));
    argv.push_back(nullptr);
    // Its own process group, so that the interrupt can go to the whole group, workers
    // included, as Ctrl-C in a terminal (or a batch system's SIGTERM) does.
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attr, 0);
    pid_t pid = 0;
    EXPECT_EQ(posix_spawn(&pid, argv[0], nullptr, &attr, argv.data(), environ), 0);
    posix_spawnattr_destroy(&attr);
    return pid;
  };
  const pid_t pid = spawn(args);
  const fs::path csv = dir_ / "out" / "results.csv";
  for (int i = 0; i < 600; ++i) {  // until 3 rows are in (at most a minute)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    const std::string text = fs::exists(csv) ? slurp(csv) : "";
    if (std::count(text.begin(), text.end(), '\n') >= 4) break;
  }
  ASSERT_EQ(kill(-pid, SIGINT), 0);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const auto partial = rows(csv);         // whole rows only (checked inside)
  const size_t expected = 12u * 2u * 2u;  // 12 instances × 2 solvers × 2 formulations
  EXPECT_GE(partial.size(), 3u);
  for (const auto& [key, st] : partial) {  // no interrupted worker counted as a failure
    EXPECT_NE(st, "crash");
    EXPECT_NE(st, "timeout");
    EXPECT_NE(st, "error");
  }
  EXPECT_LT(partial.size(), expected);
  EXPECT_EQ(nlohmann::json::parse(slurp(dir_ / "out" / "meta.json"))["status"], "interrupted");

  args.push_back("--resume");
  const pid_t again = spawn(args);
  ASSERT_EQ(waitpid(again, &status, 0), again);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  const auto complete = rows(csv);
  EXPECT_EQ(complete.size(), expected);
  for (const auto& [key, st] : partial) EXPECT_EQ(complete.count(key), 1u);
  EXPECT_EQ(nlohmann::json::parse(slurp(dir_ / "out" / "meta.json"))["status"], "complete");
}

// A problem whose reference optimum never finishes (it spins for a minute): the harness
// computes references in its workers, under the watchdog, so the run neither hangs nor computes
// it in the parent. Before (issue #12, item 3): references and instances were built in the
// parent, outside the watchdog's reach.
class SlowReferenceInstance final : public ProblemInstance<double> {
 public:
  const std::string& name() const override { return name_; }
  std::unique_ptr<AnyProblem> formulation(std::string_view) const override {
    throw InputError("no formulations");
  }

 protected:
  std::optional<Direct> run_direct(std::string_view solver, const SolveOptions&) const override {
    if (solver != "exact") return std::nullopt;
    Direct d;
    d.result.status = Status::kOk;
    d.result.raw_status = "closed form";
    d.answer = 0.0;
    return d;
  }
  std::optional<double> decode(std::string_view, const std::vector<double>& x) const override {
    return x[0];
  }
  Judgement judge(const double& x) const override {
    Judgement j;
    j.objective = x * x;
    j.polish_x = {x};
    return j;
  }
  Reference compute_reference() const override {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < until) {
    }
    Reference r;
    r.objective = 0.0;
    r.x = {0.0};
    r.method = "slow";
    r.certified = true;
    return r;
  }
  std::optional<double> from_reference_x(const std::vector<double>& x) const override {
    return x[0];
  }
  std::unique_ptr<AnyProblem> polish_formulation() const override {
    throw InputError("no formulations");
  }
  double scale() const override { return 1.0; }

 private:
  std::string name_ = "slow";
};

TEST_F(Harness, ReferencesAreComputedUnderTheWatchdog) {
  static const bool registered = [] {
    ProblemEntry e;
    e.name = "test_slow_reference";
    e.description = "a reference that takes a minute (tests/harness_test.cc)";
    e.direct_solvers = {{"exact", ""}};
    e.from_json = [](const nlohmann::json&) -> std::unique_ptr<Instance> {
      return std::make_unique<SlowReferenceInstance>();
    };
    register_problem(e);
    return true;
  }();
  ASSERT_TRUE(registered);
  const fs::path slow = write("slow.json", "{}");
  const Suite s = suite(std::string(R"(
repeats = 1
time_limit_s = 0.2
[[group]]
problem = "test_slow_reference"
files = [")") + slow.string() +
                        R"("]
[[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
files = [")" + kCase1 + "\"]\n");
  RunOptions o = options("out");
  o.grace_s = 0.5;
  const auto t0 = std::chrono::steady_clock::now();
  const RunSummary summary = run_suite(s, o);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(wall, 10.0);  // cut at (1 + 1) × 0.2 s + 0.5 s, not a minute
  EXPECT_EQ(summary.rows_written, 2);
  const std::string text = slurp(summary.csv_path);
  const auto records = csv_parse(text, nullptr);
  ASSERT_EQ(records.size(), 3u);
  std::map<std::string, std::vector<std::string>> by_problem;
  const size_t status = column_of(records[0], "status"), reason = column_of(records[0], "reason");
  for (size_t i = 1; i < records.size(); ++i) {
    by_problem[records[i][column_of(records[0], "problem")]] = records[i];
  }
  EXPECT_EQ(by_problem["test_slow_reference"][status], "timeout");
  EXPECT_NE(by_problem["test_slow_reference"][reason].find("reference optimum was not found"),
            std::string::npos)
      << by_problem["test_slow_reference"][reason];
  EXPECT_EQ(by_problem["rigid_correction"][status], "ok");
  const auto meta = nlohmann::json::parse(slurp(summary.meta_path));
  EXPECT_EQ(meta["status"], "complete");
  EXPECT_EQ(meta["references"]["rigid_correction"]["instances"], 1);
  EXPECT_FALSE(meta["references"].contains("test_slow_reference"));
}

// A reference known before any worker (an instance file's "reference", checked when read) is
// counted in meta.json like those the workers compute.
TEST_F(Harness, MetaCountsReferencesReadFromInstanceFiles) {
  const ProblemEntry& entry = *find_problem("rigid_correction");
  nlohmann::json doc = generate_instance(entry, {{"points", 5}});
  doc["reference"] = entry.from_json(doc)->reference().to_json();
  doc["reference"].erase("time_s");
  const fs::path file = write("with_reference.json", doc.dump());
  const Suite s = suite(std::string("[[group]]\nproblem = \"rigid_correction\"\nsolvers = "
                                    "[\"kabsch\"]\nfiles = [\"") +
                        file.string() + "\", \"" + kCase1 + "\"]\n");
  const RunSummary summary = run_suite(s, options("out"));
  EXPECT_EQ(summary.rows_written, 2);
  const auto meta = nlohmann::json::parse(slurp(summary.meta_path));
  EXPECT_EQ(meta["references"]["rigid_correction"]["instances"], 2);
  EXPECT_EQ(meta["references"]["rigid_correction"]["certified"], 2);
}

}  // namespace
}  // namespace kinbench

namespace kinbench {
namespace {

// RunOptions::memory_limit_bytes (kinbench run --memory-limit): a solve that needs more memory
// than its worker may have becomes an `error` row naming the failed allocation, and the run
// goes on with the next job. Here Ceres is told to use dense QR on 400 markers: a 2400 × 1206
// Jacobian and its factorisation, more than 40 MB, against 10 MB allowed beyond what the worker
// starts with. (On 2000 markers Ceres now declines a dense solver its size model says the
// limit cannot hold, docs/backend-options.md, "Bounds".)
TEST_F(Harness, AWorkerBeyondItsMemoryLimitIsARowNotASwapStorm) {
  const Suite s = suite(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = [{ name = "ceres", label = "ceres:dense", options = { linear_solver_type = "DENSE_QR" } },
           "kabsch"]
[group.generate]
points = [400, 6]
noise = 0.01
)");
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator aborts where malloc would return null: the "
                  "limit is tested in the release build";
#endif
  RunOptions o = options("out");
  o.memory_limit_bytes = 10e6;
  const RunSummary summary = run_suite(s, o);
  ASSERT_EQ(summary.rows_written, 4);
  const auto records = csv_parse(slurp(summary.csv_path), nullptr);
  const size_t solver = column_of(records[0], "solver"), status = column_of(records[0], "status"),
               points = column_of(records[0], "param_points"),
               reason = column_of(records[0], "reason");
  for (size_t i = 1; i < records.size(); ++i) {
    const auto& r = records[i];
    SCOPED_TRACE(r[solver] + " on " + r[points] + " markers: " + r[reason]);
    if (r[solver] == "ceres:dense" && r[points] == "400") {
      EXPECT_EQ(r[status], "error");
      EXPECT_NE(r[reason].find("bad_alloc"), std::string::npos);
    } else {
      EXPECT_EQ(r[status], "ok");
    }
  }
  EXPECT_GT(nlohmann::json::parse(slurp(summary.meta_path))["jobs"]["memory_limit_bytes"], 0.0);
}

// Status and reason by solver, from a run's CSV (one row per solver).
std::map<std::string, std::vector<std::string>> by_solver(const std::string& csv) {
  const auto records = csv_parse(slurp(csv), nullptr);
  std::map<std::string, std::vector<std::string>> out;
  const size_t solver = column_of(records[0], "solver"), status = column_of(records[0], "status"),
               reason = column_of(records[0], "reason"), raw = column_of(records[0], "raw_status");
  for (size_t i = 1; i < records.size(); ++i) {
    out[records[i][solver]] = {records[i][status], records[i][reason], records[i][raw]};
  }
  return out;
}

// Issue 27: a row during whose solves an allocation failed is `error` "out of memory (limit
// ...)", whatever the solver then claimed; its claim stays in raw_status and the reason. A solver
// that catches the failure and claims success, one that aborts after it (the parent learns of
// the failure from the page it shares with the worker), and Ipopt, whose MUMPS fails to
// allocate its workspace under 2 MiB. Before: test:oom's claim stood, test:oom-abort was a
// `crash`, ipopt `failed` with Error_In_Step_Computation (36 rows of the paper suite so).
TEST_F(Harness, AFailedAllocationMakesTheRowOutOfMemoryWhateverTheSolverClaims) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator aborts where malloc would return null (and "
                  "kinbench counts no failed allocation under it): tested in the release build";
#endif
  EXPECT_TRUE(allocation_failures_counted());
  testing::register_faulty_solvers();
  const Suite s = suite(std::string(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
formulations = ["reduced"]
solvers = ["kabsch", "test:oom", "test:oom-abort"]
files = [")") + kCase1 + "\"]\n");
  RunOptions o = options("faulty");
  o.memory_limit_bytes = 300e6;  // test:oom asks for 1 TiB
  const auto rows = by_solver(run_suite(s, o).csv_path);
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows.at("kabsch")[0], "ok");
  for (const char* solver : {"test:oom", "test:oom-abort"}) {
    const auto& r = rows.at(solver);
    SCOPED_TRACE(std::string(solver) + ": " + r[0] + ", " + r[1] + ", " + r[2]);
    EXPECT_EQ(r[0], "error");
    // (300e6 bytes; the warm-up and the timed solve each fail once, the abort ends the first.)
    EXPECT_EQ(r[1].rfind("out of memory (limit 286 MiB beyond the worker's start): ", 0), 0u);
  }
  EXPECT_EQ(rows.at("test:oom")[2], "FAULTY_CONVERGED");  // its claim
  EXPECT_NE(rows.at("test:oom")[1].find("the solver then reported "), std::string::npos);
  EXPECT_NE(rows.at("test:oom-abort")[1].find("then the worker died of signal 6"),
            std::string::npos);

  // Ipopt on Choo's case 1 with 2 MiB beyond the worker's start, through the CLI: in a fresh
  // process (here the workers would inherit the free heap earlier tests left, and allocate
  // from it without adding address space).
  const CliRun cli =
      run("run --problem rigid_correction --solver ipopt --solver kabsch --input " +
          std::string(kCase1) + " --repeats 1 --memory-limit 0.001953125 --no-progress --out " +
          (dir_ / "ipopt").string());
  ASSERT_EQ(cli.code, 0) << cli.err;
  const auto ipopt_rows = by_solver((dir_ / "ipopt" / "results.csv").string());
  const auto& r = ipopt_rows.at("ipopt");
  SCOPED_TRACE(r[0] + ", " + r[1] + ", " + r[2]);
  EXPECT_EQ(r[0], "error");
  EXPECT_EQ(r[1].rfind("out of memory (limit 2 MiB beyond the worker's start): ", 0), 0u);
  EXPECT_FALSE(r[2].empty());  // Ipopt's own status
  EXPECT_EQ(ipopt_rows.at("kabsch")[0], "ok");
}

// A worker that cannot have its memory limit (here: an inherited RLIMIT_AS that leaves it less
// than the minimum) stops the run with WorkerError; its job gets no row. Before (issue 27): each
// worker exited with code 6 and every row became `error` "the worker exited with code 6", in a
// run that ended normally. In a child process: the test lowers its own hard limit.
TEST_F(Harness, AWorkerThatCannotHaveItsMemoryLimitStopsTheRun) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves its shadow memory in the address space";
#endif
  const Suite s = suite(std::string("[[group]]\nproblem = \"rigid_correction\"\nsolvers = "
                                    "[\"kabsch\"]\nfiles = [\"") +
                        kCase1 + "\"]\n");
  const std::vector<Job> jobs = expand(s);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    // What this process maps now (VmSize), and 64 MiB more: less than a worker needs.
    double pages = 0.0;
    if (FILE* statm = std::fopen("/proc/self/statm", "r")) {
      if (std::fscanf(statm, "%lf", &pages) != 1) _exit(10);
      std::fclose(statm);
    }
    const auto bytes =
        static_cast<rlim_t>(pages * static_cast<double>(sysconf(_SC_PAGESIZE)) + (64 << 20));
    const struct rlimit limit = {bytes, bytes};
    if (setrlimit(RLIMIT_AS, &limit) != 0) _exit(10);
    WorkerSettings settings{s.name, {suite_params(s), suite_metrics(s)}};
    settings.memory_limit_bytes = 1e9;
    int rows = 0;
    WorkerEvents events;
    events.row = [&](const Job&, size_t, const std::string&) { ++rows; };
    events.reference = [](const Job&, const Instance&) {};
    events.stop = [] { return false; };
    events.tick = [] {};
    try {
      run_workers(jobs, {0}, settings, events);
    } catch (const std::exception& e) {  // WorkerError
      const std::string what = e.what();
      _exit(rows == 0 && what.find("cannot have its memory limit") != std::string::npos &&
                    what.find("ulimit -v") != std::string::npos
                ? 0
                : 11);
    }
    _exit(rows > 0 ? 12 : 13);  // no error: the rows were made of it
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "10: setrlimit, 11: another error, 12: rows were made";
}

// --jobs is bounded by the cores and by the memory a worker needs at least (issue 27: --jobs
// 10000 forked every job at once, each worker under a 2 MB default limit).
TEST_F(Harness, WorkersAreBoundedByTheCoresAndTheMemory) {
  const double gib = 1024.0 * 1024 * 1024;
  EXPECT_EQ(check_workers(2, 2, 16 * gib), "");
  EXPECT_NE(check_workers(3, 2, 16 * gib).find("3 workers, but this process may run on 2 cores"),
            std::string::npos);
  // 80 % of 4 GiB is 12.8 workers of 256 MiB.
  EXPECT_EQ(check_workers(12, 64, 4 * gib), "");
  const std::string why = check_workers(13, 64, 4 * gib);
  EXPECT_NE(why.find("less than the 256 MiB a worker needs at least; at most 12"),
            std::string::npos)
      << why;
  const Suite s = suite(std::string("[[group]]\nproblem = \"rigid_correction\"\nsolvers = "
                                    "[\"kabsch\"]\nfiles = [\"") +
                        kCase1 + "\"]\n");
  RunOptions o = options("many");
  o.jobs = usable_cores() + 1;
  EXPECT_THROW(run_suite(s, o), SuiteError);
  EXPECT_FALSE(fs::exists(dir_ / "many"));
}

// A worker's write to a closed pipe (a backend that prints, with the harness's stdout closed) is
// a failed write, not the worker's death: workers ignore SIGPIPE and SIGXFSZ whatever the
// program around run_suite set. Before (issue 27): test:prints was a `crash` (signal 13). In a
// child process, whose stdout is a pipe nobody reads.
TEST_F(Harness, AWorkerThatWritesToAClosedPipeIsNotACrash) {
  testing::register_faulty_solvers();
  const Suite s = suite(std::string(R"(
repeats = 1
[[group]]
problem = "rigid_correction"
formulations = ["reduced"]
solvers = ["test:prints"]
files = [")") + kCase1 + "\"]\n");
  const RunOptions o = options("prints");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    int fds[2];
    if (pipe(fds) != 0) _exit(10);
    ::close(fds[0]);
    dup2(fds[1], STDOUT_FILENO);
    signal(SIGPIPE, SIG_DFL);
    try {
      const auto rows = by_solver(run_suite(s, o).csv_path);
      // Its claim judged (wrong_solution: its x is the start), not a crash.
      _exit(rows.count("test:prints") && rows.at("test:prints")[0] == "wrong_solution" ? 0 : 11);
    } catch (...) {
      _exit(12);
    }
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0) << slurp(dir_ / "prints" / "results.csv");
}

}  // namespace
}  // namespace kinbench
