// The kinbench command line (docs/design.md, "The CLI"): kinbench_cli, the top layer.
//
// Exit codes: 0 a result was produced (read its "status"), 2 unusable input or usage,
// 1 an internal error. Errors are one line on stderr; stdout stays machine-readable.
#include "cli/cli.h"

#include <glog/logging.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <tuple>

#include "bench/conformance.h"
#include "bench/csv.h"
#include "bench/io.h"
#include "bench/memory.h"
#include "bench/meta.h"
#include "bench/record.h"
#include "bench/runner.h"
#include "bench/solve.h"
#include "bench/submit.h"
#include "bench/suite.h"
#include "bench/worker_pool.h"
#include "problems/registry.h"
#include "problems/reproduction.h"
#include "solvers/registry.h"

#ifndef KINBENCH_SOURCE_DIR
#define KINBENCH_SOURCE_DIR "."
#endif
#ifndef KINBENCH_DATA_DIR
#define KINBENCH_DATA_DIR "/usr/local/share/kinbench"
#endif

namespace kb = kinbench;

extern char** environ;

namespace {

// CliConfig::data_dir for this run of cli_main (set once before any command runs).
std::string g_data_dir;

bool has_suites(const std::string& dir) {
  return !dir.empty() && std::filesystem::is_directory(dir + "/bench/suites");
}

// Where the shipped suites and instances are (cli.h, CliConfig::data_dir): $KINBENCH_DATA_DIR
// (the user's override), the caller's directory when it holds the suites, the source tree
// this binary was built from, the data directory beside an installed program
// (<prefix>/bin/kinbench -> <prefix>/share/kinbench, so an install that was moved still finds
// its own), the install directory it was built for.
std::string data_dir() {
  // check_environment refused a value that is no directory.
  if (const char* env = std::getenv("KINBENCH_DATA_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  if (has_suites(g_data_dir)) return g_data_dir;
  if (has_suites(KINBENCH_SOURCE_DIR)) return KINBENCH_SOURCE_DIR;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const std::string beside = (exe.parent_path().parent_path() / "share/kinbench").string();
    if (has_suites(beside)) return beside;
  }
  return KINBENCH_DATA_DIR;
}

// An error message as one line: a line break in it (a path can hold one) is written as \n.
// Quoted values are excerpts where they are quoted (kb::excerpt); this bounds the line whatever
// a library's message holds, keeping its start (where) and its end (usually what is wrong).
std::string one_line(std::string text) {
  for (size_t i = 0; (i = text.find_first_of("\r\n", i)) != std::string::npos;) {
    text.replace(i, 1, text[i] == '\n' ? "\\n" : "\\r");
  }
  constexpr size_t kHead = 1500, kTail = 500;
  if (text.size() > kHead + kTail + 16) {
    size_t head = kHead, tail = text.size() - kTail;  // cut between UTF-8 sequences
    while (head > 0 && (static_cast<unsigned char>(text[head]) & 0xC0) == 0x80) --head;
    while (tail < text.size() && (static_cast<unsigned char>(text[tail]) & 0xC0) == 0x80) ++tail;
    text = text.substr(0, head) + " \u2026 " + text.substr(tail);
  }
  return text;
}

// Every KINBENCH_* variable the program reads, parsed strictly before any command runs: a value
// that is set but unusable is an error naming the variable and the value, never the default.
// Empty: KINBENCH_DATA_DIR as unset (the search below), the numbers refused.
std::string check_environment() {
  try {
    (void)kb::max_input_bytes();
  } catch (const kb::IoError& e) {
    return e.what();
  }
  if (const char* dir = std::getenv("KINBENCH_DATA_DIR"); dir != nullptr && *dir != '\0') {
    if (!std::filesystem::is_directory(dir)) {
      return "KINBENCH_DATA_DIR='" + kb::excerpt(dir, 4096) + "' is not a directory";
    }
  }
  if (const char* t = std::getenv("KINBENCH_SBATCH_TIMEOUT_S")) {
    const std::string_view text(t);
    double v = 0.0;
    const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
    if (ec != std::errc() || end != text.data() + text.size() || !std::isfinite(v) || !(v > 0)) {
      return "KINBENCH_SBATCH_TIMEOUT_S='" + kb::excerpt(text) +
             "' is not a positive number of seconds";
    }
  }
  return {};
}

// CLI11's PositiveNumber prints its upper bound in full (309 digits): this says what is wrong.
const CLI::Validator kPositive(
    [](std::string& text) -> std::string {
      double v = 0.0;
      const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
      if (ec != std::errc() || end != text.data() + text.size() || !(v > 0.0)) {
        return "must be a positive number, not '" + kb::excerpt(text) + "'";
      }
      return {};
    },
    "POSITIVE", "positive");

// A fault of the user's input: reported as "kinbench: <where>: <what>", exit code 2.
struct UsageError {
  std::string where, what;
};

const kb::ProblemEntry& problem_or_die(const std::string& name) {
  const kb::ProblemEntry* entry = kb::find_problem(name);
  if (entry == nullptr) {
    std::string known;
    for (const auto& p : kb::problem_registry()) known += (known.empty() ? "" : ", ") + p.name;
    throw UsageError{"--problem",
                     "unknown problem '" + kb::excerpt(name) + "' (known: " + known + ")"};
  }
  return *entry;
}

// `overrides` replaces top-level keys of the file's JSON (e.g. circle_fit's "step").
std::unique_ptr<kb::Instance> load_instance(const kb::ProblemEntry& entry, const std::string& path,
                                            const nlohmann::json& overrides = {}) {
  std::string text;
  const std::size_t max_bytes = kb::max_input_bytes();  // checked by check_environment
  try {
    text = kb::read_regular_file(path, max_bytes);
  } catch (const kb::IoError& e) {
    const std::string what = e.what();
    throw UsageError{path, what.substr(std::min(what.size(), path.size() + 2))};
  }
  try {
    // Malformed text, a key twice, nesting deeper than kb::kMaxJsonDepth, the reader's refusal.
    return kb::read_instance(entry, text, overrides);
  } catch (const kb::InputError& e) {
    throw UsageError{path, e.what()};
  }
}

bool is_direct(const kb::ProblemEntry& entry, const std::string& solver) {
  return kb::find_direct_solver(entry, solver) != nullptr;
}

// "circle_fit" or "a, b": the problems that declare the instance option `name`.
std::string problems_with_option(const std::string& name) {
  std::string out;
  for (const auto& p : kb::problem_registry()) {
    for (const auto& o : p.instance_options) {
      if (o.name == name) out += (out.empty() ? "" : ", ") + p.name;
    }
  }
  return out;
}

void check_solver(const kb::ProblemEntry& entry, const std::string& solver) {
  if (is_direct(entry, solver) || kb::find_solver(solver) != nullptr) return;
  std::string known;
  for (const auto& d : entry.direct_solvers) known += d.name + ", ";
  for (const auto& s : kb::solver_registry()) known += s.name + ", ";
  throw UsageError{"--solver", "unknown solver '" + kb::excerpt(solver) + "' for " + entry.name +
                                   " (known: " + known.substr(0, known.size() - 2) + ")"};
}

void check_formulation(const kb::ProblemEntry& entry, const std::string& formulation) {
  for (const auto& f : entry.formulations) {
    if (f.name == formulation) return;
  }
  throw UsageError{"--formulation",
                   "unknown formulation '" + kb::excerpt(formulation) + "' for " + entry.name};
}

// The first of the problem's formulations that the backend can take.
std::string default_formulation(const kb::ProblemEntry& entry, const kb::Instance& instance,
                                const std::string& solver) {
  const auto* backend = kb::find_solver(solver);
  for (const auto& f : entry.formulations) {
    try {
      if (backend->make()->unsupported_reason(instance.formulation(f.name)->traits()).empty()) {
        return f.name;
      }
    } catch (const kb::FormulationUnavailable&) {
      // Not for this instance: the next formulation, or the default's `skipped` with the reason.
    }
  }
  return entry.formulations.front().name;
}

// `kinbench solve`'s answer: the row record of bench/record.h (the results CSV's columns, under
// the same names, in their order; a suite's suite, trial, seed and noise left out), then what a
// CSV row has no room for: the metrics by name, the reference as an object, the solution.
nlohmann::ordered_json outcome_json(const kb::ProblemEntry& entry, const kb::Instance& instance,
                                    const kb::Outcome& o, const kb::SolveOptions& options,
                                    const std::string& init) {
  const kb::RowId id{entry.name,
                     instance.name(),
                     o.formulation,
                     o.solver,
                     kb::canonical_options(options.backend_options),
                     0,
                     "",
                     "",
                     init};
  // One solve, its one sample: repeats 1 and the fastest is it.
  const kb::RowTiming timing{{o.result.solve_time_s},
                             {1, options.time_limit_s, options.max_iterations, options.target_gap}};
  nlohmann::ordered_json j = kb::row_record("", id, timing, o);
  for (const char* key : {"suite", "trial", "seed", "noise"}) j.erase(key);
  nlohmann::ordered_json metrics = nlohmann::ordered_json::object();
  for (const auto& [k, v] : o.metrics) {
    metrics[k] = std::isfinite(v) ? nlohmann::ordered_json(v) : nullptr;
  }
  j["metrics"] = metrics;
  j["reference"] = o.reference ? nlohmann::ordered_json(o.reference->to_json()) : nullptr;
  j["solution"] = o.solution;
  return j;
}

int cmd_list(const std::string& problem_filter) {
  if (!problem_filter.empty()) problem_or_die(problem_filter);
  std::ostringstream out;
  for (const auto& p : kb::problem_registry()) {
    if (!problem_filter.empty() && p.name != problem_filter) continue;
    out << p.name << ": " << p.description << "\n";
    for (const auto& d : p.direct_solvers) {
      out << "  " << p.name << "  " << kb::kClosedForm << "  " << d.name << "  " << d.description
          << "\n";
    }
    for (const auto& s : kb::solver_registry()) {
      const auto backend = s.make();
      for (const auto& f : p.formulations) {
        // Before any instance only the structure is known; a backend may still skip a large
        // instance (its reason is then in the result).
        kb::FormulationTraits traits;
        traits.has_equalities = f.has_equalities;
        const auto why = backend->unsupported_reason(traits);
        out << "  " << p.name << "  " << f.name << "  " << s.name << "  "
            << (why.empty() ? s.description : "skipped: " + why) << "\n";
      }
    }
  }
  kb::write_stdout(out.str());
  return 0;
}

// `kinbench check-backend NAME`: the conformance table (bench/conformance.h), printed one
// check at a time, the checks run in a child process; exit 1 when a check failed.
int cmd_check_backend(const std::string& solver, const std::string& problem, double time_limit) {
  if (kb::find_solver(solver) == nullptr) {
    std::string known;
    for (const auto& s : kb::solver_registry()) known += (known.empty() ? "" : ", ") + s.name;
    throw UsageError{"check-backend",
                     "no backend named '" + kb::excerpt(solver) + "' (known: " + known + ")"};
  }
  if (!problem.empty()) problem_or_die(problem);
  kb::ConformanceOptions options;
  options.problem = problem;
  options.time_limit_s = time_limit;
  std::ostringstream header;
  kb::print_check_header(header);
  kb::write_stdout(header.str());
  options.on_check = [](const kb::ConformanceCheck& c) {
    std::ostringstream line;
    kb::print_check(c, line);
    kb::write_stdout(line.str());
  };
  // In a child process, isolated as run's one worker is (its default memory limit, clamped
  // to an inherited one): a backend that crashes, hangs or runs out of memory is a failed
  // check in the table.
  kb::WorkerMemory memory;
  try {
    memory = kb::plan_worker_memory(kb::default_memory_limit_bytes(1), true);
  } catch (const kb::SuiteError& e) {
    throw kb::InputError(e.what());
  }
  const auto checks = kb::check_backend_isolated(solver, options, kb::kCheckGraceS,
                                                 {memory.allowance_bytes, memory.text});
  std::ostringstream summary;
  kb::print_check_summary(checks, solver, summary);
  kb::write_stdout(summary.str());
  return kb::all_passed(checks) ? 0 : 1;
}

// A --memory-limit in GiB as bytes per worker; < 0 (not given): kinbench's default for
// `workers` workers (kb::default_memory_limit_bytes).
double memory_limit_bytes(double gib, int workers) {
  return gib < 0.0 ? kb::default_memory_limit_bytes(workers) : gib * 1073741824.0;
}

struct SolveArgs {
  std::string problem, input, solver, formulation;
  // The problems' instance options (ProblemEntry::instance_options, e.g. circle_fit's step),
  // by name: none given, the instance's own value.
  std::map<std::string, std::optional<double>> instance_options;
  std::string init;  // initial-guess kind for iterative solvers (Instance::initial_guess)
  std::vector<std::string> options;  // --option key=value, the backend's native options
  // One solve (repeats 0) under kinbench solve's time limit (core/settings.h).
  kb::RowSettings settings{0, kb::kSolveTimeLimit, kb::kDefaultMaxIterations,
                           kb::kDefaultTargetGap};
  double memory_limit_gb = -1.0;  // < 0: default_memory_limit_bytes(1), as run's one worker
};

// The --option key=value arguments as the solver's checked, canonical native options.
kb::BackendOptions backend_options_of(const kb::ProblemEntry& entry, const std::string& solver,
                                      const std::vector<std::string>& given) {
  kb::BackendOptions options;
  for (const auto& text : given) {
    const auto eq = text.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw UsageError{"--option", "'" + kb::excerpt(text) + "' is not key=value"};
    }
    if (!options.emplace(text.substr(0, eq), text.substr(eq + 1)).second) {
      throw UsageError{"--option", "'" + kb::excerpt(text.substr(0, eq)) + "' is given twice"};
    }
  }
  if (auto why = kb::check_solver_options(entry, solver, &options); !why.empty()) {
    throw UsageError{"--option", why};
  }
  return options;
}

kb::SolveOptions options_of(const SolveArgs& a) { return kb::options_for(a.settings); }

// Seconds a solve may run past its time limit before the watchdog stops it: kinbench run's
// (RunOptions::grace_s).
constexpr double kSolveGraceS = 5.0;

// `solve` on `instance` in a forked worker under the watchdog, the machinery of `kinbench run`
// (bench/worker_pool.h): a solve (or its reference) that outruns the time limit plus grace is
// killed and printed as status `timeout`, a worker that dies as `crash`, in the same JSON.
// Returns the JSON text; an exception the solve raised is raised again here (InputError: the
// input, exit 2; anything else: exit 1).
std::string isolated_solve(const kb::ProblemEntry& entry,
                           const std::shared_ptr<const kb::Instance>& instance,
                           const std::string& solver, const std::string& formulation,
                           const kb::SolveOptions& options, const std::string& init,
                           const kb::WorkerMemory& memory) {
  std::vector<kb::Job> jobs(1);
  kb::Job& job = jobs.front();
  job.problem = &entry;
  job.solver = job.backend = solver;
  job.formulation = formulation.empty() ? std::string(kb::kClosedForm) : formulation;
  job.backend_options = options.backend_options;
  // One solve: the watchdog's budget is its time limit (plus grace).
  job.settings = {0, options.time_limit_s, options.max_iterations, options.target_gap};
  job.instances = {instance};
  job.rows.resize(1);
  // The worker's answer: 'O' and the JSON, or 'I' / 'X' and an exception's message.
  const auto json = [&](const kb::Outcome& o) {
    return "O" + outcome_json(entry, *instance, o, options, init).dump(2) + "\n";
  };
  kb::WorkerSettings settings;
  settings.suite_name = "solve";
  // The worker's memory limit as run's (--memory-limit, clamped to an inherited ulimit).
  settings.memory_limit_bytes = memory.allowance_bytes;
  settings.memory_limit_text = memory.text;
  settings.grace_s = kSolveGraceS;
  settings.jobs_per_worker = 1;
  settings.execute = [&](const kb::Job&, const std::function<void(const std::string&)>& emit) {
    try {
      // A solve that ran out of memory (an inherited ulimit) is `error` "out of memory",
      // whatever its solver then claimed (bench/memory.h), as in a worker of `run`.
      kb::begin_allocation_step();
      kb::Outcome o = solve(*instance, solver, formulation, options);
      kb::mark_out_of_memory(o, kb::failed_allocations_in_step());
      emit(json(o));
    } catch (const kb::InputError& e) {
      emit(std::string("I") + e.what());
    } catch (const std::exception& e) {
      emit(std::string("X") + e.what());
    }
  };
  settings.failure_text = [&](const kb::Job& j, size_t, kb::Status status,
                              const std::string& reason) {
    kb::Outcome o;
    o.solver = j.solver;
    o.formulation = j.formulation;
    o.result.status = status;
    o.result.reason = reason;
    o.result.setup_time_s = o.result.solve_time_s = NAN;
    if (instance->known_reference() != nullptr) {  // computed before the solve ran out
      o.reference = std::shared_ptr<const kb::Reference>(instance, instance->known_reference());
    }
    return json(o);
  };
  std::string answer;
  kb::WorkerEvents events;
  events.row = [&](const kb::Job&, size_t, const std::string& text) { answer = text; };
  events.reference = [](const kb::Job&, const kb::Instance&) {};
  events.stop = [] { return false; };
  events.tick = [] {};
  kb::run_workers(jobs, {0}, settings, events);
  if (answer.empty()) throw std::runtime_error("the solve's worker ended without an answer");
  const std::string text = answer.substr(1);
  if (answer[0] == 'I') throw kb::InputError(text);
  if (answer[0] != 'O') throw std::runtime_error(text);
  return text;
}

int cmd_solve(const SolveArgs& a) {
  const auto& entry = problem_or_die(a.problem);
  const std::string solver = a.solver.empty() ? entry.direct_solvers.front().name : a.solver;
  check_solver(entry, solver);
  if (!a.formulation.empty()) {
    if (is_direct(entry, solver)) {
      throw UsageError{"--formulation",
                       "'" + solver + "' is a closed-form solver and takes no formulation"};
    }
    check_formulation(entry, a.formulation);
  }
  const kb::BackendOptions backend_options = backend_options_of(entry, solver, a.options);
  if (auto why = kb::check_solver_limits(solver, backend_options, options_of(a)); !why.empty()) {
    throw UsageError{"--option", why};
  }
  nlohmann::json overrides = nlohmann::json::object();
  for (const auto& given : a.instance_options) {
    // Not a structured binding: clang before 16 cannot capture one in the lambda below.
    const std::string& name = given.first;
    const std::optional<double>& value = given.second;
    if (!value) continue;  // given: 0 is a value like any other (and rejected), not "not given"
    const std::string option = "--" + name;
    if (std::none_of(entry.instance_options.begin(), entry.instance_options.end(),
                     [&](const kb::InstanceOption& o) { return o.name == name; })) {
      throw UsageError{option, "applies to " + problems_with_option(name) + " only"};
    }
    if (!(*value > 0.0)) throw UsageError{option, "must be positive"};
    overrides[name] = *value;
  }
  const std::shared_ptr<const kb::Instance> instance = load_instance(entry, a.input, overrides);
  std::string formulation = a.formulation;
  if (formulation.empty() && !is_direct(entry, solver)) {
    formulation = default_formulation(entry, *instance, solver);
  }
  kb::SolveOptions options = options_of(a);
  options.backend_options = backend_options;
  if (!a.init.empty()) {
    const kb::NamedItem* direct = kb::find_direct_solver(entry, solver);
    if (direct != nullptr && !direct->uses_initial_guess()) {
      throw UsageError{"--init", "'" + solver + "' needs no initial guess"};
    }
    try {
      options.initial_guess = instance->initial_guess(
          direct != nullptr ? direct->guess_formulation : formulation, a.init);
    } catch (const kb::InputError& e) {
      throw UsageError{"--init", e.what()};
    }
  }
  // A limit that cannot be granted (an inherited ulimit leaves less) is the command's error.
  kb::WorkerMemory memory;
  try {
    memory =
        kb::plan_worker_memory(memory_limit_bytes(a.memory_limit_gb, 1), a.memory_limit_gb < 0.0);
  } catch (const kb::SuiteError& e) {
    throw kb::InputError(e.what());
  }
  // The row's init column: the kind given, else the formulation's default start ("none" for
  // a direct solver that takes no guess).
  const kb::NamedItem* direct = kb::find_direct_solver(entry, solver);
  const std::string init = !a.init.empty()                                      ? a.init
                           : direct != nullptr && !direct->uses_initial_guess() ? "none"
                                                                                : "default";
  kb::write_stdout(isolated_solve(entry, instance, solver, formulation, options, init, memory));
  return 0;
}

struct RunArgs {
  std::string suite, out = "results", shard;  // no --shard: one whole run, results.csv
  bool sharded = false;                       // --shard was given
  bool resume = false, no_progress = false, no_trace = false;
  bool pin = false;  // --pin: one CPU per worker
  int jobs = 1;
  double memory_limit_gb = -1.0;  // < 0: default_memory_limit_bytes
  // Ad hoc: a one-group suite from the command line (one --problem, --input files, --solver
  // names or globs). With --suite: --problem, --solver and --instance select of the suite
  // (globs; kb::SuiteFilters).
  std::vector<std::string> problems, inputs, solvers, instances;
  // The settings of the rows: an ad hoc suite's, or (given) overrides of a --suite's values
  // and its groups' (kb::SuiteOverrides). Defaults: core/settings.h.
  kb::RowSettingsLayer settings;
  std::int64_t max_jobs = kb::kDefaultMaxJobs;
};

std::pair<int, int> parse_shard(const std::string& text) {
  // from_chars, not sscanf: a number beyond int is an error, not a wrapped value.
  int k = 0, n = 0;
  const char* end = text.data() + text.size();
  const auto a = std::from_chars(text.data(), end, k);
  bool ok = a.ec == std::errc() && a.ptr < end && *a.ptr == '/';
  if (ok) {
    const auto b = std::from_chars(a.ptr + 1, end, n);
    ok = b.ec == std::errc() && b.ptr == end;
  }
  if (!ok || n < 1 || k < 1 || k > n || n > 1000000) {
    throw UsageError{"--shard",
                     "'" + kb::excerpt(text) + "' is not K/N with 1 <= K <= N <= 1000000"};
  }
  return {k, n};
}

int cmd_run(const RunArgs& a, const std::string& command_line) {
  kb::hold_interrupts();
  kb::Suite suite;
  try {
    if (!a.suite.empty()) {
      if (!a.inputs.empty()) {
        throw UsageError{"--input",
                         "applies to an ad hoc run (--problem with --input files), "
                         "not to --suite (the suite names its instances; --instance "
                         "selects among them)"};
      }
      suite = kb::read_suite(a.suite, data_dir() + "/bench/suites", a.settings);
      kb::apply_filters(&suite, {a.problems, a.solvers, a.instances});
    } else {
      if (a.problems.empty() || a.inputs.empty()) {
        throw UsageError{"run", "needs --suite, or --problem with --input files"};
      }
      if (a.problems.size() > 1) {
        throw UsageError{"--problem", "an ad hoc run is of one problem (--suite runs several)"};
      }
      if (!a.instances.empty()) {
        throw UsageError{"--instance",
                         "selects among a --suite's instances; an ad hoc run "
                         "runs every --input file"};
      }
      const std::string& problem = a.problems.front();
      problem_or_die(problem);
      for (const auto* list : {&a.inputs, &a.solvers}) {
        for (size_t i = 0; i < list->size(); ++i) {
          if (std::find(list->begin(), list->begin() + i, (*list)[i]) != list->begin() + i) {
            throw UsageError{list == &a.inputs ? "--input" : "--solver",
                             "'" + kb::excerpt((*list)[i], 4096) + "' is given twice"};
          }
        }
      }
      nlohmann::json group = {{"problem", problem}};
      std::vector<std::string> files;
      for (const auto& f : a.inputs) files.push_back(std::filesystem::absolute(f).string());
      group["files"] = files;
      if (!a.solvers.empty()) group["solvers"] = a.solvers;
      nlohmann::json doc = {{"name", "adhoc"}, {"group", nlohmann::json::array({group})}};
      doc.update(kb::settings_json(a.settings));
      suite = kb::suite_from_json(doc, "the command line", ".");
      // (replace: a path need not be UTF-8, and the hash only has to tell runs apart)
      suite.hash = "fnv1a64:" +
                   kb::fnv1a64(doc.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
    }
  } catch (const kb::SuiteError& e) {
    std::cerr << "kinbench: " << one_line(e.what()) << "\n";
    return 2;
  }
  suite.max_jobs = a.max_jobs;
  kb::RunOptions options;
  options.out_dir = a.out;
  options.resume = a.resume;
  if (a.sharded) {  // given: '' is no shard, not "no --shard"
    std::tie(options.shard, options.shards) = parse_shard(a.shard);
    options.sharded = true;
  }
  options.jobs = a.jobs;
  options.pin = a.pin;
  options.memory_limit_bytes = memory_limit_bytes(a.memory_limit_gb, a.jobs);
  options.memory_limit_default = a.memory_limit_gb < 0.0;
  options.command_line = command_line;
  options.progress = !a.no_progress;
  options.trace = !a.no_trace;
  kb::RunSummary s;
  try {
    s = kb::run_suite(suite, options);
  } catch (const kb::SuiteError& e) {
    std::cerr << "kinbench: " << one_line(e.what()) << "\n";
    return 2;
  } catch (const kb::IoError& e) {
    const auto csv = std::filesystem::path(options.out_dir) / kb::results_name(options);
    std::error_code ec;
    std::cerr << "kinbench: " << one_line(e.what())
              << (std::filesystem::exists(csv, ec)
                      ? "; the run stopped: the CSV holds every whole row written before, and "
                        "--resume continues it once it can be written\n"
                      : "; the run stopped before its first row: no results CSV was written\n");
    return 1;
  } catch (const kb::WorkerError& e) {
    std::cerr << "kinbench: " << one_line(e.what())
              << "; the run stopped (meta.json \"failed\"): the CSV holds every row written "
                 "before\n";
    return 1;
  }
  if (!s.started) {
    std::cerr << "kinbench: interrupted before the run started (while the suite was expanded "
                 "and checked): no job ran, and nothing was written\n";
    return 130;
  }
  char wall[32];
  std::snprintf(wall, sizeof wall, "%.1f", s.wall_s);
  std::cerr << "kinbench: " << (s.interrupted ? "interrupted; " : "") << "wrote " << s.rows_written
            << " rows to " << s.csv_path << " (" << s.jobs_total << " jobs, " << s.jobs_resumed
            << " already present) in " << wall << " s; metadata in " << s.meta_path << "\n";
  if (s.interrupted) {
    std::cerr << "kinbench: the CSV holds every finished row; --resume runs the rest\n";
    return 130;
  }
  return 0;
}

// An --out file that cannot be written is unusable input (exit 2), found before any work: its
// directory must exist and take a new file, and it must not be a directory. A write that fails
// after that (a full disk) is exit 1.
void check_output_file(const std::string& out) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(out, ec)) throw UsageError{"--out", out + ": is a directory"};
  const fs::path parent =
      fs::path(out).parent_path().empty() ? fs::path(".") : fs::path(out).parent_path();
  if (!fs::is_directory(parent, ec)) {
    throw UsageError{"--out",
                     out + ": cannot be written: " + parent.string() + " is not a directory"};
  }
  try {
    kb::check_writable_directory(parent.string());
  } catch (const kb::IoError& e) {
    throw UsageError{"--out", out + ": cannot be written: " + e.what()};
  }
}

