// Helpers shared by the problem tests: reading an Outcome's metrics and parametrising a test
// over every registered backend.
#pragma once

#include <gtest/gtest.h>

#include <cctype>
#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include "problems/instance.h"
#include "solvers/registry.h"

namespace kinbench::testing {

// The metric `name` of an outcome; NaN when absent.
inline double metric(const Outcome& o, const std::string& name) {
  for (const auto& [k, v] : o.metrics) {
    if (k == name) return v;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

inline std::vector<std::string> backend_names() {
  std::vector<std::string> names;
  for (const auto& s : solver_registry()) names.push_back(s.name);
  return names;
}

// A test name from a backend name ("nlopt:cobyla" -> "nlopt_cobyla").
inline std::string backend_test_name(const ::testing::TestParamInfo<std::string>& param) {
  std::string n = param.param;
  for (char& ch : n) ch = std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
  return n;
}

}  // namespace kinbench::testing

namespace kinbench {
// GoogleTest prints a Status by its name ("max_iterations"), not as a 4-byte object.
inline void PrintTo(Status status, std::ostream* os) { *os << to_string(status); }
}  // namespace kinbench
