#include "problems/registry.h"

namespace kinbench {

const std::vector<ProblemEntry>& problem_registry() {
  static const std::vector<ProblemEntry> registry = {
      rigid_correction_entry(),
      circle_fit_entry(),
      stewart_fk_entry(),
  };
  return registry;
}

const ProblemEntry* find_problem(std::string_view name) {
  for (const auto& entry : problem_registry()) {
    if (entry.name == name) return &entry;
  }
  return nullptr;
}

}  // namespace kinbench
