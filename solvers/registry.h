// The registry of generic backends: one line per backend in registry.cc.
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

// The backends (each defined in its own file).
std::unique_ptr<Solver> make_ceres_solver(bool dogleg);
std::unique_ptr<Solver> make_nlopt_solver(
    std::string_view algorithm);  // "slsqp", "lbfgs", "cobyla"
std::unique_ptr<Solver> make_ipopt_solver(bool limited_memory);
std::unique_ptr<Solver> make_tiny_solver();

}  // namespace kinbench
