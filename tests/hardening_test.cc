// Hardening (issue #12), through the CLI as a user drives it: a write that fails is a failure,
// runs and reads are bounded, and nothing is lost or duplicated. The full-disk tests mount a
// small tmpfs and need root; elsewhere they skip, saying why (CI runs as root and runs them).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>

#include "bench/csv.h"
#include "bench/suite.h"
#include "problems/instance.h"
#include "problems/registry.h"
#include "tests/testing/scratch.h"

extern char** environ;

namespace kinbench {
namespace {
namespace fs = std::filesystem;
using testing::slurp;

using testing::CliRun;

class Hardening : public testing::ScratchDirTest {
 protected:
  void TearDown() override {
    for (const auto& m : mounts_) ::umount2(m.c_str(), MNT_DETACH);
    ScratchDirTest::TearDown();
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

  // The CLI in its own process group (as a shell job), stdout and stderr to files.
  pid_t spawn(const std::vector<std::string>& args) {
    std::vector<std::string> a = {KINBENCH_CLI};
    a.insert(a.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& x : a) argv.push_back(x.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t files;
    posix_spawn_file_actions_init(&files);
    posix_spawn_file_actions_addopen(&files, 1, (dir_ / "spawn.out").c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&files, 2, (dir_ / "spawn.err").c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attr, 0);
    pid_t pid = 0;
    EXPECT_EQ(posix_spawn(&pid, argv[0], &files, &attr, argv.data(), environ), 0);
    posix_spawnattr_destroy(&attr);
    posix_spawn_file_actions_destroy(&files);
    return pid;
  }

  // Waits until `csv` holds at least `rows` rows (at most `seconds`).
  void wait_for_rows(const fs::path& csv, int rows, double seconds) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < until) {
      if (fs::exists(csv) && lines(slurp(csv)) >= rows + 1) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  static int lines(const std::string& text) {
    return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
  }

  // The CLI through the shell after `limits` (e.g. "ulimit -f 8"), which apply to it alone.
  CliRun run_limited(const std::string& limits, const std::string& args) {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    const std::string cmd =
        limits + "; " + KINBENCH_CLI + " " + args + " >" + out.string() + " 2>" + err.string();
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }

  // The CLI with `args`, its file descriptor `fd` (1 or 2) the write end of a pipe whose read
  // end is closed (a reader that went away: `| head`), the other one to dir_/spawn.out|err.
  // Returns the wait status.
  int run_into_closed_pipe(int fd, const std::vector<std::string>& args) {
    int fds[2];
    EXPECT_EQ(::pipe(fds), 0);
    ::close(fds[0]);
    std::vector<std::string> a = {KINBENCH_CLI};
    a.insert(a.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& x : a) argv.push_back(x.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t files;
    posix_spawn_file_actions_init(&files);
    posix_spawn_file_actions_addopen(&files, fd == 1 ? 2 : 1,
                                     (dir_ / (fd == 1 ? "spawn.err" : "spawn.out")).c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&files, fds[1], fd);
    // As a shell starts it: SIGPIPE at its default action.
    posix_spawnattr_t attr;
    posix_spawnattr_init(&attr);
    sigset_t defaults;
    sigemptyset(&defaults);
    sigaddset(&defaults, SIGPIPE);
    posix_spawnattr_setsigdefault(&attr, &defaults);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF);
    pid_t pid = 0;
    EXPECT_EQ(posix_spawn(&pid, argv[0], &files, &attr, argv.data(), environ), 0);
    posix_spawnattr_destroy(&attr);
    posix_spawn_file_actions_destroy(&files);
    ::close(fds[1]);
    int status = 0;
    EXPECT_EQ(::waitpid(pid, &status, 0), pid);
    return status;
  }

  // The names of the files in `dir` (none when it does not exist).
  static std::set<std::string> files_in(const fs::path& dir) {
    std::set<std::string> names;
    std::error_code ec;
    for (const auto& f : fs::directory_iterator(dir, ec)) names.insert(f.path().filename());
    return names;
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
  const fs::path csv = write("a.csv", std::string("suite,problem,instance,formulation,solver,"
                                                  "solver_options,trial,seed,noise,init,status\n"));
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
  // 40 KiB: meta.json (with its yardstick, about 17 KB) and the headers fit, the rows and their
  // traces do not.
  const std::string disk = small_disk("disk", 40);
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

// Slow rows: ipopt (exact Hessian, dense) on 30-marker bodies, a few tenths of a second each.
const char* kSlow = R"(
repeats = 3
[[group]]
problem = "rigid_correction"
solvers = ["ipopt", "nlopt"]
formulations = ["constrained"]
[group.generate]
trials = 40
points = 30
)";

// Signals while the run finishes: a first SIGTERM to the group (the workers ignore it, the
// parent stops them and writes meta.json), then more, 0 to 9 ms later, as a batch system sends
// them. Every time: exit 130, meta.json "interrupted", every row whole. Before (issue #12): 2 of
// 21 tries exited 143 with meta "running", because the handlers were restored before meta.json
// was written. SIGHUP (a closed terminal) is an interrupt like the other two.
TEST_F(Hardening, RepeatedSignalsAlwaysEndInAnInterruptedRun) {
  const std::string suite = write("slow.toml", kSlow).string();
  for (int i = 0; i < 10; ++i) {
    std::string name = "o";
    name += std::to_string(i);  // (not "o" + ...: GCC 12's -Wrestrict false positive)
    const std::string out = (dir_ / name).string();
    const pid_t pid = spawn({"run", "--suite", suite, "--no-progress", "--out", out});
    wait_for_rows(out + "/results.csv", 1, 60.0);
    const int sig = i % 3 == 2 ? SIGHUP : SIGTERM;
    ASSERT_EQ(::kill(-pid, sig), 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(i));
    for (int k = 0; k < 3; ++k) ::kill(-pid, sig);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "try " << i << ": killed by signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 130) << "try " << i;
    EXPECT_EQ(nlohmann::json::parse(slurp(out + "/meta.json"))["status"], "interrupted") << i;
    const std::string text = slurp(out + "/results.csv");
    size_t complete = 0;
    csv_parse(text, &complete);
    EXPECT_EQ(complete, text.size()) << "try " << i;
  }
}

// Waits (up to `timeout_s`) until process `pid` catches signal `sig` (the SigCgt mask of
// /proc/<pid>/status): a fixed sleep before the signal raced the program's start-up under
// AddressSanitizer on a loaded machine (killed by the signal's default action, issue 17's CI).
bool wait_until_caught(pid_t pid, int sig, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("SigCgt:", 0) != 0) continue;
      const unsigned long long mask = std::stoull(line.substr(7), nullptr, 16);
      if ((mask >> (sig - 1)) & 1ULL) return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

// A signal while the suite is still being expanded (here 30000 generated instances): the
// expansion stops at the next instance and the run with it, exit 130, nothing written: no
// output directory, or (a resume) the CSV and meta.json as they were. Before (issue #12): exit
// 143 and no meta.json; then (issue 27) the run waited for the whole expansion (9 s for 60,000
// instances) and wrote a CSV and meta.json "interrupted", rewriting a resumed run's meta.json.
TEST_F(Hardening, ASignalDuringExpansionStopsItAndWritesNothing) {
  const std::string big = write("big.toml",
                                "[[group]]\nproblem = \"stewart_fk\"\n"
                                "solvers = [\"paper\"]\n[group.generate]\n"
                                "trials = 30000\n")
                              .string();
  // A resumed output: a CSV of the suite's header alone, and a meta.json to keep.
  const std::string resumed = (dir_ / "r").string();
  fs::create_directories(resumed);
  const Suite suite = read_suite(big, dir_.string());
  const std::string header = csv_header({suite_params(suite), suite_metrics(suite)}) + "\n";
  write("r/results.csv", header);
  const std::string meta_text = R"({"status": "interrupted", "kept": true})";
  write("r/meta.json", meta_text);
  for (const bool resume : {false, true}) {
    SCOPED_TRACE(resume ? "--resume" : "a new run");
    const std::string out = resume ? resumed : (dir_ / "o").string();
    std::vector<std::string> args = {"run", "--suite", big, "--no-progress", "--out", out};
    if (resume) args.push_back("--resume");
    const pid_t pid = spawn(args);
    // Its handlers are installed just before the expansion starts (bench/runner.cc).
    ASSERT_TRUE(wait_until_caught(pid, SIGTERM, 60.0));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_EQ(::kill(-pid, SIGTERM), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 130);
    const std::string err = slurp(dir_ / "spawn.err");
    EXPECT_NE(err.find("interrupted before the run started"), std::string::npos) << err;
    EXPECT_EQ(lines(err), 1) << err;
    if (resume) {
      EXPECT_EQ(files_in(out), (std::set<std::string>{"meta.json", "results.csv"}));
      EXPECT_TRUE(slurp(out + "/meta.json") == meta_text) << "meta.json was rewritten";
      EXPECT_TRUE(slurp(out + "/results.csv") == header) << "results.csv was rewritten";
    } else {
      EXPECT_FALSE(fs::exists(out));
    }
  }
}

// Two runs on one output at once (a resume started twice, a job array that reuses a directory)
// would write every row twice: the second exits 2 naming the first's pid, and after the first
// ends a --resume runs normally. Before (issue #12): two resumes at once wrote 323 rows, 156 of
// them duplicates.
TEST_F(Hardening, ASecondRunOnTheSameOutputIsRefused) {
  const std::string out = (dir_ / "o").string();
  const std::string suite = write("slow.toml", kSlow).string();
  const pid_t first = spawn({"run", "--suite", suite, "--no-progress", "--out", out});
  wait_for_rows(out + "/results.csv", 1, 60.0);
  const CliRun second = run("run --suite " + suite + " --no-progress --resume --out " + out);
  EXPECT_EQ(second.code, 2) << second.err;
  EXPECT_NE(second.err.find("another kinbench run (pid " + std::to_string(first) + ")"),
            std::string::npos)
      << second.err;
  EXPECT_EQ(lines(second.err), 1) << second.err;
  ASSERT_EQ(::kill(-first, SIGINT), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(first, &status, 0), first);
  EXPECT_EQ(WEXITSTATUS(status), 130);
  // The lock went with the first run: a resume (cut short here) takes it.
  const pid_t third = spawn({"run", "--suite", suite, "--no-progress", "--resume", "--out", out});
  // Once it handles SIGINT (a fixed 500 ms raced its start under ASan on a loaded machine: killed
  // by the signal's default action, WEXITSTATUS 0).
  ASSERT_TRUE(wait_until_caught(third, SIGINT, 60.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ::kill(-third, SIGINT);
  ASSERT_EQ(::waitpid(third, &status, 0), third);
  EXPECT_EQ(WEXITSTATUS(status), 130) << slurp(dir_ / "spawn.err");
}

// A suite is counted before it is expanded: a grid of 1e11 jobs is refused at once (exit 2,
// naming the count and the limit, nothing written), and --max-jobs raises the limit. Before
// (issue #12): 3.8 GB in 60 s and nothing written.
TEST_F(Hardening, AnEnormousGridIsRefusedBeforeItIsExpanded) {
  const std::string suite = write("huge.toml", R"([[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
[group.generate]
trials = 100000
points = [3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
noise = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
rotation_deg = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
size = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
translation = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
)")
                                .string();
  const auto t0 = std::chrono::steady_clock::now();
  const CliRun r = run("run --suite " + suite + " --no-progress --out " + (dir_ / "o").string());
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 30.0);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("expands to 1e+10 jobs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--max-jobs"), std::string::npos) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "o"));
  const std::string small = write("small.toml", R"([[group]]
problem = "rigid_correction"
solvers = ["kabsch"]
[group.generate]
trials = 30
)")
                                .string();
  EXPECT_EQ(run("run --suite " + small + " --max-jobs 20 --out " + (dir_ / "s").string()).code, 2);
  EXPECT_EQ(
      run("run --suite " + small + " --max-jobs 30 --no-progress --out " + (dir_ / "s").string())
          .code,
      0);
}

// Instance and suite files must be regular files of bounded size: a device (/dev/zero, which
// never ends), a directory or a FIFO is exit 2 naming it, and so is a file above the cap
// (KINBENCH_MAX_INPUT_MB, default 64). Before (issue #12): /dev/zero grew past 2 GB, then
// `internal error: std::bad_alloc`; a directory said "malformed JSON".
TEST_F(Hardening, InputsAreRegularFilesOfBoundedSize) {
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  fs::create_directories(dir_ / "a_dir");
  struct Case {
    std::string path, words;
  };
  for (const Case& c : {Case{"/dev/zero", "not a regular file (a device)"},
                        Case{(dir_ / "a_dir").string(), "not a regular file (a directory)"},
                        Case{fifo.string(), "not a regular file (a FIFO)"}}) {
    for (const std::string& args :
         {"solve --problem rigid_correction --input " + c.path, "run --suite " + c.path}) {
      const CliRun r = run(args);
      EXPECT_EQ(r.code, 2) << args << ": " << r.err;
      EXPECT_EQ(lines(r.err), 1) << args << ": " << r.err;
      EXPECT_NE(r.err.find(c.path), std::string::npos) << args << ": " << r.err;
      EXPECT_NE(r.err.find(c.words), std::string::npos) << args << ": " << r.err;
    }
  }
  EXPECT_EQ(run("solve --problem rigid_correction --input " + kCase1).code, 0);  // the default
  const std::string env = "KINBENCH_MAX_INPUT_MB=0.0001 ";  // 104 bytes: the file has ~250
  const int code = std::system((env + KINBENCH_CLI + " solve --problem rigid_correction --input " +
                                kCase1 + " >/dev/null 2>" + (dir_ / "err").string())
                                   .c_str());
  EXPECT_EQ(WEXITSTATUS(code), 2);
  EXPECT_NE(slurp(dir_ / "err").find("366 bytes, above the limit of 104"), std::string::npos)
      << slurp(dir_ / "err");
}

// Paths are bytes: a byte that is not UTF-8 in --out, the suite's path or an --input path is
// stored escaped (\xNN) in meta.json, and the run works. Before (issue #12): `internal error:
// type_error.316`, exit 1, and a header-only CSV that blocked the rerun.
TEST_F(Hardening, PathsThatAreNotUtf8AreEscapedInMetaJson) {
  const std::string odd = (dir_ / "d\xff").string();
  fs::create_directories(odd);
  fs::copy_file(kCase1, odd + "/case\xfe.json");
  fs::copy_file(kCase1, odd + "/case.json");
  // (A TOML file is UTF-8: it names its instances in UTF-8; its own path may be anything.)
  const std::string suite = odd + "/s\xfd.toml";
  std::ofstream(suite) << "[[group]]\nproblem = \"rigid_correction\"\nsolvers = [\"kabsch\"]\n"
                          "files = [\"case.json\"]\n";
  CliRun r = run("run --suite '" + suite + "' --no-progress --out '" + odd + "/o'");
  ASSERT_EQ(r.code, 0) << r.err;
  auto meta = nlohmann::json::parse(slurp(odd + "/o/meta.json"));
  EXPECT_NE(meta["suite"]["file"].get<std::string>().find("s\\xFD.toml"), std::string::npos)
      << meta["suite"]["file"];
  r = run("run --problem rigid_correction --solver kabsch --no-progress --input '" + odd +
          "/case\xfe.json' --out '" + odd + "/adhoc'");
  ASSERT_EQ(r.code, 0) << r.err;
  meta = nlohmann::json::parse(slurp(odd + "/adhoc/meta.json"));
  EXPECT_NE(meta["command_line"].get<std::string>().find("case\\xFE.json"), std::string::npos);
}

// A harness killed outright (kill -9, an out-of-memory kill) takes its workers with it. Before
// (issue #12): a worker ran on for 21 s at 3.5 GB, ignoring SIGTERM.
TEST_F(Hardening, WorkersDieWithTheirParent) {
  const std::string out = (dir_ / "o").string();
  const pid_t pid = spawn({"run", "--suite", write("slow.toml", kSlow).string(), "--no-progress",
                           "--jobs", "2", "--out", out});
  wait_for_rows(out + "/results.csv", 1, 60.0);
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  // Nothing of the group is left within 2 s (each worker was in the middle of a solve).
  bool gone = false;
  for (int i = 0; i < 200 && !gone; ++i) {
    gone = ::kill(-pid, 0) != 0 && errno == ESRCH;
    if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(gone) << "a worker outlived its parent";
  ::kill(-pid, SIGKILL);
}

// Low items of issue #12: each a one-line error naming what is wrong, exit 2, nothing on stdout.
// Before (bc59b80) each of these was accepted, wrapped, or gave a misleading message.
TEST_F(Hardening, CommandLineAndInputFaultsSayWhatIsWrongInOneLine) {
  fs::create_directories(dir_ / "a_dir");
  const fs::path dup = write("dup.json", R"({"pose1": [[0,0,0],[1,0,0],[0,1,0]],
      "pose1": [[0,0,0],[1,0,0],[0,1,0]], "pose2": [[0,0,0],[1,0,0],[0,1,0]]})");
  const fs::path arc = KINBENCH_SOURCE_DIR "/problems/circle_fit/instances/kim_output1.json";
  const fs::path nl = write("new\nline.json", "{");
  struct Case {
    std::string args, words;
  };
  const std::vector<Case> cases = {
      // Duplicate keys: JSON leaves them undefined; nlohmann kept the last.
      {"solve --problem rigid_correction --input " + dup.string(),
       "the key \"pose1\" appears twice in one object"},
      {"run --problem rigid_correction --solver kabsch --input " + dup.string() + " --out " +
           (dir_ / "o1").string(),
       "the key \"pose1\" appears twice"},
      // --step 0 was silently ignored (0 meant "not given").
      {"solve --problem circle_fit --input " + arc.string() + " --step 0",
       "--step: must be positive"},
      // --shard wrapped through sscanf's int.
      {"run --suite paper --shard 1/99999999999 --out " + (dir_ / "o2").string(),
       "'1/99999999999' is not K/N with 1 <= K <= N <= 1000000"},
      {"run --suite paper --shard 2/1x --out " + (dir_ / "o2").string(), "is not K/N"},
      // Two ad hoc inputs of one name: the location was empty. (Two different files: one file
      // given twice is refused as such, issue 27.)
      {"run --problem rigid_correction --solver kabsch --input " + kCase1 + " --input " +
           write("case1_copy.json", slurp(kCase1)).string() + " --out " + (dir_ / "o3").string(),
       "the command line: group 1: the row"},
      // A directory: "malformed JSON" and "no such file" before.
      {"solve --problem rigid_correction --input " + (dir_ / "a_dir").string(),
       "not a regular file (a directory)"},
      {"merge " + (dir_ / "a_dir").string(), "not a regular file (a directory)"},
      // "A subcommand is required" before.
      {"bogus",
       "unknown command 'bogus' (list, solve, run, merge, submit, reproduce, generate, "
       "check-backend, compare)"},
      // CLI11 printed the 309-digit upper bound of a double.
      {"solve --problem rigid_correction --input " + kCase1 + " --time-limit -1",
       "--time-limit: must be a positive number, not '-1'"},
      // A newline in a path split the error line.
      {"solve --problem rigid_correction --input '" + nl.string() + "'", "new\\nline.json"},
  };
  for (const Case& c : cases) {
    const CliRun r = run(c.args);
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << c.args << ": " << r.out;
    EXPECT_EQ(lines(r.err), 1) << c.args << ": " << r.err;
    EXPECT_LT(r.err.size(), 400u) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.words), std::string::npos) << c.args << ": " << r.err;
  }
  // The duplicate-row message says how to make the rows distinct.
  EXPECT_NE(run(cases[5].args).err.find("distinct \"name\"s"), std::string::npos);
}

// Generator parameters are checked once, from each problem's table, for every problem: the
// issue's cases through `kinbench generate` (before: seed=-1 wrapped to 2^64-1, seed=1e300 became
// 0, points=3.5 became 3, noise=1e308 printed null coordinates, stewart noise=1e3 a negative
// sensor length), and every bound of every problem through checked_generator_params.
TEST_F(Hardening, GeneratorParametersAreCheckedForEveryProblem) {
  struct Case {
    std::string problem, set, words;
  };
  for (const Case& c : {
           Case{"rigid_correction", "seed=-1",
                "seed must be an integer in [0, 9007199254740992], not -1"},
           Case{"rigid_correction", "seed=1e300", "seed must be an integer"},
           Case{"rigid_correction", "points=3.5",
                "points must be an integer in [3, 1e+06], not 3.5"},
           Case{"rigid_correction", "noise=1e308",
                "noise must be a number in [0, 10·size] (size = 1)"},
           Case{"circle_fit", "noise=1e308", "noise must be a number in [0, 10·radius]"},
           Case{"stewart_fk", "noise=1e3", "noise must be a number in [0, 0.25·radius]"},
           Case{"stewart_fk", "noise_all=0.5", "noise_all must be an integer in [0, 1]"},
       }) {
    const CliRun r = run("generate --problem " + c.problem + " --set " + c.set);
    EXPECT_EQ(r.code, 2) << c.set << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << c.set;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(c.words), std::string::npos) << c.set << ": " << r.err;
  }
  // Relative bounds follow the unit: the same noise is fine on a body 1000 times larger.
  EXPECT_EQ(run("generate --problem rigid_correction --set noise=50 --set size=1000").code, 0);
  EXPECT_EQ(run("generate --problem rigid_correction --set noise=50").code, 2);

