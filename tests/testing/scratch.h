// A per-test scratch directory (under the system's temp directory, named after the process
// and the test, removed afterwards) and reading a whole file: what the tests that drive the
// CLI or the harness through files share.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace kinbench::testing {

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// What `kinbench ARGS` did: its exit code (-1 when a signal ended it), stdout and stderr.
struct CliRun {
  int code;
  std::string out, err;
};

class ScratchDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("kinbench_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->test_suite_name() + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path write(const std::string& name, const std::string& text) {
    const std::filesystem::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }

#ifdef KINBENCH_CLI
  // The CLI through the shell with `args` after the binary (shell redirections allowed);
  // stdout and stderr are captured unless `capture_stdout` is false (args redirect it).
  CliRun run(const std::string& args, bool capture_stdout = true) {
    const std::filesystem::path out = dir_ / "stdout", err = dir_ / "stderr";
    const std::string cmd = std::string(KINBENCH_CLI) + " " + args +
                            (capture_stdout ? " >" + out.string() : "") + " 2>" + err.string();
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1,
            capture_stdout ? slurp(out) : std::string(), slurp(err)};
  }
#endif

  std::filesystem::path dir_;
};

}  // namespace kinbench::testing
