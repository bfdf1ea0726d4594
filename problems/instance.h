// One loaded instance of one problem, type-erased for the CLI and the harness.
//
// A problem (its folder problems/<id>/, one add_subdirectory line in problems/CMakeLists.txt;
// docs/adding-a-problem.md) defines a ProblemEntry: its formulations, its direct solvers (the
// paper's method and others), a reader for its instance JSON, its generator and hooks. Everything a
// solve produces, whoever solved it, is an Outcome: the shared SolveResult plus the problem's
// objective, the instance's reference, the problem's own solution JSON and metrics. Every
// solve goes through the harness's solve() (bench/solve.h): a direct solver through
// Instance::solve_direct, a backend between formulation() and assess_backend(); either way
// ProblemInstance judges the answer (core/verdict.h). This layer (kinbench_problems) sees
// kinbench_core only, never the backends.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/model_problem.h"
#include "core/outcome.h"
#include "core/solver.h"
#include "core/timer.h"
#include "core/verdict.h"
#include "problems/reproduction.h"

namespace kinbench {

// A direct solver's entry (ProblemEntry::direct_solvers).
struct NamedItem {
  std::string name;
  std::string description;
  // A direct solver that starts from SolveOptions::initial_guess names the formulation whose
  // parameters that guess is (stewart_fk's newton: "rotvec"); empty: it takes no guess.
  std::string guess_formulation = {};
  bool uses_initial_guess() const { return !guess_formulation.empty(); }
};

class Instance {
 public:
  virtual ~Instance() = default;
  virtual const std::string& name() const = 0;
  // A formulation of this instance for the generic backends; throws InputError when the
  // problem has no formulation of that name, FormulationUnavailable when this instance cannot
  // give it.
  virtual std::unique_ptr<AnyProblem> formulation(std::string_view name) const = 0;
  // The two halves of a solve (the harness's solve(), bench/solve.h, joins them and runs the
  // backend between; problems never see the backends):
  // runs the direct solver `solver` of the problem and judges its answer against the
  // reference; nullopt when the problem has no direct solver of that name.
  virtual std::optional<Outcome> solve_direct(std::string_view solver,
                                              const SolveOptions& options) const = 0;
  // Judges a backend's result on `formulation`: `out` holds solver, formulation and result;
  // its x is decoded into the problem's answer and judged (ProblemInstance).
  virtual void assess_backend(const SolveOptions& options, Outcome* out) const = 0;
  // The reference optimum, computed once on first use (outside every solve's timing; its cost
  // is in Reference::time_s).
  virtual const Reference& reference() const = 0;
  // The reference if it is known already (computed or adopted), else null: never computes.
  virtual const Reference* known_reference() const = 0;
  // Takes a reference computed for this same instance elsewhere (the harness's workers compute
  // references under its watchdog and send them back) as if computed here. No effect when the
  // reference is known already.
  virtual void adopt_reference(Reference computed) const = 0;
  // The initial guess of kind `init` for a formulation (the CSV's `init` column). "default"
  // is the formulation's own; problems add their kinds (stewart_fk: home, truth-perturbed).
  // Throws InputError for a kind the problem or instance does not have.
  virtual std::vector<double> initial_guess(std::string_view formulation,
                                            std::string_view init) const {
    if (init.empty() || init == "default") return this->formulation(formulation)->initial_guess();
    throw InputError("this problem has no initial guess '" + excerpt(init) + "' (default)");
  }
  // kinbench's objective of a point a backend passed through (a traced iterate, core/trace.h):
  // the parameters `x` of `formulation` decoded and judged as an answer, outside every solve's
  // timing. nullopt when x is no answer (it cannot be decoded). `floor` is the objective floor
  // of the instance's gaps (core/verdict.h, objective_gap).
  struct PointValue {
    double objective = std::numeric_limits<double>::quiet_NaN();
    bool feasible = false;
    double floor = 0.0;
  };
  virtual std::optional<PointValue> evaluate_point(std::string_view formulation,
                                                   const std::vector<double>& x) const = 0;
  // The verdict's basin distance for this instance (ProblemEntry::basin_distance, which the
  // registry's reader sets on every instance it makes; core/verdict.h, kBasinDistance).
  double basin_distance() const { return basin_distance_; }
  void set_basin_distance(double distance) { basin_distance_ = distance; }

