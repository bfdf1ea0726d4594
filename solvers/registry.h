// The registry of generic backends: one entry per backend (and variant) in registry.cc.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/solver.h"

namespace kinbench {

struct SolverEntry {
  std::string name;         // stable, lower-case: "ceres", "ceres:dogleg", ...
  std::string description;  // one line for `kinbench list`
  std::function<std::unique_ptr<Solver>()> make;
};

const std::vector<SolverEntry>& solver_registry();
// Adds a backend (before any suite or solve uses the registry; not thread-safe). Throws
// std::invalid_argument for an empty or taken name. docs/adding-a-backend.md.
void register_solver(SolverEntry entry);
// nullptr when no backend has that name.
const SolverEntry* find_solver(std::string_view name);

}  // namespace kinbench
