// Verdicts (docs/design.md, "Verdicts"): every instance has a reference optimum, and a row's
// status is kinbench's judgement of the answer against it, never only the solver's own claim.
//
//   objective      Σ of squared residuals in the user's units, the same whoever solved it
//   objective_gap  (objective − reference) / max(reference, floor),  floor = 1e-12 · scale²
//
// A solver that claims success is
//   ok              feasible and gap ≤ target_gap (default 1e-6);
//   inaccurate      feasible, gap above the target, near the reference (kBasinDistance,
//                   kBasinGap) and a local polish from it reaches the reference: it is in the
//                   reference's basin but stopped short, or is approximate by design (Choo's
//                   closed form, `direct`);
//   wrong_solution  infeasible, or the polish ends elsewhere: a local minimum (polishes from
//                   beside the answer do not descend either), or not a minimum at all; or
//                   the answer is far from the reference by both tests of "near" though the
//                   polish reaches it.
// The polish (local_minimum) is Levenberg–Marquardt as Ceres runs it (core's own, on the
// AnyProblem's Jacobian: core sees no backend), then Newton steps on the exact Hessian where LM
// ran out of iterations (it approaches only linearly where residuals stay large).
// The backend's own claim stays in raw_status. A solver that ends below a reference kinbench
// could not certify (a best-of-N-starts search) is `ok` and its reason says so.
//
// A problem supplies the pieces (problems/instance.h, ProblemInstance): the reference, each
// answer's Judgement (objective, feasibility, metrics, solution), and a polish formulation
// whose residuals r satisfy objective = scale² ‖r‖². assess() decides; no problem does.
#pragma once

#include <functional>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/any_problem.h"
#include "core/settings.h"  // kDefaultTargetGap

namespace kinbench {

// The objective floor, relative to the square of the data's scale: residuals of a millionth of
// the data's size. On a zero-residual instance a target of 1e-6 then asks for residuals of
// about 1e-9 of the size, where the feasibility tolerances also sit.
inline constexpr double kObjectiveFloor = 1e-12;
// A reference objective below this fraction of the floor is zero to rounding: no answer can be
// lower by more than the smallest target the report uses (1e-8), so it is certified.
inline constexpr double kZeroObjective = 1e-8;
// The floor's second bound, for data far from the origin: the objective of `terms` residuals
// each a thousand times the rounding of a distance computed from coordinates of size `reach`
// (16 ulps of it), so that rounding alone moves an objective gap by at most about 1e-6.
inline double rounding_floor(int terms, double reach) {
  const double u = 1e3 * 16.0 * std::numeric_limits<double>::epsilon() * reach;
  return terms * u * u;
}
// An answer from which the polish reaches the reference is `inaccurate` (in its basin) only when
// it is near: within this distance of the polished point in the polish formulation's
// normalised parameters (lengths in units of the data's scale, angles in radians: 10 % of the
// size, 5.7°), or within this objective gap (at most twice the reference's objective).
// Farther by both tests, it is `wrong_solution` ("far from the reference"), though a descent
// from it reaches the reference: it did not stop short of the optimum but somewhere else
// (measured: stewart_fk `newton` converging to another assembly mode of its six legs, gap 1e10;
// Cayley-parametrised solvers stalling near a half turn). The reason names the test that
// decided (issue 27, item 11; docs/design.md, Verdicts).
inline constexpr double kBasinDistance = 0.1;
inline constexpr double kBasinGap = 1.0;
// Iterations of each phase of the polish that decides whether an answer is in the reference's
// basin (it stops earlier when it converges).
inline constexpr int kPolishIterations = 50;

// The best objective known for an instance.
struct Reference {
  double objective = std::numeric_limits<double>::quiet_NaN();
  // The optimum in the problem's reference parameters (user units, docs/instances.md); empty
  // where no answer attains it (circle_fit's straight-line limit).
  std::vector<double> x;
  std::string method;       // how it was found
  bool certified = false;   // proven global: a closed form, or an objective zero to rounding
  int starts = 0;           // local searches of a multi-start (0 for a closed form)
  int distinct_minima = 0;  // distinct objective values among the converged local searches
  double minima_spread = std::numeric_limits<double>::quiet_NaN();  // their largest − smallest
  // The confidence of a search that is not certified: how many of its starts (or, for a grid,
  // grid points) reached the best minimum. 1 is flagged (single_start()): a basin that only one
  // start found may have neighbours as narrow that none found. 0 where it does not apply (a
  // closed form, an instance file's reference).
  int best_hits = 0;
  // The distinct minima the search met, lowest first, with how many starts reached each: at
  // most kRecordedMinima of them (distinct_minima counts all).
  struct Minimum {
    double objective = 0.0;
    int hits = 0;
  };
  std::vector<Minimum> minima;
  double time_s = 0.0;  // to compute it, outside every timing

