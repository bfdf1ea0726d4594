// `kinbench submit` (issue 13): the script docs/cluster.md shows is the one submit writes; the
// scripts run as SLURM would run them; sbatch's answers (ids, refusals, silence, absence) become
// one clear line each. A fake `sbatch` on PATH stands in for SLURM here; scripts/slurm-test
// (ctest label `slurm`) runs the real thing.
#include "bench/submit.h"

#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/stat.h>

#include <filesystem>
#include <stdexcept>
#include <string>

#include "testing/scratch.h"

namespace kinbench {
namespace {
namespace fs = std::filesystem;
using testing::CliRun;
using testing::slurp;

class Submit : public testing::ScratchDirTest {
 protected:
  void SetUp() override {
    ScratchDirTest::SetUp();
    path_ = getenv("PATH") ? getenv("PATH") : "";
  }
  void TearDown() override {
    setenv("PATH", path_.c_str(), 1);
    unsetenv("KINBENCH_SBATCH_TIMEOUT_S");
    ScratchDirTest::TearDown();
  }
  // A fake sbatch in DIR/bin, first on PATH: it appends its arguments to DIR/sbatch.log and runs
  // `body` (a shell snippet; $n is the number of the call, from 1).
  void fake_sbatch(const std::string& body) {
    fs::create_directories(dir_ / "bin");
    const fs::path f = write("bin/sbatch",
                             "#!/bin/bash\n"
                             "echo \"$*\" >>'" +
                                 (dir_ / "sbatch.log").string() +
                                 "'\n"
                                 "n=$(wc -l <'" +
                                 (dir_ / "sbatch.log").string() + "')\n" + body + "\n");
    fs::permissions(f, fs::perms::owner_all);
    setenv("PATH", ((dir_ / "bin").string() + ":" + path_).c_str(), 1);
  }
  std::string path_;
};

// The text between "==> PATH <==" and the next such line of `submit --dry-run`.
std::string section(const std::string& out, const std::string& path) {
  const std::string head = "==> " + path + " <==\n";
  const size_t a = out.find(head);
  if (a == std::string::npos) return "";
  const size_t b = out.find("\n==> ", a + head.size());
  return out.substr(a + head.size(), b == std::string::npos ? b : b - a - head.size());
}

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (size_t at = 0; (at = s.find(from, at)) != std::string::npos; at += to.size()) {
    s.replace(at, from.size(), to);
  }
}

// docs/cluster.md, "The script": the page shows the template rendered with its example values,
// line for line (16 shards of `default`, out/ relative, the binary under /shared/kinbench).
TEST_F(Submit, TheDocsScriptIsTheTemplate) {
  const std::string doc = slurp(fs::path(KINBENCH_SOURCE_DIR) / "docs/cluster.md");
  const std::string open = "```bash\n#!/bin/bash\n";
  size_t a = doc.find(open);
  while (a != std::string::npos &&
         doc.substr(a, doc.find("\n```\n", a) - a).find("#SBATCH --array=") == std::string::npos) {
    a = doc.find(open, a + 1);
  }
  ASSERT_NE(a, std::string::npos) << "docs/cluster.md has no sbatch block";
  a += 8;  // past ```bash\n
  const std::string block = doc.substr(a, doc.find("\n```\n", a) + 1 - a);

  const fs::path out = dir_ / "out";
  const CliRun r = run("submit --suite default --shards 16 --out " + out.string() + " --dry-run");
  ASSERT_EQ(r.code, 0) << r.err;
  std::string script = section(r.out, out.string() + "/submit.sbatch");
  ASSERT_FALSE(script.empty()) << r.out;
  replace_all(script, out.string(), "out");
  replace_all(script, "KB=" + fs::canonical(KINBENCH_CLI).string(),
              "KB=/shared/kinbench/build/release/kinbench");
  EXPECT_EQ(script, block);
  EXPECT_FALSE(fs::exists(out)) << "--dry-run wrote " << out;
}

// Issue 28: submit takes run's overrides of the rows' settings and passes them to every task
// (so every shard, and their merge, has the same suite hash). Before, submit had no such flags.
TEST_F(Submit, PassesTheRowSettingsOverridesToEveryTask) {
  const fs::path out = dir_ / "over";
  const CliRun r = run("submit --suite paper --shards 2 --out " + out.string() +
                       " --repeats 1 --time-limit 2.5 --max-iterations 40 --target-gap 1e-4"
                       " --dry-run");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string script = section(r.out, out.string() + "/submit.sbatch");
  EXPECT_NE(script.find("--resume --no-progress --repeats 1 --time-limit 2.5 --max-iterations 40 "
                        "--target-gap 1e-04 &"),
            std::string::npos)
      << script;
  // A value out of run's range is refused here, in one line.
  const CliRun bad =
      run("submit --suite paper --shards 2 --out " + out.string() + " --repeats 0 --dry-run");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--repeats"), std::string::npos) << bad.err;
}

TEST_F(Submit, TimeLimitsInSbatchFormats) {
  EXPECT_EQ(slurm_time_seconds("30"), 1800);
  EXPECT_EQ(slurm_time_seconds("1:30"), 90);
  EXPECT_EQ(slurm_time_seconds("01:00:00"), 3600);
  EXPECT_EQ(slurm_time_seconds("2-0"), 2 * 86400);
  EXPECT_EQ(slurm_time_seconds("1-2:3"), 86400 + 2 * 3600 + 3 * 60);
  EXPECT_EQ(slurm_time_seconds("1-2:3:4"), 86400 + 2 * 3600 + 3 * 60 + 4);
  for (const char* bad : {"", "0", "0:0", "abc", "1:2:3:4", "-5", "1-", "1-2:3:4:5", "unlimited",
                          "1.5", " 1", "9999999999"}) {
    EXPECT_THROW(slurm_time_seconds(bad), std::invalid_argument) << "'" << bad << "'";
  }
  EXPECT_EQ(signal_lead_seconds(3600), 120);
  EXPECT_EQ(signal_lead_seconds(600), 120);
  EXPECT_EQ(signal_lead_seconds(60), 12);
  EXPECT_EQ(signal_lead_seconds(3), 1);
}

TEST_F(Submit, ShellWordsAreQuotedOnlyWhenNeeded) {
  EXPECT_EQ(shell_word("/opt/kb/bin/kinbench"), "/opt/kb/bin/kinbench");
  EXPECT_EQ(shell_word("/my suites/a.toml"), "'/my suites/a.toml'");
  EXPECT_EQ(shell_word("it's"), "'it'\\''s'");
  EXPECT_EQ(shell_word("$(rm -rf /)"), "'$(rm -rf /)'");
}

// The scripts written, the sbatch calls made (the merge after the array, afterok, killed when
// never satisfiable), the ids printed.
TEST_F(Submit, SubmitsTheArrayThenTheMerge) {
  fake_sbatch("echo $((41 + n))");
  const fs::path out = dir_ / "o";
  const CliRun r = run("submit --suite paper --shards 3 --out " + out.string() +
                       " --jobs 2 --time 30 --partition short --sbatch-arg=--account=proj");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, "array 42\nmerge 43\n");
  const std::string shards = slurp(out / "submit.sbatch"), merge = slurp(out / "merge.sbatch");
  for (const char* line : {"#SBATCH --array=1-3\n", "#SBATCH --cpus-per-task=2\n",
                           "#SBATCH --time=30\n", "#SBATCH --partition=short\n",
                           "#SBATCH --account=proj\n", "#SBATCH --signal=B:TERM@120\n"}) {
    EXPECT_NE(shards.find(line), std::string::npos) << line << "\n" << shards;
  }
  EXPECT_NE(merge.find("#SBATCH --partition=short\n#SBATCH --account=proj\n"), std::string::npos)
      << merge;
  EXPECT_NE(merge.find("--require-complete " + out.string() + "/results.shard-{1..3}-of-3.csv"),
            std::string::npos)
      << merge;
  const std::string calls = slurp(dir_ / "sbatch.log");
  EXPECT_EQ(calls, "--parsable " + (out / "submit.sbatch").string() +
                       "\n--parsable --dependency=afterok:42 --kill-on-invalid-dep=yes " +
                       (out / "merge.sbatch").string() + "\n");
  // Both are valid bash.
  EXPECT_EQ(std::system(("bash -n " + (out / "submit.sbatch").string()).c_str()), 0);
  EXPECT_EQ(std::system(("bash -n " + (out / "merge.sbatch").string()).c_str()), 0);
}

