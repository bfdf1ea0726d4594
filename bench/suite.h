// Benchmark suites (docs/suites.md): a file names problems, instance sources (shipped files,
// generators with parameter grids, trajectories), solvers, formulations, initial guesses,
// repeats and a time limit. A suite expands into a deterministic list of jobs; a job is one
// solver × formulation × init on one instance (or on every step of one trajectory, in order)
// and yields one CSV row per instance.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/settings.h"
#include "problems/instance.h"
#include "problems/registry.h"

namespace kinbench {

// A suite file that cannot be used; the message names the file and the fault.
class SuiteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// expand() stopped because its `stop` said so (an interrupt): nothing was built.
class ExpansionStopped : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A configuration of a backend (docs/suites.md): a suite's solver table
// `{ name = "ipopt", label = "ipopt:adaptive", options = { mu_strategy = "adaptive" } }`, or a
// plain name. Its rows' `solver` column is the label, their `solver_options` column the
// options' canonical text.
struct SolverConfig {
  std::string name;        // the registered solver that runs
  std::string label;       // `name`, or `name:suffix`
  BackendOptions options;  // checked by the backend, canonical (Solver::check_options)
};

// One [[group]] of a suite: one problem, its sources, what solves them.
struct SuiteGroup {
  std::string problem;
  std::vector<std::string> solvers;         // names or globs over the problem's solvers
  std::vector<SolverConfig> solver_tables;  // the solver entries given as tables
  std::vector<std::string> formulations;    // empty: all of the problem's
  std::vector<std::string> inits;           // initial-guess kinds of iterative solvers
  std::vector<std::string> files;           // instance files (resolved, sorted)
  // The generator: every combination of the grid's values, `trials` seeds each.
  bool generated = false;
  int trials = 1;
  std::uint64_t seed = 1;
  std::vector<std::pair<std::string, std::vector<double>>> grid;  // generator parameter lists
  int steps = 0;                                                  // > 0: trajectories
  // The group's own repeats, time_limit_s, max_iterations, target_gap; the rest is the suite's.
  RowSettingsLayer settings;
};

inline constexpr std::int64_t kDefaultMaxJobs = 200000;

// What `kinbench run --suite` overrides (--repeats, --time-limit, --max-iterations,
// --target-gap): each one given replaces the suite's value and every group's, before the
// groups' solver tables are checked against the bounds. Recorded in meta.json
// (suite.overrides) and in the suite's hash, so that --resume and merge keep runs with other
// settings apart.
using SuiteOverrides = RowSettingsLayer;
// What a layer of settings sets, {"repeats": 1, ...} (meta.json's suite.overrides).
nlohmann::json settings_json(const RowSettingsLayer& layer);
// A row's settings as meta.json and the solve JSON write them.
nlohmann::json settings_json(const RowSettings& settings);

// What `kinbench run --suite` selects of a suite (--problem, --solver, --instance): globs
// (fnmatch) over the groups' problems, the solver labels and the rows' instance names; empty:
// everything. A glob that selects nothing of the suite is refused (SuiteError), never an empty
// or silently smaller run. Recorded in meta.json (suite.filters) and in the suite's hash.
struct SuiteFilters {
  std::vector<std::string> problems, solvers, instances;
  bool empty() const { return problems.empty() && solvers.empty() && instances.empty(); }
  nlohmann::json to_json() const;  // {"problem": [...], ...}: the ones given
};

struct Suite {
  std::string name;
  std::string path;  // the file it was read from ("" for an ad hoc suite)
  std::string hash;  // of the file's bytes ("fnv1a64:<hex>")
  // The command line's overrides over the file's top-level keys over the defaults
  // (core/settings.h); a group's rows have the group's own keys over these, the overrides
  // still first (job_settings).
  RowSettings settings;
  // expand() refuses a suite of more jobs, or instances, than this (`kinbench run --max-jobs`):
  // the default suite has 5752 jobs; a million take about a minute and 2.4 GB to expand here.
  std::int64_t max_jobs = kDefaultMaxJobs;
  std::vector<SuiteGroup> groups;
  SuiteOverrides overrides;  // what the command line replaced (applied above and in groups)
  SuiteFilters filters;      // what the command line selected (applied by expand)
};

// Reads a .toml or .json suite. `name_or_path` is a path, or the name of a shipped suite
// (bench/suites/<name>.toml or .json under `suites_dir`). Throws SuiteError.
Suite read_suite(const std::string& name_or_path, const std::string& suites_dir,
                 const SuiteOverrides& overrides = {});
// Validates and resolves a suite given as JSON (the TOML reader converts to this);
// `base_dir` resolves relative instance paths.
Suite suite_from_json(const nlohmann::json& doc, const std::string& where,
                      const std::string& base_dir, const SuiteOverrides& overrides = {});

// Sets the command line's selection of `suite` and folds it into the suite's hash.
void apply_filters(Suite* suite, const SuiteFilters& filters);

// The identity of a row (the resume and merge key, docs/csv-schema.md).
struct RowId {
  std::string problem, instance, formulation, solver, solver_options;
  int trial = 0;
  std::string seed, noise, init;
  std::string key() const;  // the nine fields joined with a separator no field holds
};

// One unit of work: every row it yields shares solver, formulation and init.
struct Job {
  int group = 0;
  const ProblemEntry* problem = nullptr;
  // `solver` is the configuration's label (the rows' solver column); `backend` the registered
  // solver that runs, with `backend_options`.
  std::string solver, backend, formulation, init;  // formulation "closed_form" for direct solvers
  BackendOptions backend_options;
  // The formulation its initial guesses are parameters of: `formulation`, or a direct solver's
  // NamedItem::guess_formulation ("" for one that takes no guess).
  std::string guess_formulation;
  // Everything else that decides its rows (resolved once: job_settings).
  RowSettings settings;
  // The instances in order (one, or the steps of a trajectory) and their row ids.
  std::vector<std::shared_ptr<const Instance>> instances;
  std::vector<RowId> rows;
  bool trajectory = false;
  // What its instances were read or generated from ("instance file <path>", or a group's
  // generated instances) and a hash of their content: meta.json records them, and --resume
  // refuses to continue rows made from other inputs.
  std::string input, input_hash;
  // The generator parameters its instances were made from (checked, every key; the CSV's
  // param_<key> columns); null for an instance file.
  nlohmann::json params;
};

// A group's rows' settings: the command line's overrides, then the group's keys, then the
// suite's (which already hold the overrides and the defaults).
RowSettings job_settings(const Suite& suite, const SuiteGroup& group);

// An upper bound of the jobs and instances a suite expands to (init kinds an instance cannot
// provide are counted), computed without building anything; doubles, so that no grid
// overflows.
struct SuiteSize {
  double jobs = 0.0, instances = 0.0;
};
SuiteSize suite_size(const Suite& suite);

// The suite's jobs in a fixed order: groups in order; within a group, instances (files, then
// grid points × trials), then solvers in the problem's order, formulations, inits. Builds
// (generates) every instance. Throws SuiteError for an instance that cannot be built, and for a
// suite above Suite::max_jobs. `stop` (when given) is asked before each instance file, trial
// and source: true throws ExpansionStopped, so that a signal need not wait for 60,000
// instances.
std::vector<Job> expand(const Suite& suite, const std::function<bool()>& stop = {});

// The union of the metric names of the suite's problems, in registry order: the CSV's
// metric_<name> columns.
std::vector<std::string> suite_metrics(const Suite& suite);
// The union of the generator parameter names of the suite's problems, in registry order,
// without "seed" and "noise" (the seed and noise columns): the CSV's param_<key> columns.
std::vector<std::string> suite_params(const Suite& suite);

// The group's solver configurations in order: for each of the problem's solvers in registry
// order, the plain entry if a name or glob matches it, then its tables in the order given.
std::vector<SolverConfig> group_solvers(const SuiteGroup& group, const ProblemEntry& entry);

// fnv1a64 of a byte string, as 16 hex digits.
std::string fnv1a64(const std::string& bytes);

}  // namespace kinbench
