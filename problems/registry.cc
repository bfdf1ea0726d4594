#include "problems/registry.h"

#include <cmath>
#include <stdexcept>

namespace kinbench {

// Each problem's entry, defined in problems/<id>/ (problem_list.inc is generated from the
// add_subdirectory lines of problems/CMakeLists.txt, in their order).
#define KINBENCH_PROBLEM(id) ProblemEntry id##_entry();
#include "problem_list.inc"
#undef KINBENCH_PROBLEM

namespace {

// The entry as the registry keeps it: its reader sets the entry's basin distance on every
// instance it reads (ProblemEntry::basin_distance).
ProblemEntry registered(ProblemEntry entry) {
  if (!(entry.basin_distance > 0.0) || !std::isfinite(entry.basin_distance)) {
    throw std::invalid_argument("register_problem: '" + entry.name +
                                "' has a basin distance that is not a positive finite number");
  }
  if (entry.from_json) {
    entry.from_json = [read = std::move(entry.from_json),
                       distance = entry.basin_distance](const nlohmann::json& doc) {
      std::unique_ptr<Instance> instance = read(doc);
      if (instance) instance->set_basin_distance(distance);
      return instance;
    };
  }
  return entry;
}

std::vector<ProblemEntry>& registry() {
  static std::vector<ProblemEntry> entries = {
#define KINBENCH_PROBLEM(id) registered(id##_entry()),
#include "problem_list.inc"
#undef KINBENCH_PROBLEM
  };
  return entries;
}

}  // namespace

const std::vector<ProblemEntry>& problem_registry() { return registry(); }

void register_problem(ProblemEntry entry) {
  if (entry.name.empty() || find_problem(entry.name) != nullptr || !entry.from_json) {
    throw std::invalid_argument("register_problem: the name '" + entry.name +
                                "' is empty or taken, or the entry has no reader");
  }
  registry().push_back(registered(std::move(entry)));
}

const ProblemEntry* find_problem(std::string_view name) {
  for (const auto& entry : problem_registry()) {
    if (entry.name == name) return &entry;
  }
  return nullptr;
}

}  // namespace kinbench
