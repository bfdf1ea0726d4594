#include "bench/meta.h"

#include <ceres/version.h>
#include <dlfcn.h>
#include <link.h>
#include <nlopt.h>
#include <sched.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <thread>
#include <utility>
#include <vector>

#include "IpoptConfig.h"
#include "bench/io.h"

#if __has_include(<toml++/impl/version.h>)
#include <toml++/impl/version.h>
#elif __has_include(<toml++/impl/version.hpp>)
#include <toml++/impl/version.hpp>
#else
#include <toml++/toml.h>
#endif
#if __has_include(<suitesparse/SuiteSparse_config.h>)
#include <suitesparse/SuiteSparse_config.h>
#endif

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

std::string dotted(int major, int minor, int patch) {
  return std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(patch);
}

// Libraries added by register_library_version, and set_caller_info's caller.
std::map<std::string, std::string>& registered_libraries() {
  static std::map<std::string, std::string> libraries;
  return libraries;
}
std::optional<CallerInfo>& caller() {
  static std::optional<CallerInfo> info;
  return info;
}

// The shared libraries this process has loaded, each as the real file (symbolic links, such as
// Debian's /etc/alternatives for libblas.so.3, resolved).
std::vector<std::filesystem::path> loaded_files() {
  std::vector<std::string> names;
  dl_iterate_phdr(
      [](dl_phdr_info* info, size_t, void* data) {
        if (info->dlpi_name != nullptr && info->dlpi_name[0] != '\0') {
          static_cast<std::vector<std::string>*>(data)->push_back(info->dlpi_name);
        }
        return 0;
      },
      &names);
  std::vector<std::filesystem::path> files;
  for (const auto& name : names) {
    std::error_code error;
    const auto real = std::filesystem::canonical(name, error);
    files.push_back(error ? std::filesystem::path(name) : real);
  }
  return files;
}

// The loaded file whose name (as linked, or as resolved) starts with one of `prefixes`.
std::optional<std::filesystem::path> loaded(const std::vector<std::filesystem::path>& files,
                                            std::initializer_list<const char*> prefixes) {
  for (const char* prefix : prefixes) {
    for (const auto& file : files) {
      if (file.filename().string().rfind(prefix, 0) == 0) return file;
    }
  }
  return std::nullopt;
}

// The version in a library file's name after ".so.": libglog.so.0.6.0 -> 0.6.0 (what the
// library's own build writes there; empty when the name has none).
std::string file_name_version(const std::filesystem::path& file) {
  const std::string name = file.filename().string();
  const auto so = name.find(".so.");
  if (so == std::string::npos) return {};
  const std::string v = name.substr(so + 4);
  if (v.empty() || v.find_first_not_of("0123456789.") != std::string::npos) return {};
  return v;
}

// The Debian packages that own `files`, and their versions: "<package> <version>" by file.
// Ownership is read from dpkg's file lists directly (dpkg-query -S takes 0.6 s here, the lists
// 0.05 s), the versions from dpkg-query. Empty without dpkg.
std::map<std::filesystem::path, std::string> debian_packages(
    const std::vector<std::filesystem::path>& files) {
  std::map<std::filesystem::path, std::string> owner;
  std::map<std::string, std::filesystem::path> wanted;  // a listed path -> the file
  for (const auto& f : files) {
    const std::string p = f.string();
    wanted[p] = f;
    if (p.rfind("/usr/", 0) == 0) wanted[p.substr(4)] = f;  // lists from before usrmerge
  }
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator("/var/lib/dpkg/info", error)) {
    if (entry.path().extension() != ".list") continue;
    std::ifstream in(entry.path());
    std::string line;
    while (std::getline(in, line)) {
      const auto it = wanted.find(line);
      if (it != wanted.end() && !owner.count(it->second)) owner[it->second] = entry.path().stem();
    }
    if (owner.size() == files.size()) break;
  }
  std::set<std::string> packages;
  for (const auto& [file, package] : owner) packages.insert(package);
  if (packages.empty()) return {};
  std::string command = "dpkg-query -W -f='${binary:Package} ${Version}\\n'";
  for (const auto& p : packages) command += " '" + p + "'";
  std::map<std::string, std::string> version;  // package -> version
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen((command + " 2>/dev/null").c_str(), "r"),
                                             pclose);
  if (pipe) {
    std::array<char, 512> buf{};
    while (std::fgets(buf.data(), buf.size(), pipe.get()) != nullptr) {
      std::string line(buf.data());
      while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.pop_back();
      const auto space = line.find(' ');
      if (space != std::string::npos) version[line.substr(0, space)] = line.substr(space + 1);
    }
  }
  std::map<std::filesystem::path, std::string> out;
  for (const auto& [file, package] : owner) {
    // dpkg-query names a package of one architecture without it ("libfoo"), of several with
    // it ("libatlas3-base:amd64"), and the list file the same way.
    auto v = version.find(package);
    if (v == version.end()) v = version.find(package.substr(0, package.find(':')));
    if (v != version.end()) out[file] = package.substr(0, package.find(':')) + " " + v->second;
  }
  return out;
}

// The libraries known only at run time, as the process loaded them: name -> version, and the
// files they came from. Found once per process (the dpkg lookup takes a tenth of a second).
struct RuntimeLibraries {
  std::map<std::string, std::string> versions;
  std::map<std::string, std::string> files;
};

