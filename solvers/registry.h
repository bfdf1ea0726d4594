// The registry of generic backends: one entry per backend (and variant) in registry.cc.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/solver.h"

namespace kinbench {

// A library and its version, as meta.json records it ("versions": name -> version).
struct LibraryVersion {
  std::string name;     // lower-case: "ceres", "nlopt", "gsl"
  std::string version;  // the library's own version text: "2.1.0"
};

struct SolverEntry {
  std::string name;         // stable, lower-case: "ceres", "ceres:dogleg", ...
  std::string description;  // one line for `kinbench list`
  std::function<std::unique_ptr<Solver>()> make;
  // The libraries the backend uses, with their versions: meta.json records them in
  // "versions" and in "backends".<name>."libraries" (docs/benchmarking.md). An external
  // backend on GSL lists {"gsl", "2.7.1"}. Empty by default, so that an entry
  // {"name", "description", make} needs none.
  std::vector<LibraryVersion> libraries = {};
};

const std::vector<SolverEntry>& solver_registry();
// Adds a backend (before any suite or solve uses the registry; not thread-safe). Throws
// std::invalid_argument for an empty or taken name. docs/adding-a-backend.md.
void register_solver(SolverEntry entry);
// nullptr when no backend has that name.
const SolverEntry* find_solver(std::string_view name);

}  // namespace kinbench