  for (const ProblemEntry& entry : problem_registry()) {
    SCOPED_TRACE(entry.name);
    const nlohmann::json defaults = checked_generator_params(entry, nlohmann::json::object());
    ASSERT_EQ(defaults.size(), entry.generator_params.size());
    EXPECT_NO_THROW(generate_instance(entry, nlohmann::json::object()));
    for (const GeneratorParam& p : entry.generator_params) {
      SCOPED_TRACE(p.name);
      const double unit = p.relative_to.empty() ? 1.0 : defaults[p.relative_to].get<double>();
      const double lo = p.min * unit, hi = p.max * unit;
      // {p = v}, with what is bounded relative to p at its lower bound of 0.
      const auto with = [&](double v) {
        nlohmann::json params = {{p.name, v}};
        for (const GeneratorParam& q : entry.generator_params) {
          if (q.relative_to == p.name) params[q.name] = 0.0;
        }
        return params;
      };
      EXPECT_NO_THROW(
          checked_generator_params(entry, with(p.min_open ? std::nextafter(lo, hi) : lo)));
      EXPECT_NO_THROW(
          checked_generator_params(entry, with(p.max_open ? std::nextafter(hi, lo) : hi)));
      const double below = p.min_open ? lo : std::nextafter(lo, -1e308);
      const double above = p.max_open ? hi : std::nextafter(hi, 1e308);
      for (const double bad : {below, above, std::nan("")}) {
        try {
          checked_generator_params(entry, with(bad));
          ADD_FAILURE() << p.name << " = " << bad << " was accepted";
        } catch (const InputError& e) {
          EXPECT_EQ(std::string(e.what()).find(p.name), 0u) << e.what();
        }
      }
      if (p.integer) {
        EXPECT_THROW(checked_generator_params(entry, with(lo + 0.5)), InputError);
      }
    }
    EXPECT_THROW(checked_generator_params(entry, {{"no_such_key", 1.0}}), InputError);
  }
}

// Issue 27, item 1: a memory limit the run inherits (`ulimit -v`, and `ulimit -d`, which bounds
// what malloc takes). The default per-worker limit is clamped to what it leaves, and meta.json
// records the limit the workers had; a --memory-limit it cannot grant, or an inherited limit
// that leaves a worker less than 256 MiB, is refused in one line (exit 2, nothing written).
// Before: under ulimit -v every row `error` "the worker exited with code 6" (setrlimit above
// the inherited hard limit), "wrote N rows", exit 0; ulimit -d was not looked at.
TEST_F(Hardening, AnInheritedMemoryLimitIsHonouredOrTheRunRefused) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of address space: no ulimit -v fits it";
#endif
  const std::string suite = write("fast.toml", kFast).string();
  const std::string out = (dir_ / "o").string();
  const CliRun r =
      run_limited("ulimit -v 1000000", "run --suite " + suite + " --no-progress --out " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto records = csv_parse(slurp(out + "/results.csv"), nullptr);
  ASSERT_EQ(records.size(), 121u);
  const size_t status =
      std::find(records[0].begin(), records[0].end(), "status") - records[0].begin();
  for (size_t i = 1; i < records.size(); ++i) {
    EXPECT_TRUE(records[i][status] == "ok" || records[i][status] == "inaccurate")
        << "row " << i << ": " << csv_line(records[i]);
  }
  const auto jobs = nlohmann::json::parse(slurp(out + "/meta.json"))["jobs"];
  EXPECT_EQ(jobs["memory_limit"]["inherited_address_space_limit_bytes"], 1000000.0 * 1024);
  EXPECT_EQ(jobs["memory_limit"]["clamped_to_inherited_limit"], true);
  EXPECT_EQ(jobs["memory_limit"]["source"], "default");
  EXPECT_GT(jobs["memory_limit_bytes"].get<double>(), 256.0 * 1024 * 1024);
  EXPECT_LT(jobs["memory_limit_bytes"].get<double>(), 1000000.0 * 1024);

  struct Case {
    std::string limits, args, words;
  };
  for (const Case& c :
       {Case{"ulimit -v 1000000", "--memory-limit 8",
             "--memory-limit: 8 GiB per worker cannot be granted: the address-space limit this "
             "process inherited (ulimit -v: 977 MiB) leaves a worker "},
        Case{"ulimit -v 200000", "",
             "ulimit -v: the address-space limit this process inherited (ulimit -v: 195 MiB)"},
        Case{"ulimit -v 200000", "--memory-limit 0", "less than the 256 MiB a worker needs"},
        Case{"ulimit -d 100000", "",
             "ulimit -d: the data-segment limit this process inherited (ulimit -d: 98 MiB)"},
        Case{"ulimit -d 1000000", "--memory-limit 2", "2 GiB per worker cannot be granted"}}) {
    const std::string refused = (dir_ / "refused").string();
    const CliRun e = run_limited(
        c.limits, "run --suite " + suite + " --no-progress " + c.args + " --out " + refused);
    EXPECT_EQ(e.code, 2) << c.limits << " " << c.args << ": " << e.err;
    EXPECT_EQ(lines(e.err), 1) << e.err;
    EXPECT_NE(e.err.find(c.words), std::string::npos) << e.err;
    EXPECT_FALSE(fs::exists(refused));
  }
  // What the inherited limit leaves can still be asked for in full.
  const CliRun small = run_limited(
      "ulimit -v 1000000", "run --suite " + suite + " --no-progress --memory-limit 0.5 --out " +
                               (dir_ / "half").string());
  EXPECT_EQ(small.code, 0) << small.err;
  EXPECT_EQ(nlohmann::json::parse(slurp(dir_ / "half" / "meta.json"))["jobs"]["memory_limit_bytes"],
            0.5 * 1024 * 1024 * 1024);
  // A data-segment limit clamps the default as an address-space limit does.
  const CliRun data =
      run_limited("ulimit -d 1000000",
                  "run --suite " + suite + " --no-progress --out " + (dir_ / "data").string());
  EXPECT_EQ(data.code, 0) << data.err;
  const auto data_jobs = nlohmann::json::parse(slurp(dir_ / "data" / "meta.json"))["jobs"];
  EXPECT_EQ(data_jobs["memory_limit"]["inherited_data_limit_bytes"], 1000000.0 * 1024);
  EXPECT_EQ(data_jobs["memory_limit"]["clamped_to_inherited_limit"], true);
  EXPECT_LT(data_jobs["memory_limit_bytes"].get<double>(), 1000000.0 * 1024);
}

// The default per-worker limit is a share of the memory this process may use: in a memory
// cgroup (a container, systemd-run -p MemoryMax=), its limit, not the machine's memory (here
// a v1 cgroup of 2 GiB: 80 % of it for one worker). Before: 80 % of the physical memory, so a
// solve in the cgroup met the kernel's OOM killer (a `crash`, or the harness killed) instead
// of failing to allocate. Needs root and a writable cgroup v1 memory hierarchy; skips otherwise.
TEST_F(Hardening, TheDefaultMemoryLimitIsAShareOfTheCgroupsLimit) {
  const fs::path cgroup = "/sys/fs/cgroup/memory/kinbench_test_" + std::to_string(::getpid());
  std::error_code ec;
  if (::geteuid() != 0 || !fs::create_directory(cgroup, ec)) {
    GTEST_SKIP() << "needs root and a writable /sys/fs/cgroup/memory (cgroup v1)";
  }
  const double limit = 2.0 * 1024 * 1024 * 1024;
  std::ofstream(cgroup / "memory.limit_in_bytes") << static_cast<long long>(limit) << std::flush;
  if (std::stod("0" + slurp(cgroup / "memory.limit_in_bytes")) != limit) {
    ::rmdir(cgroup.c_str());
    GTEST_SKIP() << "the cgroup's memory limit cannot be set here";
  }
  const CliRun r = run_limited("echo $$ > " + (cgroup / "cgroup.procs").string(),
                               "run --suite " + write("fast.toml", kFast).string() +
                                   " --no-progress --out " + (dir_ / "o").string());
  for (int i = 0; i < 100 && ::rmdir(cgroup.c_str()) != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // until its processes are gone
  }
  ASSERT_EQ(r.code, 0) << r.err;
  const auto jobs = nlohmann::json::parse(slurp(dir_ / "o" / "meta.json"))["jobs"];
  EXPECT_DOUBLE_EQ(jobs["memory_limit_bytes"].get<double>(), 0.8 * limit);
}

// `kinbench solve` runs its solve in one worker under run's memory limit: a solve during which
// an allocation failed is `error` "out of memory", whatever its solver then said (here Ipopt on
// Choo's case 1 with 2 MiB beyond the worker's start: MUMPS fails to allocate its workspace);
// the claim stays in raw_status. Before: Ipopt claimed `failed` (Error_In_Step_Computation),
// and a bad_alloc caught by a backend was "reason": "std::bad_alloc". An inherited `ulimit -v`
// that leaves less than --memory-limit refuses the solve in one line.
TEST_F(Hardening, ASolveThatRunsOutOfMemorySaysSo) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's allocator aborts where malloc would return null";
#endif
  const CliRun r =
      run("solve --problem rigid_correction --solver ipopt --memory-limit "
          "0.001953125 --input " +
          kCase1);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto o = nlohmann::json::parse(r.out);
  EXPECT_EQ(o["status"], "error");
  EXPECT_EQ(o["reason"].get<std::string>().rfind(
                "out of memory (limit 2 MiB beyond the worker's start): ", 0),
            0u)
      << o["reason"];
  EXPECT_FALSE(o["raw_status"].get<std::string>().empty());

