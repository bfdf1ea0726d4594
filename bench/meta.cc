#include "bench/meta.h"

#include <ceres/version.h>
#include <nlopt.h>
#include <sched.h>
#include <unistd.h>

#include <Eigen/Core>
#include <array>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <memory>
#include <thread>

#include "IpoptConfig.h"

#ifndef KINBENCH_SOURCE_DIR
#define KINBENCH_SOURCE_DIR "."
#endif
#ifndef KINBENCH_CXX_COMPILER
#define KINBENCH_CXX_COMPILER "unknown"
#endif
#ifndef KINBENCH_CXX_FLAGS
#define KINBENCH_CXX_FLAGS "unknown"
#endif
#ifndef KINBENCH_BUILD_TYPE
#define KINBENCH_BUILD_TYPE "unknown"
#endif

namespace kinbench {
namespace {

// The first line a shell command prints ("" when it fails).
std::string first_line_of(const std::string& command) {
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen((command + " 2>/dev/null").c_str(), "r"),
                                             pclose);
  if (!pipe) return {};
  std::array<char, 512> buf{};
  if (std::fgets(buf.data(), buf.size(), pipe.get()) == nullptr) return {};
  std::string line(buf.data());
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
  return line;
}

std::string file_line(const std::string& path, const std::string& prefix) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (prefix.empty()) return line;
    if (line.rfind(prefix, 0) == 0) {
      const auto colon = line.find(':');
      return colon == std::string::npos ? line
                                        : line.substr(line.find_first_not_of(" \t", colon + 1));
    }
  }
  return {};
}

}  // namespace

std::string utc_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

nlohmann::json build_and_machine_info() {
  const std::string src = KINBENCH_SOURCE_DIR;
  const std::string commit = first_line_of("git -C '" + src + "' rev-parse HEAD");
  nlohmann::json git = {
      {"commit", commit.empty() ? nlohmann::json(nullptr) : nlohmann::json(commit)}};
  if (!commit.empty()) {
    // Dirty: tracked files changed (untracked files do not change what was built), outside
    // results/: the program's own output, which ./scripts/bench deletes before it runs.
    git["dirty"] = !first_line_of("git -C '" + src +
                                  "' status --porcelain --untracked-files=no -- . "
                                  "':(exclude)results'")
                        .empty();
  }
  int major = 0, minor = 0, bugfix = 0;
  nlopt_version(&major, &minor, &bugfix);
  char hostname[256] = {};
  gethostname(hostname, sizeof hostname - 1);
  const std::string host = hostname;
  cpu_set_t set;
  CPU_ZERO(&set);
  const int allowed = sched_getaffinity(0, sizeof set, &set) == 0 ? CPU_COUNT(&set) : 0;
  const std::string governor =
      file_line("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor", "");
  return {
      {"git", git},
      {"compiler", KINBENCH_CXX_COMPILER},
      {"flags", KINBENCH_CXX_FLAGS},
      {"build_type", KINBENCH_BUILD_TYPE},
      {"versions",
       {{"eigen", std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) +
                      "." + std::to_string(EIGEN_MINOR_VERSION)},
        {"ceres", CERES_VERSION_STRING},
        {"nlopt",
         std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(bugfix)},
        {"ipopt", IPOPT_VERSION}}},
      {"cpu",
       {{"model", file_line("/proc/cpuinfo", "model name")},
        {"cores", std::thread::hardware_concurrency()},
        {"cores_allowed", allowed},
        {"governor", governor.empty() ? nlohmann::json(nullptr) : nlohmann::json(governor)}}},
      {"os", first_line_of("uname -srm")},
      {"host", host},
  };
}

}  // namespace kinbench
