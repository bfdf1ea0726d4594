// Hardening (issue #12), through the CLI as a user drives it: a write that fails is a failure,
// runs and reads are bounded, and nothing is lost or duplicated. The full-disk tests mount a
// small tmpfs and need root; elsewhere they skip, saying why (CI runs as root and runs them).
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "bench/csv.h"
#include "tests/testing/scratch.h"

namespace kinbench {
namespace {
namespace fs = std::filesystem;
using testing::slurp;

struct CliRun {
  int code;
  std::string out, err;
};

class Hardening : public testing::ScratchDirTest {
 protected:
  void TearDown() override {
    for (const auto& m : mounts_) ::umount2(m.c_str(), MNT_DETACH);
    ScratchDirTest::TearDown();
  }

  // `args` after the binary, with shell redirections if any; stdout and stderr are captured
  // unless `args` redirects stdout itself.
  CliRun run(const std::string& args, bool capture_stdout = true) {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    const std::string cmd = std::string(KINBENCH_CLI) + " " + args +
                            (capture_stdout ? " >" + out.string() : "") + " 2>" + err.string();
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1,
            capture_stdout ? slurp(out) : std::string(), slurp(err)};
  }

  // A tmpfs of `kib` KiB at dir_/name, or "" when this process cannot mount one.
  std::string small_disk(const std::string& name, int kib) {
    const fs::path p = dir_ / name;
    fs::create_directories(p);
    const std::string size = "size=" + std::to_string(kib) + "k";
    if (::geteuid() != 0 || ::mount("tmpfs", p.c_str(), "tmpfs", 0, size.c_str()) != 0) return "";
    mounts_.push_back(p.string());
    return p.string();
  }
  bool grow(const std::string& disk, int kib) {
    const std::string size = "size=" + std::to_string(kib) + "k";
    return ::mount("tmpfs", disk.c_str(), "tmpfs", MS_REMOUNT, size.c_str()) == 0;
  }

  static int lines(const std::string& text) {
    return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
  }

  std::vector<std::string> mounts_;
};

const std::string kCase1 =
    KINBENCH_SOURCE_DIR "/problems/rigid_correction/instances/choo1983_case1.json";

// 120 fast rows (closed forms on generated bodies and arcs), about 60 KB of CSV.
const char* kFast = R"(
repeats = 1
[[group]]
problem = "rigid_correction"
solvers = ["kabsch", "paper"]
[group.generate]
trials = 40
points = 3
[[group]]
problem = "circle_fit"
solvers = ["direct"]
[group.generate]
trials = 40
noise = 0.01
)";

// Standard output that cannot be written (/dev/full) is a failure of every subcommand that
// prints: exit 1 and one line naming it. Before: exit 0 and the output lost.
TEST_F(Hardening, OutputToAFullDeviceIsAFailure) {
  const fs::path csv = write("a.csv", std::string("suite,problem,instance,formulation,solver,trial,"
                                                  "seed,noise,init,status\n"));
  for (const std::string& args :
       {std::string("list"), "solve --problem rigid_correction --solver kabsch --input " + kCase1,
        std::string("generate --problem circle_fit"), std::string("reproduce"),
        "merge " + csv.string()}) {
    const CliRun r = run(args + " >/dev/full", false);
    EXPECT_EQ(r.code, 1) << args << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1) << args << ": " << r.err;
    EXPECT_NE(r.err.find("standard output: No space left on device"), std::string::npos)
        << args << ": " << r.err;
  }
}

// A run on a disk that fills up: it stops at the first row it cannot write, says so in one line,
// exits 1, and leaves a CSV and meta.json that --resume continues (here after the disk grows)
// to exactly the full run's rows. Before (issue #12, the paper suite on 16 KiB): "wrote 167
// rows", exit 0, a torn CSV, an empty meta.json.
TEST_F(Hardening, ARunOnAFullDiskStopsAndResumesToTheFullRun) {
  const std::string disk = small_disk("disk", 24);
  if (disk.empty()) GTEST_SKIP() << "needs root to mount a tmpfs (CI runs as root)";
  const std::string out = disk + "/o";
  const std::string suite = write("fast.toml", kFast).string();
  const CliRun r = run("run --suite " + suite + " --no-progress --out " + out);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--resume"), std::string::npos) << r.err;
  // meta.json is whole (written to a temporary file and renamed, or not at all).
  const auto meta = nlohmann::json::parse(slurp(out + "/meta.json"));
  EXPECT_NE(meta["status"], "complete");
  ASSERT_TRUE(grow(disk, 4096));
  const CliRun again = run("run --suite " + suite + " --no-progress --resume --out " + out);
  ASSERT_EQ(again.code, 0) << again.err;
  const std::string text = slurp(out + "/results.csv");
  size_t complete = 0;
  const auto records = csv_parse(text, &complete);
  EXPECT_EQ(complete, text.size());
  std::set<std::string> keys;
  for (size_t i = 1; i < records.size(); ++i) {
    ASSERT_EQ(records[i].size(), records[0].size()) << "row " << i;
    std::string key;
    for (int c : {1, 2, 3, 4, 5, 6, 7, 8}) key += records[i][c] + '\x1f';
    EXPECT_TRUE(keys.insert(key).second) << "duplicate row " << i;
  }
  EXPECT_EQ(keys.size(), 120u);
  EXPECT_EQ(nlohmann::json::parse(slurp(out + "/meta.json"))["status"], "complete");
  for (const auto& f : fs::directory_iterator(out)) {
    EXPECT_EQ(f.path().filename().string().find(".tmp"), std::string::npos) << f.path();
  }
}

// `merge --out` and `reproduce --out` onto a full disk: exit 1, and no file (not a truncated
// one) where the output would have been. Before: exit 0 with a truncated or empty file.
TEST_F(Hardening, OutFilesOnAFullDiskFailWholeOrNotAtAll) {
  const std::string disk = small_disk("tiny", 4);
  if (disk.empty()) GTEST_SKIP() << "needs root to mount a tmpfs (CI runs as root)";
  const CliRun made = run("run --suite " + write("fast.toml", kFast).string() +
                          " --no-progress --out " + (dir_ / "p").string());
  ASSERT_EQ(made.code, 0) << made.err;
  for (const std::string& args :
       {"merge " + (dir_ / "p" / "results.csv").string() + " --out " + disk + "/m.csv",
        "reproduce --out " + disk + "/r.csv"}) {
    const CliRun r = run(args);
    EXPECT_EQ(r.code, 1) << args << ": " << r.err;
    EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << args << ": " << r.err;
    EXPECT_TRUE(fs::is_empty(disk)) << args;
  }
}

}  // namespace
}  // namespace kinbench
