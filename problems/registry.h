// The registry of problems: one line per problem in registry.cc.
#pragma once

#include <string_view>
#include <vector>

#include "problems/instance.h"

namespace kinbench {

const std::vector<ProblemEntry>& problem_registry();
// Adds a problem (before any suite or solve uses the registry: it may move the entries; not
// thread-safe). Throws std::invalid_argument for an empty or taken name.
void register_problem(ProblemEntry entry);
// nullptr when no problem has that name.
const ProblemEntry* find_problem(std::string_view name);

// Each problem's entry (defined in problems/<id>/problem.cc).
ProblemEntry rigid_correction_entry();
ProblemEntry circle_fit_entry();
ProblemEntry stewart_fk_entry();

}  // namespace kinbench