 private:
  double basin_distance_ = kBasinDistance;
};

struct FormulationInfo {
  std::string name;
  std::string description;
  bool has_equalities = false;  // what `kinbench list` needs to know before any instance
};

// The base of every problem's instance: the one solve → assess path. A problem supplies its
// pieces for its own answer type (a corrected body, a circle, a pose): direct solvers,
// decoding of backend parameters, the judgement of an answer, the reference, and a polish
// formulation; the verdict is assess()'s (core/verdict.h), never the problem's.
template <class Answer>
class ProblemInstance : public Instance {
 public:
  std::optional<Outcome> solve_direct(std::string_view solver,
                                      const SolveOptions& options) const final {
    const auto reference = reference_ptr();  // computed before, never inside, a solve
    auto direct = run_direct(solver, options);
    if (!direct) return std::nullopt;
    Outcome out;
    out.solver = solver;
    out.formulation = kClosedForm;
    out.reference = reference;
    out.result = std::move(direct->result);
    out.solution = std::move(direct->solution);
    out.metrics = std::move(direct->metrics);
    finish(direct->answer, options, &out);
    return out;
  }

  void assess_backend(const SolveOptions& options, Outcome* out) const final {
    out->reference = reference_ptr();
    std::optional<Answer> answer;
    if (!out->result.x.empty() && out->result.status != Status::kSkipped) {
      answer = decode(out->formulation, out->result.x);
    }
    finish(answer, options, out);
  }

  std::optional<PointValue> evaluate_point(std::string_view formulation,
                                           const std::vector<double>& x) const final {
    const std::optional<Answer> answer = decode(formulation, x);
    if (!answer) return std::nullopt;
    const Judgement j = judge(*answer);
    return PointValue{
        .objective = j.objective, .feasible = j.infeasible.empty(), .floor = objective_floor()};
  }

  const Reference& reference() const final { return *reference_ptr(); }
  const Reference* known_reference() const final {
    return reference_ready_.load(std::memory_order_acquire) ? reference_.get() : nullptr;
  }
  void adopt_reference(Reference computed) const final {
    std::call_once(reference_once_, [&] {
      own_objective_ = computed.objective;
      own_method_ = computed.method;
      own_certified_ = computed.certified;
      reference_ = std::make_shared<const Reference>(std::move(computed));
      reference_ready_.store(true, std::memory_order_release);
    });
  }

  // An instance file's "reference", checked: its x must be a feasible answer with its
  // objective, and it must not be below a reference kinbench certified (by more than rounding).
  // Without x it is no more than a claimed value: it is kept, but never as certified. The
  // instance then uses the better of it and its own. Throws InputError.
  void adopt_file_reference(Reference file) {
    if (file.x.empty()) file.certified = false;
    file_reference_ = file;  // before judge(), which may ask for the reference
    if (!file.x.empty()) {
      const auto answer = from_reference_x(file.x);
      if (!answer) throw InputError("\"reference\".\"x\" is not an answer of this problem");
      const Judgement j = judge(*answer);
      if (!j.infeasible.empty()) {
        throw InputError("\"reference\".\"x\" is infeasible: " + j.infeasible);
      }
      // Both are the same sum computed from the same x, up to the rounding of the reference
      // parameters printed with 17 digits.
      if (!(std::abs(j.objective - file.objective) <=
            1e-9 * std::max(file.objective, objective_floor()))) {
        throw InputError("\"reference\".\"objective\" is " + short_number(file.objective) +
                         " but its x gives " + short_number(j.objective));
      }
    }
    // Computed now, so that a contradiction is an input error of this file, not of a solve.
    (void)reference();
    if (own_certified_ &&
        own_objective_ - file.objective > 1e-9 * std::max(own_objective_, objective_floor())) {
      throw InputError("\"reference\".\"objective\" " + short_number(file.objective) +
                       " is below kinbench's certified optimum " + short_number(own_objective_) +
                       " (" + own_method_ + ")");
    }
  }

  // The objective below which differences are rounding: kObjectiveFloor · scale()² by default.
  virtual double objective_floor() const { return kObjectiveFloor * scale() * scale(); }