const RuntimeLibraries& runtime_libraries() {
  static const RuntimeLibraries found = [] {
    RuntimeLibraries r;
    const auto files = loaded_files();
    struct Wanted {
      const char* name;
      std::initializer_list<const char*> prefixes;
      bool own_version;  // the file name's version is the library's (else only dpkg's)
    };
    // MUMPS' file name carries its soname's version (libdmumps_seq-5.5.0.so for MUMPS 5.5.1);
    // BLAS and LAPACK are an interface with several implementations: which one is the package.
    const Wanted wanted[] = {
        {"glog", {"libglog.so"}, true},
        {"gflags", {"libgflags.so", "libgflags_nothreads.so"}, true},
        {"suitesparse", {"libsuitesparseconfig.so"}, false},
        {"mumps", {"libdmumps"}, false},
        {"blas", {"libblas.so", "libopenblas", "libmkl_rt", "libblis"}, false},
        {"lapack", {"liblapack.so", "libopenblas", "libmkl_rt"}, false},
    };
    std::map<std::string, std::filesystem::path> found_files;
    std::vector<std::filesystem::path> owned;
    for (const auto& w : wanted) {
      if (const auto file = loaded(files, w.prefixes)) {
        found_files[w.name] = *file;
        r.files[w.name] = file->string();
        owned.push_back(*file);
      }
    }
    const auto packages = debian_packages(owned);
    for (const auto& w : wanted) {
      const auto f = found_files.find(w.name);
      if (f == found_files.end()) continue;
      std::string version = w.own_version ? file_name_version(f->second) : std::string();
      if (std::string(w.name) == "suitesparse") {
        // SuiteSparse_config's own answer, from the library Ceres loaded.
        using VersionFn = int (*)(int*);
        if (auto fn = reinterpret_cast<VersionFn>(dlsym(RTLD_DEFAULT, "SuiteSparse_version"))) {
          int v[3] = {0, 0, 0};
          fn(v);
          version = dotted(v[0], v[1], v[2]);
        }
      }
      if (version.empty()) {
        const auto p = packages.find(f->second);
        version = p != packages.end()
                      ? p->second.substr(p->second.find(' ') + 1) + " (Debian package " +
                            p->second.substr(0, p->second.find(' ')) + ")"
                      : "unknown (" + f->second.filename().string() + ")";
      }
      r.versions[w.name] = version;
    }
    return r;
  }();
  return found;
}

}  // namespace

void register_library_version(LibraryVersion library) {
  registered_libraries()[std::move(library.name)] = std::move(library.version);
}

void set_caller_info(CallerInfo info) {
  if (info.name.empty() && info.version.empty() && info.commit.empty()) {
    caller().reset();
  } else {
    caller() = std::move(info);
  }
}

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
  nlohmann::json versions = {
      {"eigen", dotted(EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION)},
      {"ceres", CERES_VERSION_STRING},
      {"nlopt", dotted(major, minor, bugfix)},
      {"ipopt", IPOPT_VERSION},
      {"nlohmann_json", dotted(NLOHMANN_JSON_VERSION_MAJOR, NLOHMANN_JSON_VERSION_MINOR,
                               NLOHMANN_JSON_VERSION_PATCH)},
      {"tomlplusplus", dotted(TOML_LIB_MAJOR, TOML_LIB_MINOR, TOML_LIB_PATCH)},
  };
  const RuntimeLibraries& runtime = runtime_libraries();
  for (const auto& [name, version] : runtime.versions) versions[name] = version;
#ifdef SUITESPARSE_MAIN_VERSION
  if (!versions.contains("suitesparse")) {  // not loaded: the headers Ceres was built beside
    versions["suitesparse"] =
        dotted(SUITESPARSE_MAIN_VERSION, SUITESPARSE_SUB_VERSION, SUITESPARSE_SUBSUB_VERSION);
  }
#endif
  // Every backend's own, then the registered ones. A backend that names a library already
  // recorded with another version (its own build of it, say) adds its version beside it.
  for (const auto& entry : solver_registry()) {
    for (const auto& library : entry.libraries) {
      const std::string name = utf8_escaped(library.name), version = utf8_escaped(library.version);
      if (!versions.contains(name)) {
        versions[name] = version;
      } else if (const std::string known = versions[name].get<std::string>();
                 known != version && known.find(" | " + entry.name + ": ") == std::string::npos) {
        versions[name] = known + " | " + entry.name + ": " + version;
      }
    }
  }
  for (const auto& [name, version] : registered_libraries()) {
    versions[utf8_escaped(name)] = utf8_escaped(version);
  }
  nlohmann::json callers = nullptr;
  if (caller()) {
    callers = {{"name", utf8_escaped(caller()->name)},
               {"version", utf8_escaped(caller()->version)},
               {"commit", utf8_escaped(caller()->commit)}};
  }
  return {
      {"git", git},
      {"compiler", KINBENCH_CXX_COMPILER},
      {"flags", KINBENCH_CXX_FLAGS},
      {"build_type", KINBENCH_BUILD_TYPE},
      {"versions", versions},
      {"library_files", runtime.files},
      {"caller", callers},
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
