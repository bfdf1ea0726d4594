#include "bench/solve.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <string>

#include "bench/record.h"  // quantile
#include "core/outcome.h"
#include "core/verdict.h"
#include "solvers/registry.h"

namespace kinbench {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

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

// Whether a row gets a traced replay: it has an answer, and its solve ended on its own (a
// replay of a row that ran out of time would cost its whole time limit again).
bool replays(const SolveResult& r) {
  return !r.x.empty() && r.status != Status::kSkipped && r.status != Status::kTimeout &&
         r.status != Status::kError;
}

// The traced replay of a backend's row (docs/benchmarking.md, "Traces"): one more solve of the
// same input with a Trace, after the timed ones; then each recorded iterate judged with
// kinbench's objective, outside every clock, and the replay's answer as the final point (its
// time the replay's solve_time_s less the recording's own).
std::vector<TraceRow> traced_replay(const Instance& instance, std::string_view formulation,
                                    const Solver& backend, const AnyProblem& problem,
                                    const SolveOptions& options, const Outcome& row) {
  Trace trace;
  SolveOptions traced = options;
  traced.trace = &trace;
  const SolveResult replay = run_made_backend(backend, problem, traced);
  trace.finish();
  const double reference = row.reference ? row.reference->objective : kNaN;
  const auto judged = [&](const std::vector<double>& x, TraceRow* point) {
    const auto value = instance.evaluate_point(formulation, x);
    if (!value) return;
    point->objective = value->objective;
    point->objective_gap = objective_gap(value->objective, reference, value->floor);
    point->feasible = value->feasible ? 1 : 0;
  };
  std::vector<TraceRow> points;
  const int n = static_cast<int>(problem.num_parameters());
  for (const TracePoint& p : trace.points()) {
    TraceRow point{.counts = p.counts, .parameters = n, .time_s = p.time_s};
    if (static_cast<int>(p.x.size()) == n) judged(p.x, &point);
    points.push_back(point);
  }
  if (replay.x.empty()) return points;  // the replay gave no answer: no final point
  TraceRow last{.counts = {.iteration = replay.iterations,
                           .evaluations = replay.evaluations,
                           .jacobian_evaluations = replay.jacobian_evaluations},
                .parameters = n,
                .time_s = std::max(0.0, replay.solve_time_s - trace.excluded_s()),
                .final = true,
                .x_matches_row = same_answer(replay.x, row.result.x) ? 1 : 0};
  if (!points.empty()) {
    last.counts.gradient_norm = points.back().counts.gradient_norm;
    last.counts.step_norm = points.back().counts.step_norm;
    // The clock never runs back: a last iterate recorded after the backend's own clock stopped.
    last.time_s = std::max(last.time_s, points.back().time_s);
  }
  judged(replay.x, &last);
  points.push_back(last);
  return points;
}

// A backend on one formulation, both made once: a solve, then `repeats` more (their times in
// `times`), the last judged; then, when `trace` is given, the row's traced replay.
// A first solve that is `skipped` is not repeated.
Outcome backend_solves(const Instance& instance, std::string_view solver,
                       std::string_view formulation, const SolveOptions& options, int repeats,
                       std::vector<double>* times, std::vector<TraceRow>* trace) {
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
  std::unique_ptr<Solver> backend;
  if (problem) {
    // The backend is made once a row, as the formulation is.
    const SolverEntry* entry = find_solver(solver);
    backend = entry ? entry->make() : nullptr;
    out.result = backend ? run_made_backend(*backend, *problem, options) : no_such_solver(solver);
    for (int r = 0; backend && r < repeats && out.result.status != Status::kSkipped; ++r) {
      out.result = run_made_backend(*backend, *problem, options);
      times->push_back(out.result.solve_time_s);
    }
  }
  instance.assess_backend(options, &out);
  if (trace && backend && replays(out.result)) {
    *trace = traced_replay(instance, formulation, *backend, *problem, options, out);
  }
  return out;
}

// A direct solver's trace: its row's answer, one point at the row's median time (a closed form
// has no iterates; the row's own answer needs no replay).
std::vector<TraceRow> direct_trace(const Outcome& o, const std::vector<double>& times) {
  const Status status = o.result.status;
  if (!std::isfinite(o.objective) || status == Status::kSkipped || status == Status::kTimeout ||
      status == Status::kError) {
    return {};  // no answer (a direct method's answer is judged, not a SolveResult::x)
  }
  std::vector<double> sorted = times;
  std::sort(sorted.begin(), sorted.end());
  const auto metric = [&](const char* name) {
    for (const auto& [k, v] : o.metrics) {
      if (k == name) return v;
    }
    return kNaN;
  };
  TraceRow point{.counts = {.iteration = o.result.iterations,
                            .evaluations = o.result.evaluations,
                            .jacobian_evaluations = o.result.jacobian_evaluations},
                 .parameters = 0,  // a direct method solves no formulation
                 .time_s = sorted.empty() ? o.result.solve_time_s : quantile(sorted, 0.5),
                 .objective = o.objective,
                 .objective_gap = metric("objective_gap"),
                 .final = true,
                 .x_matches_row = 1};
  if (std::isfinite(o.objective)) point.feasible = metric("feasible") == 1.0 ? 1 : 0;
  return {point};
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
  return backend_solves(instance, solver, formulation, options, 0, &none, nullptr);
}

Outcome solve_timed(const Instance& instance, std::string_view solver, std::string_view formulation,
                    const SolveOptions& options, int repeats, std::vector<double>* times,
                    std::vector<TraceRow>* trace) {
  times->clear();
  if (trace) trace->clear();
  if (find_solver(solver) != nullptr) {
    return backend_solves(instance, solver, formulation, options, repeats, times, trace);
  }
  // A direct solver (or no solver at all): each solve is the whole solve.
  Outcome o = solve(instance, solver, formulation, options);  // warm-up
  for (int r = 0; r < repeats && o.result.status != Status::kSkipped; ++r) {
    o = solve(instance, solver, formulation, options);
    times->push_back(o.result.solve_time_s);
  }
  if (trace) *trace = direct_trace(o, *times);
  return o;
}

}  // namespace kinbench
