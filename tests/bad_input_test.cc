// The bad-input corpus (issue #7): every problem's own, problems/<id>/tests/bad/ (found by glob:
// every folder of problems/ that has one), each file through `kinbench solve --problem <id>`,
// with the exit code and the words its error (or, for inputs that are valid but degenerate, the
// result's reason) must contain, from that folder's manifest.json. Exit 2: nothing on stdout,
// one line on stderr naming the file. Exit 0: a JSON result with the expected status.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <vector>

#include "problems/registry.h"
#include "tests/testing/scratch.h"

namespace {
namespace fs = std::filesystem;

using kinbench::testing::slurp;

class BadInputCorpus : public kinbench::testing::ScratchDirTest {};

// Every problems/<id>/tests/bad/ folder, by id.
std::vector<fs::path> corpus_dirs() {
  std::vector<fs::path> dirs;
  for (const auto& problem : fs::directory_iterator(fs::path(KINBENCH_SOURCE_DIR) / "problems")) {
    const fs::path bad = problem.path() / "tests" / "bad";
    if (problem.is_directory() && fs::is_directory(bad)) dirs.push_back(bad);
  }
  std::sort(dirs.begin(), dirs.end());
  return dirs;
}

// Every registered problem ships its corpus in its folder.
TEST_F(BadInputCorpus, EveryProblemHasOne) {
  std::set<std::string> ids;
  for (const auto& dir : corpus_dirs()) ids.insert(dir.parent_path().parent_path().filename());
  for (const auto& entry : kinbench::problem_registry()) EXPECT_TRUE(ids.contains(entry.name));
}

TEST_F(BadInputCorpus, EveryFileGetsItsExitCodeAndWords) {
  const fs::path& tmp = dir_;
  int files = 0, expectations = 0;
  for (const fs::path& dir : corpus_dirs()) {
    const std::string problem = dir.parent_path().parent_path().filename().string();
    ASSERT_TRUE(fs::exists(dir / "manifest.json")) << dir << " has no manifest.json";
    const auto manifest = nlohmann::json::parse(slurp(dir / "manifest.json"));
    int here = 0;
    for (const auto& entry : fs::directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (name == "manifest.json") continue;
      ++files, ++here;
      SCOPED_TRACE(problem + "/tests/bad/" + name);
      ASSERT_TRUE(manifest.contains(name)) << "a corpus file without an expectation";
      const auto& want = manifest[name];
      const std::string cmd = std::string(KINBENCH_CLI) + " solve --problem " + problem +
                              " --input " + entry.path().string() + " >" + (tmp / "out").string() +
                              " 2>" + (tmp / "err").string();
      const int status = std::system(cmd.c_str());
      ASSERT_TRUE(WIFEXITED(status));
      const int code = WEXITSTATUS(status);
      const std::string out = slurp(tmp / "out"), err = slurp(tmp / "err");
      EXPECT_EQ(code, want["exit"].get<int>()) << err << out.substr(0, 300);
      if (code == 2) {
        EXPECT_TRUE(out.empty());
        EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
        EXPECT_NE(err.find(name), std::string::npos) << err;
        for (const auto& w : want["words"]) {
          EXPECT_NE(err.find(w.get<std::string>()), std::string::npos) << w << " in " << err;
        }
      } else if (code == 0) {
        const auto result = nlohmann::json::parse(out);
        EXPECT_EQ(result["status"], want["status"]) << result["reason"];
        for (const auto& w : want["words"]) {
          EXPECT_NE(result["reason"].get<std::string>().find(w.get<std::string>()),
                    std::string::npos)
              << w << " in " << result["reason"];
        }
      }
    }
    EXPECT_EQ(here, static_cast<int>(manifest.size())) << dir << ": an expectation without a file";
    expectations += static_cast<int>(manifest.size());
  }
  EXPECT_GT(files, 0);
  EXPECT_EQ(files, expectations);
}

}  // namespace