  // A search's best minimum that a single start reached (best_hits == 1).
  bool single_start() const { return !certified && best_hits == 1; }

  nlohmann::json to_json() const;
  // The inverse of to_json, exactly (null is NaN): for references sent between processes.
  static Reference from_json(const nlohmann::json& j);
};

// The minima a Reference records (Reference::minima).
inline constexpr int kRecordedMinima = 16;

// Reads an instance file's "reference" object (docs/instances.md): finite objective, x of
// `x_size` finite numbers (or empty), method, certified. Throws InputError.
Reference read_reference(const nlohmann::json& value, int x_size);

// The metrics every answer gets, before the problem's own (the CSV's first metric columns).
inline const std::vector<std::string>& verdict_metric_names() {
  static const std::vector<std::string> names = {"objective_gap", "feasible"};
  return names;
}

// (objective − reference) / max(reference, floor); NaN when either is not finite.
double objective_gap(double objective, double reference, double floor);

// What a problem says of one answer.
struct Judgement {
  double objective = std::numeric_limits<double>::quiet_NaN();
  std::string infeasible;  // what makes the answer infeasible; empty when it is feasible
  // The answer as parameters of the polish formulation; may be left empty when the context's
  // make_polish_x gives them (computed only for the answers that need a polish).
  std::vector<double> polish_x;
  // Merged into the outcome's solution when it is printed (SolveOptions::solution_details).
  // Null until a field is set (an empty object would be a heap allocation at every judgement).
  nlohmann::json solution;
  std::vector<std::pair<std::string, double>> metrics;
  std::string note;  // appended to the reason of a feasible answer (a fact kinbench checked)
};

// A local minimisation of ‖r‖² from x: Levenberg–Marquardt with dense QR steps, step for step
// Ceres' trust-region minimiser with its defaults and tolerances at rounding (core/verdict.cc,
// levenberg_marquardt), then, where it ran out of iterations and for up to 64 parameters,
// Newton's method on the exact Hessian (nested Jets) with Levenberg damping.
struct LocalMinimum {
  std::vector<double> x;
  double squared_norm = std::numeric_limits<double>::quiet_NaN();  // ‖r(x)‖²
  bool converged = false;  // LM stopped on a tolerance (or Newton converged), not on the cap
  int iterations = 0;
};
LocalMinimum local_minimum(const AnyProblem& problem, std::vector<double> x, int max_iterations);

// Fills a search's distinct_minima, minima_spread, minima and best_hits from the objectives its
// local searches ended at (`converged`: whether each stopped on a tolerance; only those count as
// minima, every end counts as a hit of the minimum it reached). Two ends are the same minimum
// when their objectives agree to 1e-9 (relative, or of the floor).
void record_minima(const std::vector<double>& objectives, const std::vector<bool>& converged,
                   double floor, Reference* reference);

// The best of local minimisations of `problem` from `starts`, in order: objective =
// objective_scale · ‖r‖² at each end. Stops early at an objective zero to rounding (the
// global minimum; `certified` is the caller's to set). Records the minima (record_minima).
// `x` of the result is the best end, in the polish parameters (the caller maps it to user
// units); `method` is left for the caller.
Reference best_of_starts(const AnyProblem& problem, const std::vector<std::vector<double>>& starts,
                         double objective_scale, double floor);

struct VerdictContext {
  const Reference* reference = nullptr;
  double floor = 0.0;                     // the objective floor in the user's units
  double target_gap = kDefaultTargetGap;  // ok when objective_gap <= this
  // The polish formulation (residuals with objective = objective_scale ‖r‖²), built only for
  // the answers that need a polish: most do not.
  std::function<std::unique_ptr<AnyProblem>()> make_polish;
  // The answer's polish parameters when the judgement's polish_x is empty (ProblemInstance::
  // polish_parameters), likewise only when needed.
  std::function<std::vector<double>()> make_polish_x;
  double objective_scale = 1.0;
  // The problem's kBasinDistance (ProblemEntry::basin_distance): the distance test of "near".
  double basin_distance = kBasinDistance;
};

// The one verdict step: sets the outcome's objective, adds the objective_gap and feasible (1 or
// 0) metrics and the judgement's metrics and solution, and decides ok / inaccurate / wrong_solution
// for an answer its solver claimed (status ok). Other statuses (max_iterations, timeout, failed,
// ...) stay: the solver did not finish by its own test.
struct Outcome;
void assess(const VerdictContext& context, Judgement judgement, Outcome* outcome);

// Shortest text of a double for reasons ("%.6g").
std::string short_number(double v);

}  // namespace kinbench
