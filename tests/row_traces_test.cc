// Issue 29, items 1 and 2: every timed sample in the row (solve_times_s and the spread columns),
// and each row's traced replay in traces.csv, written before its row, kept whole across a
// resume and a merge.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "bench/csv.h"
#include "bench/record.h"
#include "bench/runner.h"
#include "bench/suite.h"
#include "bench/trace_rows.h"
#include "testing/scratch.h"

namespace kinbench {
namespace {

namespace fs = std::filesystem;
using testing::slurp;

// The records of a CSV by column name: one map per row.
std::vector<std::map<std::string, std::string>> table(const fs::path& csv) {
  const std::string text = slurp(csv);
  size_t complete = 0;
  const auto records = csv_parse(text, &complete);
  EXPECT_EQ(complete, text.size()) << csv;
  std::vector<std::map<std::string, std::string>> out;
  for (size_t i = 1; i < records.size(); ++i) {
    std::map<std::string, std::string> row;
    for (size_t c = 0; c < records.front().size() && c < records[i].size(); ++c) {
      row[records.front()[c]] = records[i][c];
    }
    out.push_back(row);
  }
  return out;
}

std::string key_of(const std::map<std::string, std::string>& r) {
  return RowId{r.at("problem"), r.at("instance"),       r.at("formulation"),
               r.at("solver"),  r.at("solver_options"), std::stoi(r.at("trial")),
               r.at("seed"),    r.at("noise"),          r.at("init")}
      .key();
}

std::vector<double> samples_of(const std::string& cell) {
  std::vector<double> out;
  size_t from = 0;
  while (!cell.empty() && from <= cell.size()) {
    const size_t to = std::min(cell.find(';', from), cell.size());
    out.push_back(std::stod(cell.substr(from, to - from)));
    from = to + 1;
  }
  return out;
}

// Direct solvers, a backend with iterates, and a trajectory (init previous), on two problems.
constexpr const char* kSuite = R"(name = "traces"
repeats = 3
[[group]]
problem = "rigid_correction"
solvers = ["paper", "kabsch", "ceres"]
[group.generate]
trials = 2
seed = 3
points = 3
noise = 0.01
[[group]]
problem = "stewart_fk"
solvers = ["paper", "ceres", "tiny"]
formulations = ["rotvec"]
init = ["home"]
[group.generate]
trials = 2
noise = 0.001
)";

class RowTraces : public testing::ScratchDirTest {
 protected:
  Suite suite(const std::string& toml = kSuite) {
    return read_suite(write("suite.toml", toml).string(), dir_.string());
  }
  RunOptions options(const std::string& out) {
    RunOptions o;
    o.out_dir = (dir_ / out).string();
    o.progress = false;
    return o;
  }
};

// numpy.quantile's default (linear) on [1, 2, 3, 4]: 1.75 and 3.25 at the quartiles.
TEST(Quantile, IsNumpysLinearInterpolation) {
  const std::vector<double> s = {1.0, 2.0, 3.0, 4.0};
  EXPECT_DOUBLE_EQ(quantile(s, 0.25), 1.75);
  EXPECT_DOUBLE_EQ(quantile(s, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile(s, 0.75), 3.25);
  EXPECT_DOUBLE_EQ(quantile(s, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(quantile(s, 1.0), 4.0);
  EXPECT_DOUBLE_EQ(quantile({7.0}, 0.25), 7.0);
  EXPECT_TRUE(std::isnan(quantile({}, 0.5)));
}

TEST(Csv, SolveTimesMustBeSemicolonSeparatedFiniteNumbers) {
  const std::vector<std::string> header = {"solve_times_s"};
  EXPECT_NO_THROW(checked_record(header, {"1e-06;2e-06"}, "f"));
  EXPECT_NO_THROW(checked_record(header, {""}, "f"));
  EXPECT_THROW(checked_record(header, {"1e-06;x"}, "f"), SuiteError);
  EXPECT_THROW(checked_record(header, {"1e-06;"}, "f"), SuiteError);
  EXPECT_THROW(checked_record(header, {"nan"}, "f"), SuiteError);
}

// Every row keeps each of its timed solves; the median, minimum, quartiles and maximum are read
// off them. Before (issue 29): only the median and the minimum were kept.
TEST_F(RowTraces, EveryRowKeepsEachTimedSampleAndItsSpread) {
  const RunSummary summary = run_suite(suite(), options("out"));
  const auto rows = table(summary.csv_path);
  ASSERT_EQ(rows.size(), 2u * 3u + 2u * 3u);
  for (const auto& r : rows) {
    SCOPED_TRACE(key_of(r));
    // The paper's closed forms are `inaccurate` on noisy data (not the least-squares optimum).
    ASSERT_TRUE(r.at("status") == "ok" || r.at("status") == "inaccurate") << r.at("status");
    std::vector<double> s = samples_of(r.at("solve_times_s"));
    ASSERT_EQ(s.size(), 3u);
    EXPECT_EQ(r.at("repeats"), "3");
    std::sort(s.begin(), s.end());
    EXPECT_DOUBLE_EQ(std::stod(r.at("solve_time_s")), s[1]);
    EXPECT_DOUBLE_EQ(std::stod(r.at("solve_time_min_s")), s[0]);
    EXPECT_DOUBLE_EQ(std::stod(r.at("solve_time_max_s")), s[2]);
    EXPECT_DOUBLE_EQ(std::stod(r.at("solve_time_q1_s")), 0.5 * (s[0] + s[1]));
    EXPECT_DOUBLE_EQ(std::stod(r.at("solve_time_q3_s")), 0.5 * (s[1] + s[2]));
  }
}

// Every row with an answer has a trace in traces.csv: points in order, times and evaluations
// non-decreasing, one final point last, which is the row's own answer (same objective, same
// x); a direct method's is one point at the row's median time.
TEST_F(RowTraces, EveryAnsweredRowHasATraceEndingAtItsAnswer) {
  const RunSummary summary = run_suite(suite(), options("out"));
  ASSERT_EQ(summary.traces_path, (dir_ / "out" / "traces.csv").string());
  const auto rows = table(summary.csv_path);
  std::map<std::string, std::vector<std::map<std::string, std::string>>> traces;
  for (const auto& p : table(summary.traces_path)) {
    EXPECT_EQ(p.at("suite"), "traces");
    traces[key_of(p)].push_back(p);
  }
  ASSERT_EQ(traces.size(), rows.size());
  for (const auto& r : rows) {
    SCOPED_TRACE(key_of(r));
    const auto& points = traces[key_of(r)];
    ASSERT_FALSE(points.empty());
    double t = 0.0;
    int evaluations = 0;
    for (size_t k = 0; k < points.size(); ++k) {
      EXPECT_EQ(points[k].at("point"), std::to_string(k));
      EXPECT_EQ(points[k].at("final"), k + 1 == points.size() ? "1" : "0");
      EXPECT_GE(std::stod(points[k].at("time_s")), t);
      t = std::stod(points[k].at("time_s"));
      EXPECT_GE(std::stoi(points[k].at("evaluations")), evaluations);
      evaluations = std::stoi(points[k].at("evaluations"));
    }
    const auto& last = points.back();
    EXPECT_EQ(last.at("x_matches_row"), "1");
    EXPECT_EQ(last.at("feasible"), "1");
    EXPECT_NEAR(std::stod(last.at("objective")), std::stod(r.at("objective")),
                1e-12 * std::stod(r.at("objective")));
    EXPECT_EQ(std::stod(last.at("objective_gap")), std::stod(r.at("metric_objective_gap")));
    EXPECT_EQ(last.at("iteration"), r.at("iterations"));
    EXPECT_EQ(last.at("evaluations"), r.at("evaluations"));
    if (r.at("formulation") == "closed_form") {
      ASSERT_EQ(points.size(), 1u);
      EXPECT_EQ(last.at("time_s"), r.at("solve_time_s"));
      EXPECT_EQ(last.at("parameters"), "0");
    } else {
      EXPECT_GT(std::stoi(last.at("parameters")), 0);
    }
  }
  const nlohmann::json meta = nlohmann::json::parse(slurp(summary.meta_path));
  EXPECT_EQ(meta["traces"], "traces.csv");
}

TEST_F(RowTraces, NoTraceWritesNoTracesFile) {
  RunOptions o = options("out");
  o.trace = false;
  const RunSummary summary = run_suite(suite(), o);
  EXPECT_TRUE(summary.traces_path.empty());
  EXPECT_FALSE(fs::exists(dir_ / "out" / "traces.csv"));
  EXPECT_TRUE(nlohmann::json::parse(slurp(summary.meta_path))["traces"].is_null());
}

// A run killed after writing rows' traces but before the rows: --resume drops those traces, so
// the rerun's lines are not duplicates, and every row again has exactly one trace. Before
// (issue 29): there were no traces.
TEST_F(RowTraces, ResumeKeepsOneTracePerRowOfTheResultsCsv) {
  const Suite s = suite();
  const RunSummary full = run_suite(s, options("full"));
  const std::string text = slurp(full.csv_path);
  size_t cut = 0;
  for (int line = 0; line < 5; ++line) cut = text.find('\n', cut) + 1;  // header and 4 rows
  fs::create_directories(dir_ / "partial");
  std::ofstream(dir_ / "partial" / "results.csv", std::ios::binary) << text.substr(0, cut);
  fs::copy_file(full.meta_path, dir_ / "partial" / "meta.json");
  // Every trace of the full run, plus a torn line: as if killed while writing the fifth's.
  std::ofstream(dir_ / "partial" / "traces.csv", std::ios::binary)
      << slurp(full.traces_path) << "traces,stewart_fk,x";
  RunOptions again = options("partial");
  again.resume = true;
  const RunSummary resumed = run_suite(s, again);
  EXPECT_EQ(resumed.rows_written, static_cast<int>(table(full.csv_path).size()) - 4);
  std::map<std::string, int> finals;
  for (const auto& p : table(resumed.traces_path)) finals[key_of(p)] += p.at("final") == "1";
  const auto rows = table(resumed.csv_path);
  ASSERT_EQ(finals.size(), rows.size());
  for (const auto& r : rows) EXPECT_EQ(finals[key_of(r)], 1) << key_of(r);
}

TEST_F(RowTraces, ResumeRefusesAForeignTracesFile) {
  const Suite s = suite();
  const RunSummary full = run_suite(s, options("full"));
  write("full/traces.csv", "a,b\n1,2\n");
  RunOptions again = options("full");
  again.resume = true;
  EXPECT_THROW(run_suite(s, again), SuiteError);
  EXPECT_EQ(slurp(dir_ / "full" / "traces.csv"), "a,b\n1,2\n");  // never overwritten
}

// Merging shards' traces keeps each row's lines once (from the first file that has the row)
// and refuses a torn file.
TEST_F(RowTraces, MergeKeepsEachRowsTraceOnce) {
  const Suite s = suite();
  std::vector<std::string> parts;
  for (int k = 1; k <= 2; ++k) {
    RunOptions o = options("out");
    o.shard = k;
    o.shards = 2;
    o.sharded = true;
    parts.push_back(traces_path_of(run_suite(s, o).csv_path));
  }
  const RunSummary full = run_suite(s, options("full"));
  EXPECT_EQ(fs::path(parts[0]).filename(), "traces.shard-1-of-2.csv");
  // The first shard twice: its rows are not traced twice.
  const std::string merged = merge_traces({parts[0], parts[1], parts[0]});
  const fs::path out = write("merged.csv", merged);
  std::map<std::string, int> finals, expected;
  for (const auto& p : table(out)) finals[key_of(p)] += p.at("final") == "1";
  for (const auto& p : table(full.traces_path)) expected[key_of(p)] += p.at("final") == "1";
  EXPECT_EQ(finals, expected);
  write("torn.csv", slurp(parts[0]) + "traces,x");
  EXPECT_THROW(merge_traces({(dir_ / "torn.csv").string()}), SuiteError);
}

TEST(TracesPath, IsBesideTheResultsCsv) {
  EXPECT_EQ(traces_path_of("out/results.csv"), "out/traces.csv");
  EXPECT_EQ(traces_path_of("out/results.shard-2-of-4.csv"), "out/traces.shard-2-of-4.csv");
  EXPECT_EQ(traces_path_of("merged.csv"), "merged.traces.csv");
}

}  // namespace
}  // namespace kinbench
