// The kinbench command line (docs/design.md, "The CLI").
//
// Exit codes: 0 a result was produced (read its "status"), 2 unusable input or usage,
// 1 an internal error. Errors are one line on stderr; stdout stays machine-readable.
#include <glog/logging.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bench/csv.h"
#include "problems/registry.h"
#include "solvers/registry.h"

namespace kb = kinbench;

namespace {

// A fault of the user's input: reported as "kinbench: <where>: <what>", exit code 2.
struct UsageError {
  std::string where, what;
};

const kb::ProblemEntry& problem_or_die(const std::string& name) {
  const kb::ProblemEntry* entry = kb::find_problem(name);
  if (entry == nullptr) {
    std::string known;
    for (const auto& p : kb::problem_registry()) known += (known.empty() ? "" : ", ") + p.name;
    throw UsageError{"--problem", "unknown problem '" + name + "' (known: " + known + ")"};
  }
  return *entry;
}

// `overrides` replaces top-level keys of the file's JSON (e.g. circle_fit's "step").
std::unique_ptr<kb::Instance> load_instance(const kb::ProblemEntry& entry, const std::string& path,
                                            const nlohmann::json& overrides = {}) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError{path, "cannot open the file"};
  std::stringstream text;
  text << in.rdbuf();
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text.str());
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for numbers beyond double (1e400).
    throw UsageError{path, std::string("malformed JSON: ") + e.what()};
  }
  if (overrides.is_object() && doc.is_object()) doc.update(overrides);
  try {
    return entry.from_json(doc);
  } catch (const kb::InputError& e) {
    throw UsageError{path, e.what()};
  } catch (const nlohmann::json::exception& e) {
    throw UsageError{path, std::string("unexpected JSON structure: ") + e.what()};
  }
}

bool is_direct(const kb::ProblemEntry& entry, const std::string& solver) {
  return std::any_of(entry.direct_solvers.begin(), entry.direct_solvers.end(),
                     [&](const kb::NamedItem& d) { return d.name == solver; });
}

void check_solver(const kb::ProblemEntry& entry, const std::string& solver) {
  if (is_direct(entry, solver) || kb::find_solver(solver) != nullptr) return;
  std::string known;
  for (const auto& d : entry.direct_solvers) known += d.name + ", ";
  for (const auto& s : kb::solver_registry()) known += s.name + ", ";
  throw UsageError{"--solver", "unknown solver '" + solver + "' for " + entry.name +
                                   " (known: " + known.substr(0, known.size() - 2) + ")"};
}

void check_formulation(const kb::ProblemEntry& entry, const std::string& formulation) {
  for (const auto& f : entry.formulations) {
    if (f.name == formulation) return;
  }
  throw UsageError{"--formulation", "unknown formulation '" + formulation + "' for " + entry.name};
}

// The first of the problem's formulations that the backend can take.
std::string default_formulation(const kb::ProblemEntry& entry, const kb::Instance& instance,
                                const std::string& solver) {
  const auto* backend = kb::find_solver(solver);
  for (const auto& f : entry.formulations) {
    if (backend->make()->unsupported_reason(instance.formulation(f.name)->traits()).empty()) {
      return f.name;
    }
  }
  return entry.formulations.front().name;
}

nlohmann::json outcome_json(const kb::ProblemEntry& entry, const kb::Instance& instance,
                            const kb::Outcome& o) {
  nlohmann::json metrics = nlohmann::json::object();
  for (const auto& [k, v] : o.metrics) metrics[k] = std::isfinite(v) ? nlohmann::json(v) : nullptr;
  return {{"problem", entry.name},
          {"instance", instance.name()},
          {"status", kb::to_string(o.result.status)},
          {"reason", o.result.reason},
          {"raw_status", o.result.raw_status},
          {"solver", o.solver},
          {"formulation", o.formulation},
          {"solution", o.solution},
          {"metrics", metrics},
          {"objective", std::isfinite(o.result.objective) ? nlohmann::json(o.result.objective)
                                                          : nlohmann::json(nullptr)},
          {"iterations", o.result.iterations},
          {"evaluations", o.result.evaluations},
          {"setup_time_s", o.result.setup_time_s},
          {"time_s", o.result.solve_time_s}};
}

int cmd_list(const std::string& problem_filter) {
  if (!problem_filter.empty()) problem_or_die(problem_filter);
  for (const auto& p : kb::problem_registry()) {
    if (!problem_filter.empty() && p.name != problem_filter) continue;
    std::cout << p.name << ": " << p.description << "\n";
    for (const auto& d : p.direct_solvers) {
      std::cout << "  " << p.name << "  " << kb::kClosedForm << "  " << d.name << "  "
                << d.description << "\n";
    }
    for (const auto& s : kb::solver_registry()) {
      const auto backend = s.make();
      for (const auto& f : p.formulations) {
        // Before any instance only the structure is known; a backend may still skip a large
        // instance (its reason is then in the result).
        kb::FormulationTraits traits;
        traits.has_equalities = f.has_equalities;
        const auto why = backend->unsupported_reason(traits);
        std::cout << "  " << p.name << "  " << f.name << "  " << s.name << "  "
                  << (why.empty() ? s.description : "skipped: " + why) << "\n";
      }
    }
  }
  return 0;
}