int cmd_merge(const std::vector<std::string>& inputs, const std::string& out,
              bool require_complete) {
  if (!out.empty()) check_output_file(out);
  int duplicates = 0;
  std::string text;
  try {
    if (require_complete) kb::require_complete_shards(inputs);
    text = kb::merge_csv(inputs, &duplicates);
  } catch (const kb::SuiteError& e) {
    std::cerr << "kinbench: " << one_line(e.what()) << "\n";
    return 2;
  }
  // The traces beside the inputs (traces[.shard-K-of-N].csv) go beside --out: every input's,
  // or none (a merged traces file that lacks some inputs' rows would look whole).
  std::vector<std::string> traces;
  for (const auto& input : inputs) {
    const std::string path = kb::traces_path_of(input);
    std::error_code ec;
    if (std::filesystem::exists(path, ec)) traces.push_back(path);
  }
  std::string traces_text, traces_note;
  if (!traces.empty() && out.empty()) {
    traces_note = "; traces not merged (they go beside --out)";
  } else if (!traces.empty() && traces.size() < inputs.size()) {
    traces_note = "; traces not merged: " + std::to_string(inputs.size() - traces.size()) +
                  " of the inputs have none beside them";
  } else if (!traces.empty()) {
    try {
      traces_text = kb::merge_traces(traces);
    } catch (const kb::SuiteError& e) {
      std::cerr << "kinbench: " << one_line(e.what()) << "\n";
      return 2;
    }
  }
  if (out.empty()) {
    kb::write_stdout(text);
  } else {
    if (!traces_text.empty()) {
      kb::write_file_atomic(kb::traces_path_of(out), traces_text);
      traces_note = "; traces in " + kb::traces_path_of(out);
    }
    kb::write_file_atomic(out, text);
  }
  std::cerr << "kinbench: merged " << inputs.size() << " files; " << duplicates
            << " duplicate rows dropped" << traces_note << "\n";
  return 0;
}

