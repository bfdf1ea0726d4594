#include "problems/registry.h"

#include <stdexcept>

namespace kinbench {

// Each problem's entry, defined in problems/<id>/ (problem_list.inc is generated from the
// add_subdirectory lines of problems/CMakeLists.txt, in their order).
#define KINBENCH_PROBLEM(id) ProblemEntry id##_entry();
#include "problem_list.inc"
#undef KINBENCH_PROBLEM

namespace {

std::vector<ProblemEntry>& registry() {
  static std::vector<ProblemEntry> entries = {
#define KINBENCH_PROBLEM(id) id##_entry(),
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
  registry().push_back(std::move(entry));
}

const ProblemEntry* find_problem(std::string_view name) {
  for (const auto& entry : problem_registry()) {
    if (entry.name == name) return &entry;
  }
  return nullptr;
}

}  // namespace kinbench