struct SolveArgs {
  std::string problem, input, solver, formulation;
  double step = 0.0;  // circle_fit path spacing; 0: the instance's or the default
  std::string init;   // initial-guess kind for iterative solvers (Instance::initial_guess)
  int max_iterations = 1000;
  double time_limit = 60.0;
};

kb::SolveOptions options_of(const SolveArgs& a) {
  kb::SolveOptions o;
  o.max_iterations = a.max_iterations;
  o.time_limit_s = a.time_limit;
  return o;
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
  nlohmann::json overrides = nlohmann::json::object();
  if (a.step != 0.0) {
    if (entry.name != "circle_fit") throw UsageError{"--step", "applies to circle_fit only"};
    if (!(a.step > 0.0)) throw UsageError{"--step", "must be positive"};
    overrides["step"] = a.step;
  }
  const auto instance = load_instance(entry, a.input, overrides);
  std::string formulation = a.formulation;
  if (formulation.empty() && !is_direct(entry, solver)) {
    formulation = default_formulation(entry, *instance, solver);
  }
  kb::SolveOptions options = options_of(a);
  if (!a.init.empty()) {
    if (is_direct(entry, solver) && solver != "newton") {
      throw UsageError{"--init", "'" + solver + "' needs no initial guess"};
    }
    try {
      options.initial_guess =
          instance->initial_guess(formulation.empty() ? "rotvec" : formulation, a.init);
    } catch (const kb::InputError& e) {
      throw UsageError{"--init", e.what()};
    }
  }
  const kb::Outcome o = instance->solve(solver, formulation, options);
  std::cout << outcome_json(entry, *instance, o).dump(2) << "\n";
  return 0;
}

struct RunArgs {
  std::string problem, out, suite = "adhoc";
  std::vector<std::string> inputs, solvers;
  int repeats = 5;
  SolveArgs solve;
};

int cmd_run(const RunArgs& a) {
  const auto& entry = problem_or_die(a.problem);
  std::vector<std::string> solvers = a.solvers;
  if (solvers.empty()) {
    for (const auto& d : entry.direct_solvers) solvers.push_back(d.name);
    for (const auto& s : kb::solver_registry()) solvers.push_back(s.name);
  }
  for (const auto& s : solvers) check_solver(entry, s);
  std::vector<std::unique_ptr<kb::Instance>> instances;
  for (const auto& path : a.inputs) instances.push_back(load_instance(entry, path));
  if (a.repeats < 1) throw UsageError{"--repeats", "must be at least 1"};

  // Written beside the target and renamed at the end: a crash leaves no half-written CSV.
  const std::filesystem::path out(a.out);
  std::error_code ec;
  if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path(), ec);
  if (ec) throw UsageError{a.out, "cannot create its directory: " + ec.message()};
  if (std::filesystem::is_directory(out)) throw UsageError{a.out, "is a directory"};
  const std::filesystem::path tmp = out.string() + ".partial";
  std::ofstream csv(tmp);
  if (!csv) throw UsageError{a.out, "cannot write the file"};
  csv << kb::csv_header(entry.metrics) << "\n";
  const kb::SolveOptions options = options_of(a.solve);
  int rows = 0;
  for (const auto& instance : instances) {
    for (const auto& solver : solvers) {
      std::vector<std::string> formulations = {""};
      if (!is_direct(entry, solver)) {
        formulations.clear();
        for (const auto& f : entry.formulations) formulations.push_back(f.name);
      }
      for (const auto& formulation : formulations) {
        // One warm-up solve, then `repeats` timed ones; the row keeps the last outcome with
        // the median and minimum solve times.
        kb::Outcome o = instance->solve(solver, formulation, options);
        std::vector<double> times;
        for (int k = 0; k < a.repeats && o.result.status != kb::Status::kSkipped; ++k) {
          o = instance->solve(solver, formulation, options);
          times.push_back(o.result.solve_time_s);
        }
        kb::RowKey key{a.suite,
                       entry.name,
                       instance->name(),
                       0,
                       "",
                       "",
                       "default",
                       static_cast<int>(times.size()),
                       o.result.solve_time_s};
        if (!times.empty()) {
          std::sort(times.begin(), times.end());
          const size_t mid = times.size() / 2;
          o.result.solve_time_s =
              times.size() % 2 ? times[mid] : 0.5 * (times[mid - 1] + times[mid]);
          key.solve_time_min_s = times.front();
        }
        csv << kb::csv_row(key, o, entry.metrics) << "\n";
        ++rows;
        std::cerr << "kinbench: " << instance->name() << " " << o.formulation << " " << solver
                  << ": " << kb::to_string(o.result.status) << "\n";
      }
    }
  }
  csv.close();
  std::filesystem::rename(tmp, out, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    throw UsageError{a.out, "cannot write the file: " + ec.message()};
  }
  std::cerr << "kinbench: wrote " << rows << " rows to " << a.out << "\n";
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
    const std::string key = kv.substr(0, eq);
    if (eq == std::string::npos ||
        std::find(entry.generator_params.begin(), entry.generator_params.end(), key) ==
            entry.generator_params.end()) {
      std::string known;
      for (const auto& k : entry.generator_params) known += (known.empty() ? "" : ", ") + k;
      throw UsageError{"--set", "'" + kv + "' is not key=value with a key of " + known};
    }
    const std::string value = kv.substr(eq + 1);
    double number = 0.0;
    const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), number);
    if (ec != std::errc() || end != value.data() + value.size() || !std::isfinite(number)) {
      throw UsageError{"--set", "'" + kv + "': the value is not a finite number"};
    }
    params[key] = number;
  }
  try {
    std::cout << entry.generate(params).dump(2) << "\n";
  } catch (const kb::InputError& e) {
    throw UsageError{"--set", e.what()};
  }
  return 0;
}