// Every figure the papers print beside kinbench's value (problems/reproduction.h), as CSV.
int cmd_reproduce(const std::string& out) {
  if (!out.empty()) check_output_file(out);
  const auto figures = kb::all_figures(data_dir() + "/problems");
  std::string text = "problem,source,figure,printed,kinbench,difference,tolerance,verdict,note\n";
  // Shortest text that reads back as the same double; empty for NaN and ±inf.
  auto num = [](double v) { return std::isfinite(v) ? kb::shortest_text(v) : std::string(); };
  for (const auto& f : figures) {
    const std::vector<std::string> fields = {f.problem,        f.source,        f.figure,
                                             f.printed,        num(f.computed), num(f.difference),
                                             num(f.tolerance), f.verdict(),     f.note};
    text += kb::csv_line(fields) + "\n";
  }
  if (out.empty()) {
    kb::write_stdout(text);
  } else {
    kb::write_file_atomic(out, text);
  }
  return 0;
}

struct SubmitArgs {
  std::string suite, out, time = "01:00:00", partition;
  int shards = 0, jobs = 1;
  std::vector<std::string> sbatch_args;
  bool dry_run = false;
  kb::RowSettingsLayer settings;  // run's overrides, passed to every task
};

// A suite as a SLURM array (bench/submit.h): checks the suite here, so that a typo fails now
// and not in every task.
int cmd_submit(const SubmitArgs& a) {
  kb::Suite suite;
  try {
    // With the overrides, as every task reads it: a solver table they would put out of bounds
    // is refused now.
    suite = kb::read_suite(a.suite, data_dir() + "/bench/suites", a.settings);
  } catch (const kb::SuiteError& e) {
    std::cerr << "kinbench: " << one_line(e.what()) << "\n";
    return 2;
  }
  namespace fs = std::filesystem;
  kb::SubmitSpec spec;
  std::error_code ec;
  spec.kinbench = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec) throw std::runtime_error("cannot read /proc/self/exe: " + ec.message());
  // A shipped suite's name stays a name (this binary resolves it the same way in every task);
  // a file becomes an absolute path, since tasks start wherever sbatch puts them.
  spec.suite = a.suite.find('/') == std::string::npos && fs::path(a.suite).extension().empty()
                   ? a.suite
                   : fs::absolute(a.suite).lexically_normal().string();
  spec.out_dir = fs::absolute(a.out).lexically_normal().string();
  while (spec.out_dir.size() > 1 && spec.out_dir.back() == '/') spec.out_dir.pop_back();
  spec.shards = a.shards;
  spec.jobs = a.jobs;
  spec.time = a.time;
  spec.partition = a.partition;
  spec.sbatch_args = a.sbatch_args;
  spec.settings = a.settings;
  try {
    kb::check_submit_spec(spec);
  } catch (const std::invalid_argument& e) {
    std::cerr << "kinbench: submit: " << one_line(e.what()) << "\n";
    return 2;
  }
  const std::string then = "sbatch --parsable " + spec.out_dir +
                           "/submit.sbatch, then sbatch --parsable --dependency=afterok:<array "
                           "job> --kill-on-invalid-dep=yes " +
                           spec.out_dir + "/merge.sbatch";
  if (a.dry_run) {
    kb::write_stdout("==> " + spec.out_dir + "/submit.sbatch <==\n" + kb::shards_script(spec) +
                     "\n==> " + spec.out_dir + "/merge.sbatch <==\n" + kb::merge_script(spec) +
                     "\n==> submitted with <==\n" + then + "\n");
    return 0;
  }
  // How long sbatch may take to answer (default 120 s; a test sets less; check_environment
  // refused a value that is not a positive number).
  double timeout_s = 120.0;
  if (const char* t = std::getenv("KINBENCH_SBATCH_TIMEOUT_S")) timeout_s = std::strtod(t, nullptr);
  // The output directory: one that cannot be made or written is unusable input, like run's.
  {
    fs::create_directories(spec.out_dir, ec);
    if (ec || !fs::is_directory(spec.out_dir)) {
      throw UsageError{"--out", spec.out_dir + ": cannot create the output directory" +
                                    (ec ? ": " + ec.message() : std::string())};
    }
    try {
      kb::check_writable_directory(spec.out_dir);
    } catch (const kb::IoError& e) {
      throw UsageError{"--out", spec.out_dir + ": cannot be written: " + e.what()};
    }
  }
  kb::SubmittedJobs jobs;
  try {
    jobs = kb::submit_to_slurm(spec, timeout_s);
  } catch (const kb::SubmitError& e) {
    std::cerr << "kinbench: submit: " << one_line(e.what()) << "\n";
    return 2;
  }
  kb::write_stdout("array " + jobs.array_job + "\nmerge " + jobs.merge_job + "\n");
  std::cerr << "kinbench: submitted suite '" << suite.name << "' as array job " << jobs.array_job
            << " (" << spec.shards << " tasks, one shard each) and merge job " << jobs.merge_job
            << " (after every task succeeded: " << spec.out_dir
            << "/merged.csv); logs and scripts in " << spec.out_dir
            << "; an interrupted task: docs/cluster.md, \"Resubmitting\"\n";
  return 0;
}

