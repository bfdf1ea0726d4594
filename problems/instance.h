// One loaded instance of one problem, type-erased for the CLI and the harness.
//
// A problem registers a ProblemEntry (problems/registry.cc): its formulations, its direct
// solvers (the paper's method and others) and a reader for its instance JSON. Everything a
// solve produces, whoever solved it, is an Outcome: the shared SolveResult plus the problem's
// own solution JSON and metrics.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "problems/problem.h"
#include "solvers/solver.h"

namespace kinbench {

// An instance file that cannot be used: malformed, non-finite, wrong counts, degenerate.
// The message names the fault; the CLI prefixes the file name and exits with code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Outcome {
  std::string formulation;  // "closed_form" for direct solvers
  std::string solver;
  SolveResult result;
  nlohmann::json solution;                              // problem-specific fields, or null
  std::vector<std::pair<std::string, double>> metrics;  // in the problem's metric order
};

// The formulation column of direct solvers, which solve no AnyProblem.
inline constexpr const char* kClosedForm = "closed_form";

class Instance {
 public:
  virtual ~Instance() = default;
  virtual const std::string& name() const = 0;
  // A formulation of this instance for the generic backends; throws InputError when the
  // problem has no formulation of that name.
  virtual std::unique_ptr<AnyProblem> formulation(std::string_view name) const = 0;
  // Runs a direct solver of the problem, or a registered backend on `formulation`.
  virtual Outcome solve(std::string_view solver, std::string_view formulation,
                        const SolveOptions& options) const = 0;
  // The initial guess of kind `init` for a formulation (the CSV's `init` column). "default"
  // is the formulation's own; problems add their kinds (stewart_fk: home, truth-perturbed).
  // Throws InputError for a kind the problem or instance does not have.
  virtual std::vector<double> initial_guess(std::string_view formulation,
                                            std::string_view init) const {
    if (init.empty() || init == "default") return this->formulation(formulation)->initial_guess();
    throw InputError("this problem has no initial guess '" + std::string(init) + "' (default)");
  }
  // The initial guess `previous` of a trajectory: the pose another instance's outcome found
  // (its solution JSON), as parameters of `formulation` of this instance. Throws InputError
  // where the problem has no trajectories or the outcome has no solution.
  virtual std::vector<double> initial_guess_from(std::string_view formulation,
                                                 const Outcome& previous) const {
    (void)formulation, (void)previous;
    throw InputError("this problem has no trajectories (init 'previous')");
  }
};

struct NamedItem {
  std::string name;
  std::string description;
  bool uses_initial_guess = false;  // a direct solver that starts from SolveOptions::initial_guess
};

struct FormulationInfo {
  std::string name;
  std::string description;
  bool has_equalities = false;  // what `kinbench list` needs to know before any instance
};

struct ProblemEntry {
  std::string name;
  std::string description;
  std::vector<FormulationInfo> formulations;  // the first is the default
  std::vector<NamedItem> direct_solvers;      // the first is the default solver of the problem
  std::vector<std::string> metrics;           // the names of its metric_<name> CSV columns
  // Reads an instance (throws InputError).
  std::function<std::unique_ptr<Instance>(const nlohmann::json&)> from_json;
  // The parameters of the seeded generator, and the generator: params (a JSON object of
  // those keys, every one optional) -> instance JSON with truth. Throws InputError.
  std::vector<std::string> generator_params;
  std::function<nlohmann::json(const nlohmann::json&)> generate;
  // Optional: a smooth trajectory of `steps` instances from the same params (suites with
  // "steps"; the init `previous` starts each step from the one before).
  std::function<std::vector<nlohmann::json>(const nlohmann::json&, int steps)> generate_trajectory;
};

// Runs the backend `solver` on `problem` (skipped when the backend cannot take it, error when
// no backend has that name). Shared by every problem's Instance::solve.
SolveResult run_backend(std::string_view solver, const AnyProblem& problem,
                        const SolveOptions& options);

// JSON readers shared by the problems' instance parsers; each throws InputError naming `what`.
double read_finite(const nlohmann::json& value, const std::string& what);
std::vector<std::array<double, 3>> read_points(const nlohmann::json& doc, const std::string& key);
// obj[key] as a finite 3-vector; `where` names obj in the error ("\"truth\"").
Eigen::Vector3d read_vector3(const nlohmann::json& obj, const std::string& key,
                             const std::string& where);

// The keys every instance file shares (docs/instances.md): checks that `doc` is an object whose
// optional "problem" names `problem`, and reads "name" (default "unnamed") and "source".
struct InstanceHeader {
  std::string name, source;
};
InstanceHeader read_header(const nlohmann::json& doc, const std::string& problem);
// A new instance document holding those keys.
nlohmann::json header_json(const std::string& problem, const std::string& name,
                           const std::string& source);

// JSON writers: a 3-vector, and points (one column each) as [[x, y, z], ...].
nlohmann::json vector_json(const Eigen::Vector3d& v);
nlohmann::json points_json(const Eigen::Ref<const Eigen::Matrix3Xd>& points);

}  // namespace kinbench