  const CliRun refused =
      run_limited("ulimit -v 2000000",
                  "solve --problem rigid_correction --solver kabsch --memory-limit 100 "
                  "--input " +
                      kCase1);
  EXPECT_EQ(refused.code, 2) << refused.err;
  EXPECT_EQ(lines(refused.err), 1) << refused.err;
  EXPECT_NE(refused.err.find("--memory-limit: 100 GiB per worker cannot be granted"),
            std::string::npos)
      << refused.err;
  EXPECT_TRUE(refused.out.empty());
}

// Issue 27, item 2: --jobs beyond the cores this process may use is refused in one line (exit 2,
// nothing written). Before: --jobs 10000 forked every job at once, each worker under a 2 MB
// default limit, and 40 rows of the paper suite became `failed`.
TEST_F(Hardening, MoreJobsThanCoresAreRefused) {
  const std::string out = (dir_ / "o").string();
  const CliRun r = run("run --suite " + write("fast.toml", kFast).string() +
                       " --no-progress --jobs 10000 --out " + out);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--jobs: 10000 workers, but this process may run on "), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out));
}

// Issue 27, item 4: a disk that is full when the run starts leaves no results CSV (its header
// is written whole or not at all), so that the same command runs once there is room; an empty
// results.csv (what kinbench left before) is one --resume continues. Before: a 0-byte
// results.csv that a new run refused ("exists; add --resume") and --resume too ("no header").
TEST_F(Hardening, ADiskFullAtTheStartLeavesNoResultsCsv) {
  const std::string suite = write("fast.toml", kFast).string();
  {
    const fs::path empty = dir_ / "empty";
    fs::create_directories(empty);
    write("empty/results.csv", "");
    const CliRun r =
        run("run --suite " + suite + " --no-progress --resume --out " + empty.string());
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(lines(slurp(empty / "results.csv")), 121);
  }
  const std::string disk = small_disk("full", 64);
  if (disk.empty()) GTEST_SKIP() << "needs root to mount a tmpfs (CI runs as root)";
  {
    std::ofstream filler(disk + "/filler");
    filler << std::string(64 * 1024, 'x');  // as much as it takes
  }
  const std::string out = disk + "/o";
  const CliRun r = run("run --suite " + suite + " --no-progress --out " + out);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no results CSV was written"), std::string::npos) << r.err;
  for (const auto& name : files_in(out)) EXPECT_EQ(name, "results.csv.lock");
  fs::remove(disk + "/filler");
  ASSERT_TRUE(grow(disk, 4096));
  const CliRun again = run("run --suite " + suite + " --no-progress --out " + out);
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_EQ(lines(slurp(out + "/results.csv")), 121);
}