 protected:
  // What a direct solver returns: the shared result, the answer when it produced one, and the
  // solver's own solution fields and metrics (e.g. the paper's candidates, a condition number).
  struct Direct {
    SolveResult result;
    std::optional<Answer> answer;
    nlohmann::json solution = nlohmann::json::object();
    std::vector<std::pair<std::string, double>> metrics;
  };
  // A problem's direct methods are one table in its instance class (a static
  // `direct_methods()`): each row is the method's entry (name, description, whether it starts
  // from an initial guess), from which the ProblemEntry's direct_solvers are read
  // (direct_solver_entries), and the member function that runs it.
  template <class Self>
  struct DirectMethod {
    NamedItem info;
    Direct (Self::*run)(const SolveOptions&) const;
  };
  // The method of `methods` named `solver`, run on `self`; nullopt when none is so named.
  template <class Self>
  static std::optional<Direct> run_method(const std::vector<DirectMethod<Self>>& methods,
                                          const Self& self, std::string_view solver,
                                          const SolveOptions& options) {
    for (const auto& m : methods) {
      if (m.info.name == solver) return (self.*m.run)(options);
    }
    return std::nullopt;
  }
  // A problem's formulations are one table in its instance class too (a static
  // `formulations()`): each row is the formulation's entry (name, description), the member
  // function that builds its model for this instance and the one that decodes its parameters
  // into an answer. The ProblemEntry's formulations are read off it (formulation_entries) and
  // has_equalities is the model type's (HasEqualities, core/model.h), never written by hand;
  // formulation() and decode() look the name up in it (make_formulation, decode_formulation).
  template <class Self>
  struct Formulation {
    FormulationInfo info;
    std::function<std::unique_ptr<AnyProblem>(const Self&)> make;
    std::optional<Answer> (Self::*decode)(const std::vector<double>&) const;
  };
  // A row of that table: `model` returns the formulation's model (it may throw
  // FormulationUnavailable), make_problem names it `name`.
  template <class Self, class Model>
  static Formulation<Self> formulation_row(
      std::string name, std::string description, Model (Self::*model)() const,
      std::optional<Answer> (Self::*decode)(const std::vector<double>&) const) {
    FormulationInfo info{.name = name,
                         .description = std::move(description),
                         .has_equalities = HasEqualities<Model>};
    return {.info = std::move(info),
            .make = [model, name](const Self& self) { return make_problem(name, (self.*model)()); },
            .decode = decode};
  }
  // The formulation of `table` named `name` for `self`; InputError naming the problem and the
  // formulations it has when none is so named.
  template <class Self>
  static std::unique_ptr<AnyProblem> make_formulation(const std::vector<Formulation<Self>>& table,
                                                      const Self& self, std::string_view problem,
                                                      std::string_view name) {
    std::string names;
    for (const auto& f : table) {
      if (f.info.name == name) return f.make(self);
      names += (names.empty() ? "" : ", ") + f.info.name;
    }
    throw InputError(std::string(problem) + " has no formulation '" + excerpt(name) + "' (" +
                     names + ")");
  }
  // Parameters of the formulation of `table` named `formulation` as an answer; nullopt when the
  // table has no such formulation or the row's decode gives none.
  template <class Self>
  static std::optional<Answer> decode_formulation(const std::vector<Formulation<Self>>& table,
                                                  const Self& self, std::string_view formulation,
                                                  const std::vector<double>& x) {
    for (const auto& f : table) {
      if (f.info.name == formulation) return (self.*f.decode)(x);
    }
    return std::nullopt;
  }
  // A closed form's result before it runs: raw status "closed form", status ok (a method that
  // fails says so with fail()).
  static Direct closed_form_direct() {
    Direct d;
    d.result.raw_status = "closed form";
    d.result.status = Status::kOk;
    return d;
  }
  static void fail(Direct* d, Status status, const std::string& reason) {
    d->result.status = status;
    d->result.reason = reason;
  }
  // nullopt when `solver` is not one of the problem's direct solvers (run_method does this).
  virtual std::optional<Direct> run_direct(std::string_view solver,
                                           const SolveOptions& options) const = 0;
  // A backend's parameters of `formulation` as an answer (nullopt when they are not one).
  virtual std::optional<Answer> decode(std::string_view formulation,
                                       const std::vector<double>& x) const = 0;
  // Objective, feasibility and metrics of an answer: what the verdict needs. Fields for
  // printing go in solution_fields (a Judgement's own `solution` is kept only when
  // SolveOptions::solution_details is set).
  virtual Judgement judge(const Answer& answer) const = 0;
  // The reference from the data alone (called once; its method says how it was found).
  virtual Reference compute_reference() const = 0;
  // An answer given by reference parameters (Reference::x), nullopt when x is not one.
  virtual std::optional<Answer> from_reference_x(const std::vector<double>& x) const = 0;
  // The unconstrained formulation an answer is polished on: objective = scale()² ‖r‖².
  virtual std::unique_ptr<AnyProblem> polish_formulation() const = 0;
  // The answer as that formulation's parameters, asked only for an answer the verdict polishes
  // (above the target gap), when judge() left Judgement::polish_x empty. None by default.
  virtual std::vector<double> polish_parameters(const Answer& /*answer*/) const { return {}; }
  // The data's size: the objective floor is kObjectiveFloor · scale()².
  virtual double scale() const = 0;
  // The answer's solution fields, which `kinbench solve` prints (a circle's center and sampled
  // arc path, a pose): built only when SolveOptions::solution_details is set, so never at the
  // harness's solves, whose CSV has none. None by default.
  virtual void solution_fields(const Answer& /*answer*/, nlohmann::json* /*solution*/) const {}

