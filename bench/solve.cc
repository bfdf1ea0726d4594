#include "bench/solve.h"

#include <exception>
#include <memory>
#include <string>

#include "core/outcome.h"
#include "solvers/registry.h"

namespace kinbench {

namespace {

// One solve by a backend made already: its exceptions are an `error` row, not a crash.
SolveResult run_made_backend(const Solver& backend, const AnyProblem& problem,
                             const SolveOptions& options) {
  if (auto why = backend.unsupported_reason(problem.traits()); !why.empty()) return skipped(why);
  try {
    return backend.solve(problem, options);
  } catch (const std::exception& e) {
    SolveResult result;
    result.status = Status::kError;
    result.reason = std::string("the backend threw: ") + e.what();
    result.raw_status = "exception";
    return result;
  }
}

SolveResult no_such_solver(std::string_view solver) {
  SolveResult result;
  result.status = Status::kError;
  result.reason = "no solver named '" + std::string(solver) + "'";
  return result;
}

// A backend's words about its options quote keys and values whole; one given at length (a
// 3000-character value) is echoed as an excerpt (core/outcome.h, kMaxEchoedChars), as every
// other error of kinbench echoes what it was given (issue 27).
std::string shorten_echoes(std::string why, const BackendOptions& given) {
  const auto shorten = [&](const std::string& text) {
    if (text.size() <= kMaxEchoedChars) return;
    const std::string shown = excerpt(text);
    for (size_t i = 0; (i = why.find(text, i)) != std::string::npos; i += shown.size()) {
      why.replace(i, text.size(), shown);
    }
  };
  for (const auto& [key, value] : given) shorten(key), shorten(value);
  return why;
}

}  // namespace

SolveResult run_backend(std::string_view solver, const AnyProblem& problem,
                        const SolveOptions& options) {
  const SolverEntry* entry = find_solver(solver);
  if (entry == nullptr) return no_such_solver(solver);
  return run_made_backend(*entry->make(), problem, options);
}

std::string check_solver_options(const ProblemEntry& entry, std::string_view solver,
                                 BackendOptions* options) {
  for (const auto& d : entry.direct_solvers) {
    if (d.name == solver) {
      if (options->empty()) return {};
      return "solver '" + d.name + "' is a direct method of " + entry.name +
             ": it takes no options";
    }
  }
  const SolverEntry* backend = find_solver(solver);
  if (backend == nullptr) return "no solver named '" + excerpt(solver) + "'";
  const BackendOptions given = *options;
  if (auto why = backend->make()->check_options(options); !why.empty()) {
    return "solver '" + backend->name + "': " + shorten_echoes(std::move(why), given);
  }
  return {};
}

std::string check_solver_limits(std::string_view solver, const BackendOptions& options,
                                const SolveOptions& limits) {
  const SolverEntry* backend = find_solver(solver);
  if (backend == nullptr || options.empty()) return {};
  if (auto why = backend->make()->check_limits(options, limits); !why.empty()) {
    return "solver '" + backend->name + "': " + shorten_echoes(std::move(why), options);
  }
  return {};
}

namespace {

// A backend on one formulation, both made once: a solve, then `repeats` more (their times in
// `times`), the last judged. A first solve that is `skipped` is not repeated.
Outcome backend_solves(const Instance& instance, std::string_view solver,
                       std::string_view formulation, const SolveOptions& options, int repeats,
                       std::vector<double>* times) {
  (void)instance.reference();  // before the backend's solves, never inside their timing
  Outcome out;
  out.solver = solver;
  out.formulation = formulation;
  std::unique_ptr<AnyProblem> problem;
  try {
    problem = instance.formulation(formulation);
  } catch (const FormulationUnavailable& e) {
    out.result = skipped(e.what());
  }
  if (problem) {
    // The backend is made once a row, as the formulation is.
    const SolverEntry* entry = find_solver(solver);
    const std::unique_ptr<Solver> backend = entry ? entry->make() : nullptr;
    out.result = backend ? run_made_backend(*backend, *problem, options) : no_such_solver(solver);
    for (int r = 0; backend && r < repeats && out.result.status != Status::kSkipped; ++r) {
      out.result = run_made_backend(*backend, *problem, options);
      times->push_back(out.result.solve_time_s);
    }
  }
  instance.assess_backend(options, &out);
  return out;
}

}  // namespace

Outcome solve(const Instance& instance, std::string_view solver, std::string_view formulation,
              const SolveOptions& options) {
  if (!options.backend_options.empty() && find_solver(solver) == nullptr) {
    Outcome out;
    out.solver = solver;
    out.formulation = kClosedForm;
    out.result.status = Status::kError;
    out.result.raw_status = "options";
    out.result.reason = "solver '" + std::string(solver) + "' takes no options: it is no backend";
    return out;
  }
  if (auto direct = instance.solve_direct(solver, options)) return std::move(*direct);
  std::vector<double> none;
  return backend_solves(instance, solver, formulation, options, 0, &none);
}

Outcome solve_timed(const Instance& instance, std::string_view solver, std::string_view formulation,
                    const SolveOptions& options, int repeats, std::vector<double>* times) {
  times->clear();
  if (find_solver(solver) != nullptr) {
    return backend_solves(instance, solver, formulation, options, repeats, times);
  }
  // A direct solver (or no solver at all): each solve is the whole solve.
  Outcome o = solve(instance, solver, formulation, options);  // warm-up
  for (int r = 0; r < repeats && o.result.status != Status::kSkipped; ++r) {
    o = solve(instance, solver, formulation, options);
    times->push_back(o.result.solve_time_s);
  }
  return o;
}

}  // namespace kinbench