// Issue 27, item 5: a file beyond `ulimit -f` is a failed write (EFBIG), not SIGXFSZ: exit 1 in
// one line, no temporary file left, meta.json "write_failed" beside the rows written (and
// --resume completes them), or no results CSV at all when meta.json could not be written
// before the first row. Before: killed by SIGXFSZ (exit 153), meta.json "running", or only a
// meta.json.tmp.PID beside a header.
TEST_F(Hardening, AFileSizeLimitIsAFailedWriteNotASignal) {
  const std::string suite = write("fast.toml", kFast).string();
  // 30 blocks (of 512 bytes in dash, 1024 in bash): meta.json (12 KB) fits, the rows do not.
  const std::string out = (dir_ / "o").string();
  const CliRun r =
      run_limited("ulimit -f 30", "run --suite " + suite + " --no-progress --out " + out);
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("File too large"), std::string::npos) << r.err;
  EXPECT_EQ(nlohmann::json::parse(slurp(out + "/meta.json"))["status"], "write_failed");
  EXPECT_EQ(files_in(out),
            (std::set<std::string>{"meta.json", "results.csv", "results.csv.lock", "traces.csv"}));
  const CliRun resumed = run("run --suite " + suite + " --no-progress --resume --out " + out);
  EXPECT_EQ(resumed.code, 0) << resumed.err;
  EXPECT_EQ(lines(slurp(out + "/results.csv")), 121);
  EXPECT_EQ(nlohmann::json::parse(slurp(out + "/meta.json"))["status"], "complete");
  // 8 blocks: not even meta.json.
  const std::string tiny = (dir_ / "t").string();
  const CliRun t =
      run_limited("ulimit -f 8", "run --suite " + suite + " --no-progress --out " + tiny);
  EXPECT_EQ(t.code, 1) << t.err;
  EXPECT_EQ(lines(t.err), 1) << t.err;
  EXPECT_NE(t.err.find("meta.json: File too large"), std::string::npos) << t.err;
  EXPECT_EQ(files_in(tiny), (std::set<std::string>{"results.csv.lock"}));
}

