// What meta.json records about the build and the machine (docs/benchmarking.md).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace kinbench {

// git commit and dirty flag of the source tree, compiler and flags, build type, library
// versions (Eigen, Ceres, NLopt, Ipopt), CPU model, core count, frequency governor (null when
// the machine does not expose it), OS.
nlohmann::json build_and_machine_info();

// The current time as an ISO 8601 UTC string.
std::string utc_now();

}  // namespace kinbench