struct GenerateArgs {
  std::string problem;
  std::vector<std::string> settings;  // key=value
};

int cmd_generate(const GenerateArgs& a) {
  const auto& entry = problem_or_die(a.problem);
  nlohmann::json params = nlohmann::json::object();
  for (const auto& kv : a.settings) {
    const auto eq = kv.find('=');
    // The keys and their ranges are checked by generate_instance (the problem's table).
    if (eq == std::string::npos) {
      throw UsageError{"--set", "'" + kb::excerpt(kv) + "' is not key=value"};
    }
    const std::string key = kv.substr(0, eq);
    const std::string value = kv.substr(eq + 1);
    if (params.contains(key)) {
      throw UsageError{"--set", "'" + kb::excerpt(key) + "' is given twice"};
    }
    double number = 0.0;
    const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), number);
    if (ec != std::errc() || end != value.data() + value.size() || !std::isfinite(number)) {
      throw UsageError{"--set", "'" + kb::excerpt(kv) + "': the value is not a finite number"};
    }
    // An integer beyond 2^53 would silently round (seed=9007199254740993 is 2^53).
    std::int64_t whole = 0;
    const auto w = std::from_chars(value.data(), value.data() + value.size(), whole);
    if (w.ec == std::errc() && w.ptr == value.data() + value.size() &&
        (!(number < 0x1p63) || static_cast<std::int64_t>(number) != whole)) {
      throw UsageError{"--set", "'" + kb::excerpt(kv) +
                                    "': the value is not exactly a double (integers beyond "
                                    "2^53 are not)"};
    }
    params[key] = number;
  }
  try {
    // With its reference, which the reader checks when the file is read back.
    nlohmann::json doc = kb::generate_instance(entry, params);
    const auto instance = entry.from_json(doc);
    nlohmann::json reference = instance->reference().to_json();
    reference.erase("time_s");
    doc["reference"] = reference;
    kb::write_stdout(doc.dump(2) + "\n");
  } catch (const kb::InputError& e) {
    throw UsageError{"--set", e.what()};
  }
  return 0;
}