 private:
  // The verdict on `answer` (none: a solver that claimed ok gave nothing to judge).
  void finish(const std::optional<Answer>& answer, const SolveOptions& options,
              Outcome* out) const {
    if (!answer) {
      if (out->result.status == Status::kOk) {
        out->result.status = Status::kWrongSolution;
        out->result.reason = "the solver claimed success but gave no answer to judge";
      }
      return;
    }
    VerdictContext context;
    context.reference = out->reference.get();
    context.floor = objective_floor();
    context.target_gap = options.target_gap;
    context.make_polish = [this] { return polish_formulation(); };
    context.make_polish_x = [this, &answer] { return polish_parameters(*answer); };
    context.objective_scale = scale() * scale();
    context.basin_distance = basin_distance();
    Judgement j = judge(*answer);
    if (!options.solution_details) j.solution = nullptr;
    assess(context, std::move(j), out);
    if (options.solution_details) solution_fields(*answer, &out->solution);
  }

  std::shared_ptr<const Reference> reference_ptr() const {
    std::call_once(reference_once_, [this] {
      Stopwatch timer;
      Reference computed = compute_reference();
      own_objective_ = computed.objective;
      own_method_ = computed.method;
      own_certified_ = computed.certified;
      if (file_reference_ && !(computed.objective <= file_reference_->objective)) {
        Reference file = *file_reference_;
        file.method = "instance file: " + file.method;
        // A file's search record is its writer's claim, not kinbench's finding: no verdict
        // reason quotes it (its x and objective were checked, in adopt_file_reference).
        file.starts = file.distinct_minima = file.best_hits = 0;
        file.minima.clear();
        file.minima_spread = std::numeric_limits<double>::quiet_NaN();
        computed = std::move(file);
      }
      computed.time_s = timer.seconds();
      reference_ = std::make_shared<const Reference>(std::move(computed));
      reference_ready_.store(true, std::memory_order_release);
    });
    return reference_;
  }