void require_finite(const char* option, double value) {
  if (!std::isfinite(value)) throw UsageError{option, "must be a finite number"};
}

}  // namespace

int main(int argc, char** argv) {
  // Ceres logs a solver's failure through glog as well as in its summary; the summary is
  // already in the result, and stderr is kept for input errors.
  google::InitGoogleLogging(argv[0]);
  FLAGS_minloglevel = google::GLOG_FATAL;
  CLI::App app{"kinbench: optimization benchmarks for kinematics estimation"};
  app.require_subcommand(1);

  std::string list_problem;
  auto* list =
      app.add_subcommand("list", "every (problem, formulation, solver) with a description");
  list->add_option("--problem", list_problem, "only this problem");

  SolveArgs solve;
  auto* solve_cmd = app.add_subcommand("solve", "solve one instance; prints one JSON object");
  solve_cmd->add_option("--problem", solve.problem, "problem id (kinbench list)")->required();
  solve_cmd->add_option("--input", solve.input, "instance JSON file")->required();
  solve_cmd->add_option("--solver", solve.solver, "solver name (default: the paper's method)");
  solve_cmd->add_option("--formulation", solve.formulation,
                        "formulation for iterative backends (default: the first they take)");
  solve_cmd->add_option("--max-iterations", solve.max_iterations, "iteration cap")
      ->check(CLI::PositiveNumber);
  solve_cmd->add_option("--time-limit", solve.time_limit, "time limit per solve, seconds")
      ->check(CLI::PositiveNumber);
  solve_cmd->add_option("--init", solve.init,
                        "initial guess of iterative solvers: default, or the problem's kinds "
                        "(stewart_fk: home, truth-perturbed)");
  solve_cmd->add_option("--step", solve.step,
                        "circle_fit: arc length between path points (default: the instance's "
                        "\"step\", else about 1 degree of arc)");

  RunArgs run;
  auto* run_cmd = app.add_subcommand("run", "solve instances with many solvers; writes a CSV");
  run_cmd->add_option("--problem", run.problem, "problem id")->required();
  run_cmd->add_option("--input", run.inputs, "instance JSON files")->required();
  run_cmd->add_option("--out", run.out, "CSV file to write")->required();
  run_cmd->add_option("--solver", run.solvers, "solvers (default: all)");
  run_cmd->add_option("--repeats", run.repeats, "timed solves per row after one warm-up");
  run_cmd->add_option("--suite", run.suite, "value of the suite column");
  run_cmd->add_option("--time-limit", run.solve.time_limit, "time limit per solve, seconds")
      ->check(CLI::PositiveNumber);

  GenerateArgs gen;
  auto* gen_cmd = app.add_subcommand("generate", "print a synthetic instance with ground truth");
  gen_cmd->add_option("--problem", gen.problem, "problem id")->required();
  gen_cmd->add_option("--set", gen.settings,
                      "generator parameter key=value (rigid_correction: points, size, "
                      "rotation_deg, translation, noise, seed; circle_fit: points, radius, "
                      "sweep_deg, noise, seed)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "kinbench: " << e.what() << " (kinbench --help)\n";
    return 2;
  }
  try {
    // CLI11's number checks let NaN through (every comparison with NaN is false).
    require_finite("--time-limit", *solve_cmd ? solve.time_limit : run.solve.time_limit);
    require_finite("--step", solve.step);
    if (*list) return cmd_list(list_problem);
    if (*solve_cmd) return cmd_solve(solve);
    if (*run_cmd) return cmd_run(run);
    if (*gen_cmd) return cmd_generate(gen);
  } catch (const UsageError& e) {
    std::cerr << "kinbench: " << e.where << ": " << e.what << "\n";
    return 2;
  } catch (const kb::InputError& e) {
    std::cerr << "kinbench: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "kinbench: internal error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