// analysis/compare.py: beside an installed program (<prefix>/bin/kinbench ->
// <prefix>/share/kinbench/analysis, so an install that was moved still finds its own), else in
// the source tree this binary was built from.
std::string compare_script() {
  std::vector<std::filesystem::path> candidates;
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    candidates.push_back(exe.parent_path().parent_path() / "share/kinbench/analysis/compare.py");
  }
  candidates.push_back(std::filesystem::path(KINBENCH_SOURCE_DIR) / "analysis/compare.py");
  std::string looked;
  for (const auto& c : candidates) {
    if (std::filesystem::is_regular_file(c, ec)) return c.string();
    looked += (looked.empty() ? "" : ", ") + c.string();
  }
  throw UsageError{"compare", "no compare.py (looked for " + looked + ")"};
}

// Debian's python3 (where scripts/install-deps puts pandas and scipy), else python3 on PATH.
std::string python3() {
  if (access("/usr/bin/python3", X_OK) == 0) return "/usr/bin/python3";
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/python3";
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  throw UsageError{"compare", "no python3 (neither /usr/bin/python3 nor one on PATH)"};
}

// `kinbench compare OLD NEW [options]`: compare.py with the same arguments; its exit code
// (0 no regression, 1 a regression, 2 unusable input), 128 + the signal that ended it.
int cmd_compare(const std::vector<std::string>& arguments) {
  const std::string script = compare_script();
  std::vector<std::string> argv = {python3(), script};
  argv.insert(argv.end(), arguments.begin(), arguments.end());
  std::vector<char*> args;
  for (auto& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  std::cout << std::flush;
  // The script gets the default disposition of the signals kinbench ignores (an ignored
  // signal survives exec): it behaves as when run by itself.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t defaults;
  sigemptyset(&defaults);
  for (int sig : kb::kWriteFailureSignals) sigaddset(&defaults, sig);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, args[0], nullptr, &attr, args.data(), environ);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) {
    throw UsageError{"compare", "cannot start " + argv[0] + ": " + std::strerror(rc)};
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      throw std::runtime_error(std::string("waitpid: ") + std::strerror(errno));
    }
  }
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return WEXITSTATUS(status);
}

