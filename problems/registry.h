// The registry of problems: every folder problems/CMakeLists.txt adds (one line per problem),
// in that order; more can be registered at run time (register_problem).
#pragma once

#include <string_view>
#include <vector>

#include "problems/instance.h"

namespace kinbench {

const std::vector<ProblemEntry>& problem_registry();
// Adds a problem (before any suite or solve uses the registry: it may move the entries; not
// thread-safe). Throws std::invalid_argument for an empty or taken name, or a basin distance
// that is not a positive finite number.
void register_problem(ProblemEntry entry);
// nullptr when no problem has that name.
const ProblemEntry* find_problem(std::string_view name);

}  // namespace kinbench