// The scripts as SLURM runs them (its environment variables set by hand): each task runs its
// shard, and the merge script merges them, refusing while a shard is missing.
TEST_F(Submit, TheScriptsRunTheShardsAndMergeThem) {
  const fs::path suite = write("small suite.toml", R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["kabsch", "ceres"]
[group.generate]
trials = 2
seed = 3
points = [4, 5]
)");
  const fs::path out = dir_ / "o";
  const CliRun r = run("submit --suite '" + suite.string() + "' --shards 2 --out " + out.string() +
                       " --dry-run");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("--suite '" + suite.string() + "'"), std::string::npos) << r.out;
  fs::create_directories(out);
  write("o/submit.sbatch", section(r.out, out.string() + "/submit.sbatch"));
  write("o/merge.sbatch", section(r.out, out.string() + "/merge.sbatch"));
  auto task = [&](int k) {
    return std::system(("SLURM_ARRAY_TASK_ID=" + std::to_string(k) +
                        " SLURM_ARRAY_TASK_COUNT=2 SLURM_CPUS_PER_TASK=1 bash " +
                        (out / "submit.sbatch").string() + " >" + (dir_ / "task.log").string() +
                        " 2>&1")
                           .c_str());
  };
  const std::string merge =
      "bash " + (out / "merge.sbatch").string() + " 2>" + (dir_ / "merge.err").string();
  ASSERT_EQ(task(1), 0) << slurp(dir_ / "task.log");
  EXPECT_NE(slurp(dir_ / "task.log").find("shard 1/2: kinbench exited 0"), std::string::npos)
      << slurp(dir_ / "task.log");
  EXPECT_NE(std::system(merge.c_str()), 0);  // shard 2 is not there yet
  EXPECT_FALSE(fs::exists(out / "merged.csv"));
  ASSERT_EQ(task(2), 0) << slurp(dir_ / "task.log");
  ASSERT_EQ(std::system(merge.c_str()), 0) << slurp(dir_ / "merge.err");
  const std::string merged = slurp(out / "merged.csv");
  // 2 grid points × 2 trials × 2 solvers, plus the header.
  EXPECT_EQ(std::count(merged.begin(), merged.end(), '\n'), 9) << merged;
}

