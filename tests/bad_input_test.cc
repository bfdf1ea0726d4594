// The bad-input corpus (tests/data/bad/, issue #7): every file through `kinbench solve`, with
// the exit code and the words its error (or, for inputs that are valid but degenerate, the
// result's reason) must contain, from tests/data/bad/manifest.json. Exit 2: nothing on stdout,
// one line on stderr naming the file. Exit 0: a JSON result with the expected status.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "tests/testing/scratch.h"

namespace {
namespace fs = std::filesystem;

using kinbench::testing::slurp;

class BadInputCorpus : public kinbench::testing::ScratchDirTest {};

TEST_F(BadInputCorpus, EveryFileGetsItsExitCodeAndWords) {
  const fs::path dir = fs::path(KINBENCH_SOURCE_DIR) / "tests/data/bad";
  const auto manifest = nlohmann::json::parse(slurp(dir / "manifest.json"));
  const fs::path& tmp = dir_;
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name == "manifest.json") continue;
    ++files;
    SCOPED_TRACE(name);
    ASSERT_TRUE(manifest.contains(name)) << "a corpus file without an expectation";
    const auto& want = manifest[name];
    const std::string problem = name.substr(0, name.find("__"));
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
        EXPECT_NE(result["reason"].get<std::string>().find(w.get<std::string>()), std::string::npos)
            << w << " in " << result["reason"];
      }
    }
  }
  EXPECT_EQ(files, static_cast<int>(manifest.size())) << "an expectation without a file";
}

}  // namespace