// Issue 27, item 5: a reader that went away (`| head`) is a failed write (EPIPE), not SIGPIPE.
// Where stdout is the product (list, solve's JSON, reproduce, generate), exit 1; `run`, whose
// product is its files, finishes them (meta.json "complete") though its progress on stderr goes
// nowhere. Before: each killed by SIGPIPE, run's meta.json left "running".
TEST_F(Hardening, AClosedPipeIsAFailedWriteNotASignal) {
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"list"},
        {"solve", "--problem", "rigid_correction", "--solver", "kabsch", "--input", kCase1},
        {"reproduce"},
        {"generate", "--problem", "circle_fit"},
        {"--help"}}) {
    SCOPED_TRACE(args.front());
    const int status = run_into_closed_pipe(1, args);
    ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
    EXPECT_EQ(WEXITSTATUS(status), 1);
    const std::string err = slurp(dir_ / "spawn.err");
    EXPECT_NE(err.find("standard output: Broken pipe"), std::string::npos) << err;
  }
  const std::string out = (dir_ / "o").string();
  const int status =
      run_into_closed_pipe(2, {"run", "--suite", write("fast.toml", kFast).string(), "--out", out});
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_EQ(nlohmann::json::parse(slurp(out + "/meta.json"))["status"], "complete");
  EXPECT_EQ(lines(slurp(out + "/results.csv")), 121);
}

}  // namespace
}  // namespace kinbench