  std::optional<Reference> file_reference_;
  mutable double own_objective_ = std::numeric_limits<double>::quiet_NaN();
  mutable std::string own_method_;  // kinbench's own reference, whichever is used
  mutable bool own_certified_ = false;
  mutable std::once_flag reference_once_;
  mutable std::shared_ptr<const Reference> reference_;
  mutable std::atomic<bool> reference_ready_{false};
};

// One parameter of a problem's seeded generator: the range it must lie in, checked once for
// every problem by checked_generator_params before the generator sees it.
struct GeneratorParam {
  std::string name;
  double fallback = 0.0;  // the value when the parameter is not given
  double min = 0.0, max = 0.0;
  bool min_open = false, max_open = false;  // (min, ...] or [..., max) instead of closed
  bool integer = false;                     // a whole number (seeds, counts)
  // When set, the bounds are multiples of this other parameter's value: a noise is bounded
  // relative to the data's size, never in absolute units.
  std::string relative_to = {};
  std::string meaning = {};  // one line for docs and messages
};

// The conformance probe of a problem (bench/conformance.h, `kinbench check-backend`): a
// generated instance on which every backend must reach the reference on some formulation, and
// the metric that must then be below `tolerance` (in the instance's units).
struct ConformanceProbe {
  nlohmann::json params = nlohmann::json::object();
  std::string error_metric;
  double tolerance = 0.0;
};

// A top-level key of the problem's instance JSON that `kinbench solve --<name> VALUE` may set
// (circle_fit's "step"): a positive number, checked again by the instance reader.
struct InstanceOption {
  std::string name;
  std::string meaning;  // one line for --help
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
  // those keys, every one present and checked by checked_generator_params) -> instance JSON
  // with truth. Call it through generate_instance / generate_trajectory_instances, which
  // check. Throws InputError.
  std::vector<GeneratorParam> generator_params;
  std::function<nlohmann::json(const nlohmann::json&)> generate;
  // Optional: a smooth trajectory of `steps` instances from the same params (suites with
  // "steps"; the init `previous` starts each step from the one before).
  std::function<std::vector<nlohmann::json>(const nlohmann::json&, int steps)> generate_trajectory;
  // Optional: an init kind that starts near a generated instance's truth ("" when the
  // default start serves): a trajectory's first step under init `previous` starts there (each
  // later step from the x the solver found for the step before), the conformance probe and the
  // micro benchmarks' warm starts use it.
  std::string near_truth_init = {};
  ConformanceProbe probe = {};
  std::vector<InstanceOption> instance_options = {};
  // Optional: every figure the problem's paper prints beside kinbench's value (`kinbench
  // reproduce`, problems/reproduction.h), given the folder of the shipped instances.
  std::function<std::vector<Figure>(const std::string& problems_dir)> figures = {};
  // Optional: the verdict's basin distance (core/verdict.h, kBasinDistance): an answer from
  // which the polish reaches the reference is `inaccurate` when within this distance of the
  // polished point in the polish formulation's normalised parameters (or within kBasinGap in
  // objective), else `wrong_solution` ("far from the reference"). The registry sets it on every
  // instance its reader makes (Instance::set_basin_distance). A problem whose normalised
  // parameters are much larger or smaller than one unit of the data's size per unit may set its
  // own (docs/adding-a-problem.md, "Objectives that mix units").
  double basin_distance = kBasinDistance;
};

// The ProblemEntry's direct_solvers, read off an instance class's direct_methods() table.
template <class Methods>
std::vector<NamedItem> direct_solver_entries(const Methods& methods) {
  std::vector<NamedItem> entries;
  for (const auto& m : methods) entries.push_back(m.info);
  return entries;
}
// The ProblemEntry's formulations, read off an instance class's formulations() table.
template <class Formulations>
std::vector<FormulationInfo> formulation_entries(const Formulations& formulations) {
  std::vector<FormulationInfo> entries;
  for (const auto& f : formulations) entries.push_back(f.info);
  return entries;
}

// The generator's parameters, checked: every key known, every value a finite number of its
// kind inside its range, the absent ones at their fallback. Throws InputError naming the key,
// the range and the value.
nlohmann::json checked_generator_params(const ProblemEntry& entry, const nlohmann::json& params);
// A grid of generator parameters (a suite's [group.generate]): each key with its list of
// values; a grid point is one value of each key, the keys not in the grid at their fallback.
using GeneratorGrid = std::vector<std::pair<std::string, std::vector<double>>>;
// Every point of the grid is checked as a whole by checked_generator_params (each value with
// the point's own values of the parameters its range is relative to), without enumerating the
// product: each value of each key at the others' first values, and each value of a relative
// parameter at the smallest and the largest value of its unit (a relative bound is linear in
// its unit, so those two decide every unit between). Throws InputError naming the grid point.
void check_generator_grid(const ProblemEntry& entry, const GeneratorGrid& grid);
// The checked range of one parameter, e.g. "an integer in [3, 1e+06]" (for messages and help).
std::string describe_range(const GeneratorParam& param);
// entry.generate / entry.generate_trajectory on checked parameters.
nlohmann::json generate_instance(const ProblemEntry& entry, const nlohmann::json& params);
std::vector<nlohmann::json> generate_trajectory_instances(const ProblemEntry& entry,
                                                          const nlohmann::json& params, int steps);

// The deepest nesting of arrays and objects parse_json_strict accepts (kinbench's own files
// nest 6 deep at most).
inline constexpr int kMaxJsonDepth = 64;
// Parses a JSON document, refusing a key that appears twice in one object (JSON itself leaves
// it undefined; nlohmann would keep the last) and nesting deeper than kMaxJsonDepth (refused
// before it is built: copying or printing a value nested 100,000 deep overflows the stack).
// Throws InputError ("malformed JSON: ...", the key, the depth); quoted input is an excerpt.
// Every JSON file kinbench reads goes through it: instances, suites, meta.json.
nlohmann::json parse_json_strict(const std::string& text);

// The one reader of an instance file's text (`kinbench solve --input`, a suite's `files`):
// parse_json_strict, the top-level keys of `overrides` over the file's (circle_fit's "step"),
// then the problem's reader. Throws InputError: malformed JSON, the reader's refusal, or an
// unexpected JSON structure; the caller names the file.
std::unique_ptr<Instance> read_instance(const ProblemEntry& entry, const std::string& text,
                                        const nlohmann::json& overrides = {});
// The direct (closed-form) solver of `entry` named `name`; null when none is.
const NamedItem* find_direct_solver(const ProblemEntry& entry, const std::string& name);

// JSON readers shared by the problems' instance parsers; each throws InputError naming `what`.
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