void require_finite(const char* option, double value) {
  if (!std::isfinite(value)) throw UsageError{option, "must be a finite number"};
}

// The subcommands, their arguments, and what CLI11 parsed into them.
struct Commands {
  CLI::App app{"kinbench: optimization benchmarks for kinematics estimation"};
  std::string list_problem{};
  CLI::App* list = nullptr;
  SolveArgs solve{};
  CLI::App* solve_cmd = nullptr;
  RunArgs run{};
  CLI::App* run_cmd = nullptr;
  std::vector<std::string> merge_inputs{};
  std::string merge_out{};
  bool merge_require_complete = false;
  CLI::App* merge_cmd = nullptr;
  SubmitArgs submit_args{};
  CLI::App* submit_cmd = nullptr;
  std::string reproduce_out{};
  CLI::App* reproduce_cmd = nullptr;
  GenerateArgs gen{};
  CLI::App* gen_cmd = nullptr;
  std::string check_solver{}, check_problem{};
  double check_time_limit = kb::kCheckBackendTimeLimit;
  CLI::App* check_cmd = nullptr;
  CLI::App* compare_cmd = nullptr;
};

void define_check_backend(Commands& c) {
  auto* cmd = c.check_cmd = c.app.add_subcommand(
      "check-backend",
      "the conformance checks of a backend (docs/adding-a-backend.md): a table; exit 1 when "
      "one fails");
  cmd->add_option("solver", c.check_solver, "backend name (kinbench list)")->required();
  cmd->add_option("--problem", c.check_problem, "only this problem's checks (and the models')");
  cmd->add_option("--time-limit", c.check_time_limit, "time limit per solve, seconds")
      ->capture_default_str()
      ->check(kPositive);
}

void define_list(Commands& c) {
  auto& list_problem = c.list_problem;
  auto* list = c.list =
      c.app.add_subcommand("list", "every (problem, formulation, solver) with a description");
  list->add_option("--problem", list_problem, "only this problem");
}

void define_solve(Commands& c) {
  auto& solve = c.solve;
  auto* solve_cmd = c.solve_cmd =
      c.app.add_subcommand("solve", "solve one instance; prints one JSON object");
  solve_cmd->add_option("--problem", solve.problem, "problem id (kinbench list)")->required();
  solve_cmd->add_option("--input", solve.input, "instance JSON file")->required();
  solve_cmd->add_option("--solver", solve.solver, "solver name (default: the paper's method)");
  solve_cmd->add_option("--formulation", solve.formulation,
                        "formulation for iterative backends (default: the first they take)");
  solve_cmd->add_option("--max-iterations", solve.settings.max_iterations, "iteration cap")
      ->capture_default_str()
      ->check(kPositive);
  solve_cmd
      ->add_option("--time-limit", solve.settings.time_limit_s, "time limit per solve, seconds")
      ->capture_default_str()
      ->check(kPositive);
  solve_cmd
      ->add_option("--memory-limit", solve.memory_limit_gb,
                   "address space the solve's worker may add to what it starts with, GiB; a "
                   "solve beyond it fails to allocate (an error row); 0: none (default: 80 % "
                   "of the physical memory)")
      ->check(CLI::Range(0.0, 1e6));
  solve_cmd->add_option("--init", solve.init,
                        "initial guess of iterative solvers: default, or the problem's kinds "
                        "(docs/instances.md)");
  solve_cmd
      ->add_option("--target-gap", solve.settings.target_gap,
                   "verdict target: ok when (objective - reference) / max(reference, "
                   "floor) is at most this (docs/design.md, Verdicts)")
      ->capture_default_str()
      ->check(kPositive);
  solve_cmd->add_option("--option", solve.options,
                        "key=value: a native option of the backend (repeatable; "
                        "docs/backend-options.md)");
  // Each problem's instance options (one --<name> however many problems declare it).
  for (const auto& p : kb::problem_registry()) {
    for (const auto& o : p.instance_options) {
      if (solve.instance_options.count(o.name)) continue;
      solve_cmd->add_option("--" + o.name, solve.instance_options[o.name],
                            problems_with_option(o.name) + ": " + o.meaning);
    }
  }
}

