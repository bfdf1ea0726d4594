// What meta.json records about the build and the machine (docs/benchmarking.md).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "solvers/registry.h"  // LibraryVersion

namespace kinbench {

// git commit and dirty flag of the source tree, compiler and flags, build type, CPU model,
// core count, frequency governor (null when the machine does not expose it), OS, and:
//   "versions": every library kinbench links whose version it can know, name -> version text:
//     eigen, ceres, nlopt, ipopt (these four always); glog, gflags, suitesparse, mumps, blas,
//     lapack as the process loaded them (each only when loaded); nlohmann_json, tomlplusplus;
//     every registered backend's SolverEntry::libraries; and what register_library_version
//     added (the CLI's cli11). A version that only the Debian package gives says so
//     ("3.10.3-13 (Debian package libatlas3-base)").
//   "library_files": the shared library file each of glog, gflags, suitesparse, mumps, blas
//     and lapack was loaded from, symbolic links resolved (which BLAS alternative, say).
//   "caller": set_caller_info's, or null.
nlohmann::json build_and_machine_info();

// A library linked by a layer above the harness (the CLI's CLI11: cli_main records it) or by
// the program that calls kinbench, recorded in meta.json "versions" under its name (a second
// call with the same name replaces the first). Call before run_suite; not thread-safe.
void register_library_version(LibraryVersion library);

// The program that calls kinbench (an external project's own tool around run_suite or
// cli_main): recorded in meta.json as "caller": {"name", "version", "commit"}; null until set.
// An all-empty CallerInfo clears it. Call before run_suite; not thread-safe.
struct CallerInfo {
  std::string name, version, commit;
};
void set_caller_info(CallerInfo info);

// The current time as an ISO 8601 UTC string.
std::string utc_now();

}  // namespace kinbench