// One line on stderr and exit 2 for each way submit cannot go on; nothing submitted twice.
TEST_F(Submit, ClearErrors) {
  const std::string args = "submit --suite paper --shards 2 --out " + (dir_ / "o").string();
  auto expect_error = [&](const std::string& extra, const std::string& says) {
    const CliRun r = run(args + extra);
    EXPECT_EQ(r.code, 2) << extra << ": " << r.err;
    EXPECT_NE(r.err.find(says), std::string::npos) << extra << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  };
  setenv("PATH", (dir_ / "nothing-here").c_str(), 1);
  expect_error("", "sbatch is not on PATH");
  setenv("PATH", path_.c_str(), 1);

  fake_sbatch("echo 'sbatch: error: invalid partition specified: nope' >&2; exit 1");
  expect_error(" --partition nope", "sbatch refused " + (dir_ / "o/submit.sbatch").string() +
                                        ": sbatch: error: invalid partition specified: nope");
  fs::remove(dir_ / "sbatch.log");
  fake_sbatch("if [ $n -eq 1 ]; then echo 7; else echo 'sbatch: error: no' >&2; exit 1; fi");
  expect_error("", "the array job 7 was submitted");
  fs::remove(dir_ / "sbatch.log");
  fake_sbatch("echo 'Submitted batch job 9'");  // not --parsable's answer
  expect_error("", "sbatch refused");
  fs::remove(dir_ / "sbatch.log");
  fake_sbatch("exec sleep 30");
  setenv("KINBENCH_SBATCH_TIMEOUT_S", "0.5", 1);
  expect_error("", "sbatch did not answer in 0.5 s");
  unsetenv("KINBENCH_SBATCH_TIMEOUT_S");

  expect_error(" --time 0", "--time: '0' is no time");
  expect_error(" --time 1:2:3:4", "--time: '1:2:3:4' has too many fields");
  expect_error(" --sbatch-arg=account", "--sbatch-arg: 'account' is not one sbatch option");
  expect_error(" --partition 'a b'", "--partition: 'a b' is not a partition name");
  const CliRun r = run("submit --suite no-such-suite --shards 2 --out " + (dir_ / "p").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no-such-suite"), std::string::npos) << r.err;
  const CliRun spaced =
      run("submit --suite paper --shards 2 --out '" + (dir_ / "a b").string() + "'");
  EXPECT_EQ(spaced.code, 2);
  EXPECT_NE(spaced.err.find("an #SBATCH --output line cannot take"), std::string::npos)
      << spaced.err;
}

}  // namespace
}  // namespace kinbench