// --repeats, --time-limit, --max-iterations, --target-gap: each one given overrides a suite's
// value and its groups' (run, submit), or sets an ad hoc run's.
void add_settings_options(CLI::App* cmd, kb::RowSettingsLayer& settings) {
  // The defaults a suite that sets none runs with (core/settings.h), in the help.
  const kb::RowSettings d;
  const auto by_default = [](const std::string& what, const std::string& value) {
    return what + " (default: the suite's; one that sets none, and ad hoc, " + value + ")";
  };
  cmd->add_option("--repeats", settings.repeats,
                  by_default("timed solves after one warm-up", std::to_string(d.repeats)))
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--time-limit", settings.time_limit_s,
                  by_default("time limit per solve, seconds", kb::shortest_text(d.time_limit_s)))
      ->check(CLI::Range(1e-3, 86400.0));
  cmd->add_option("--max-iterations", settings.max_iterations,
                  by_default("iteration cap", std::to_string(d.max_iterations)))
      ->check(CLI::Range(1, 10000000));
  cmd->add_option(
         "--target-gap", settings.target_gap,
         by_default("verdict target (docs/design.md, Verdicts)", kb::shortest_text(d.target_gap)))
      ->check(CLI::Range(1e-15, 1e3));
}

void define_run(Commands& c) {
  auto& run = c.run;
  auto* run_cmd = c.run_cmd = c.app.add_subcommand(
      "run",
      "run a suite (or ad hoc instance files) in isolated workers; writes results.csv "
      "and meta.json into --out");
  run_cmd->add_option("--suite", run.suite,
                      "suite file (.toml/.json) or the name of a shipped one (paper, default, "
                      "stress)");
  run_cmd->add_option("--out", run.out, "output directory (default: results)");
  run_cmd->add_flag("--resume", run.resume, "continue an existing results CSV: run missing rows");
  run_cmd->add_option("--shard", run.shard, "K/N: run the K-th of N deterministic parts");
  run_cmd->add_option("--jobs", run.jobs, "concurrent worker processes (default 1)")
      ->check(kPositive);
  run_cmd->add_flag("--pin", run.pin,
                    "pin each worker to one CPU of those kinbench may run on (worker i on the "
                    "i-th); at most that many --jobs");
  run_cmd
      ->add_option("--memory-limit", run.memory_limit_gb,
                   "address space each worker may add to what it starts with, GiB; a solve "
                   "beyond it fails to allocate (an error or crash row); 0: none (default: 80 % "
                   "of the physical memory, shared among --jobs)")
      ->check(CLI::Range(0.0, 1e6));
  run_cmd->add_flag("--no-progress", run.no_progress, "no progress on stderr");
  run_cmd->add_flag("--no-trace", run.no_trace,
                    "no traced replay of each row, no traces.csv (docs/benchmarking.md, "
                    "\"Traces\")");
  run_cmd
      ->add_option("--max-jobs", run.max_jobs,
                   "refuse a suite of more jobs or instances than this (default 200000)")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{1} << 40));
  run_cmd->add_option("--problem", run.problems,
                      "ad hoc: the problem id; with --suite: only the groups of these problems "
                      "(globs)");
  run_cmd->add_option("--input", run.inputs, "ad hoc: instance JSON files");
  run_cmd->add_option("--solver", run.solvers,
                      "ad hoc: solvers or globs (default: all); with --suite: only these solver "
                      "labels (globs)");
  run_cmd->add_option("--instance", run.instances,
                      "with --suite: only the rows of these instance names (globs)");
  // The rows' settings: with --suite, each one given replaces the suite's and its groups'.
  add_settings_options(run_cmd, run.settings);
}

void define_merge(Commands& c) {
  auto& merge_inputs = c.merge_inputs;
  auto& merge_out = c.merge_out;
  auto& merge_require_complete = c.merge_require_complete;
  auto* merge_cmd = c.merge_cmd = c.app.add_subcommand(
      "merge", "merge results CSVs (e.g. shards): same header, duplicate rows dropped");
  merge_cmd->add_option("csv", merge_inputs, "CSV files")->required();
  merge_cmd->add_option("--out", merge_out, "write here instead of stdout");
  merge_cmd->add_flag("--require-complete", merge_require_complete,
                      "refuse unless every CSV's meta file says complete and the shards 1..N "
                      "of one suite and build are all there, once each");
}

void define_submit(Commands& c) {
  auto& submit_args = c.submit_args;
  auto* submit_cmd = c.submit_cmd = c.app.add_subcommand(
      "submit",
      "submit a suite to SLURM: an array job of --shards tasks (one shard each, resumed after "
      "a requeue) and a merge after all of them (docs/cluster.md)");
  submit_cmd->add_option("--suite", submit_args.suite, "suite file or shipped suite name")
      ->required();
  submit_cmd->add_option("--shards", submit_args.shards, "array tasks, one shard each")
      ->required()
      ->check(CLI::Range(1, 1000000));
  submit_cmd->add_option("--out", submit_args.out, "directory for results, logs and the scripts")
      ->required();
  submit_cmd
      ->add_option("--jobs", submit_args.jobs, "workers (and cores, --cpus-per-task) per task")
      ->check(kPositive);
  submit_cmd->add_option("--time", submit_args.time,
                         "time limit per task, sbatch format (01:00:00)");
  submit_cmd->add_option("--partition", submit_args.partition,
                         "SLURM partition (default: the cluster's)");
  submit_cmd
      ->add_option("--sbatch-arg", submit_args.sbatch_args,
                   "one more #SBATCH option for both jobs, e.g. --sbatch-arg=--account=A")
      ->allow_extra_args(false);
  submit_cmd->add_flag("--dry-run", submit_args.dry_run,
                       "print the scripts; write and submit nothing");
  // Passed to every task's run (and so in every shard's suite hash).
  add_settings_options(submit_cmd, submit_args.settings);
}

void define_reproduce(Commands& c) {
  auto& reproduce_out = c.reproduce_out;
  auto* reproduce_cmd = c.reproduce_cmd = c.app.add_subcommand(
      "reproduce", "every figure the papers print beside kinbench's value, as CSV");
  reproduce_cmd->add_option("--out", reproduce_out, "write here instead of stdout");
}

void define_generate(Commands& c) {
  auto& gen = c.gen;
  auto* gen_cmd = c.gen_cmd =
      c.app.add_subcommand("generate", "print a synthetic instance with ground truth");
  gen_cmd->add_option("--problem", gen.problem, "problem id")->required();
  std::string set_help = "generator parameter key=value; each problem's keys, defaults and ranges:";
  for (const auto& p : kb::problem_registry()) {
    set_help += "\n  " + p.name + ":";
    for (const auto& g : p.generator_params) {
      set_help += "\n    " + g.name + " = " + kb::shortest_text(g.fallback) + ", " +
                  kb::describe_range(g) + ": " + g.meaning;
    }
  }
  gen_cmd->add_option("--set", gen.settings, set_help);
}

void define_compare(Commands& c) {
  auto* cmd = c.compare_cmd = c.app.add_subcommand(
      "compare",
      "compare two runs, OLD NEW (directories or results CSVs): analysis/compare.py with these "
      "arguments (kinbench compare --help: its options); exit 1 on a regression, 2 on "
      "unusable input (docs/benchmarking.md, \"Comparing two runs\")");
  // Every argument is compare.py's, --help included.
  cmd->prefix_command();
  cmd->allow_extras();
  cmd->set_help_flag();
}

// CLI11 would take an unknown first word for an argument; kinbench names its commands instead.
bool known_command(const Commands& c, int argc, char** argv) {
  if (argc > 1 && argv[1][0] != '-') {
    std::string known;
    bool found = false;
    for (const auto* sub : c.app.get_subcommands({})) {
      known += (known.empty() ? "" : ", ") + sub->get_name();
      found = found || sub->get_name() == argv[1];
    }
    if (!found) {
      std::cerr << "kinbench: unknown command '" << one_line(argv[1]) << "' (" << known << ")\n";
      return false;
    }
  }
  return true;
}

// A value given as '' (`--shard ''`, `--solver ''`, `--out ''`) is no value: refused, never
// read as "not given" (which would mean the whole run, the default solver, stdout).
void refuse_empty_values(const CLI::App& app) {
  for (const CLI::App* sub : app.get_subcommands()) {
    for (const CLI::Option* opt : sub->get_options()) {
      if (opt->get_type_size() == 0) continue;  // a flag
      for (const auto& value : opt->results()) {
        if (value.empty()) {
          throw UsageError{opt->get_name(), "is empty (give a value, or leave the option out)"};
        }
      }
    }
    refuse_empty_values(*sub);
  }
}

// --help: the text is the product; one that cannot be written (a closed pipe) is exit 1.
int help_exit(CLI::App& app, const CLI::Error& e) {
  const int code = app.exit(e);
  if (!(std::cout << std::flush)) {
    std::cerr << "kinbench: standard output: " << std::strerror(errno) << "\n";
    return 1;
  }
  return code;
}

// Runs the parsed command; every error is one line on stderr and an exit code.
int dispatch(Commands& c, int argc, char** argv) {
  try {
    refuse_empty_values(c.app);
    c.run.sharded = c.run_cmd->count("--shard") > 0;
    // CLI11's number checks let NaN through (every comparison with NaN is false).
    require_finite("--time-limit", *c.solve_cmd ? c.solve.settings.time_limit_s
                                                : c.run.settings.time_limit_s.value_or(1.0));
    require_finite("--memory-limit",
                   *c.solve_cmd ? c.solve.memory_limit_gb : c.run.memory_limit_gb);
    for (const auto& [name, value] : c.solve.instance_options) {
      if (value) require_finite(("--" + name).c_str(), *value);
    }
    require_finite("--target-gap", *c.solve_cmd ? c.solve.settings.target_gap
                                                : c.run.settings.target_gap.value_or(1.0));
    require_finite("--time-limit", c.submit_args.settings.time_limit_s.value_or(1.0));
    require_finite("--target-gap", c.submit_args.settings.target_gap.value_or(1.0));
    if (*c.list) return cmd_list(c.list_problem);
    if (*c.solve_cmd) return cmd_solve(c.solve);
    if (*c.run_cmd) {
      std::string command_line;
      for (int i = 0; i < argc; ++i) (command_line += i ? " " : "") += argv[i];
      return cmd_run(c.run, command_line);
    }
    if (*c.merge_cmd) return cmd_merge(c.merge_inputs, c.merge_out, c.merge_require_complete);
    if (*c.reproduce_cmd) return cmd_reproduce(c.reproduce_out);
    if (*c.submit_cmd) return cmd_submit(c.submit_args);
    if (*c.gen_cmd) return cmd_generate(c.gen);
    if (*c.compare_cmd) return cmd_compare(c.compare_cmd->remaining());
    if (*c.check_cmd) {
      require_finite("--time-limit", c.check_time_limit);
      return cmd_check_backend(c.check_solver, c.check_problem, c.check_time_limit);
    }
  } catch (const UsageError& e) {
    std::cerr << "kinbench: " << one_line(e.where + ": " + e.what) << "\n";
    return 2;
  } catch (const kb::InputError& e) {
    std::cerr << "kinbench: " << one_line(e.what()) << "\n";
    return 2;
  } catch (const kb::IoError& e) {
    // A write that failed (a full disk, /dev/full, a closed pipe): not a success.
    std::cerr << "kinbench: " << one_line(e.what()) << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "kinbench: internal error: " << one_line(e.what()) << "\n";
    return 1;
  }
  return 0;
}

}  // namespace

namespace kinbench {

int cli_main(int argc, char** argv) { return cli_main(argc, argv, CliConfig{}); }

int cli_main(int argc, char** argv, const CliConfig& config) {
  // Ceres logs a solver's failure through glog as well as in its summary; the summary is
  // already in the result, and stderr is kept for input errors. A caller may have started
  // glog already (starting it twice aborts).
  if (!google::IsGoogleLoggingInitialized()) google::InitGoogleLogging(argv[0]);
  // A closed pipe on stdout or stderr, a file beyond `ulimit -f`: the write fails (EPIPE,
  // EFBIG), and the command says so and exits 1 where the output is its product, instead of
  // dying of the signal with its files half-done (meta.json "running", a stray temporary file).
  // The workers of `run` inherit this and set it again (bench/worker_pool.cc).
  for (int sig : kb::kWriteFailureSignals) std::signal(sig, SIG_IGN);
  FLAGS_minloglevel = google::GLOG_FATAL;
  g_data_dir = config.data_dir;
  set_caller_info(config.caller);
  // CLI11 is this layer's: meta.json records its version beside the harness's libraries.
  kb::register_library_version({"cli11", CLI11_VERSION});
  Commands c;
  c.app.require_subcommand(1);
  for (auto* define : {define_list, define_solve, define_run, define_merge, define_submit,
                       define_reproduce, define_generate, define_check_backend, define_compare}) {
    define(c);
  }
  if (!known_command(c, argc, argv)) return 2;
  if (const std::string fault = check_environment(); !fault.empty()) {
    std::cerr << "kinbench: " << one_line(fault) << "\n";
    return 2;
  }
  try {
    c.app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return help_exit(c.app, e);
  } catch (const CLI::CallForAllHelp& e) {
    return help_exit(c.app, e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "kinbench: " << one_line(e.what()) << " (kinbench --help)\n";
    return 2;
  }
  return dispatch(c, argc, argv);
}

}  // namespace kinbench
