#include "core/verdict.h"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>

#include "core/outcome.h"

namespace kinbench {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

nlohmann::json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

void append(std::string* text, const std::string& more) {
  if (more.empty()) return;
  if (!text->empty()) *text += "; ";
  *text += more;
}

// "reference 0.0164841 (kabsch, certified)".
std::string reference_text(const Reference& r) {
  std::string s = "reference " + short_number(r.objective) + " (" + r.method;
  if (r.certified) s += ", certified";
  return s + ")";
}

// The lowest objective that local polishes reach from the 2n points x ± δ e_i beside x
// (δ = 1e-3 (1 + |x_i|) in the polish formulation's normalised parameters).
double lowest_beside(const VerdictContext& c, const AnyProblem& polish,
                     const std::vector<double>& x) {
  double lowest = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < x.size(); ++i) {
    for (double sign : {-1.0, 1.0}) {
      std::vector<double> start = x;
      start[i] += sign * 1e-3 * (1.0 + std::abs(x[i]));
      const LocalMinimum m = local_minimum(polish, start, kPolishIterations);
      lowest = std::min(lowest, c.objective_scale * m.squared_norm);
    }
  }
  return lowest;
}

}  // namespace

std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

nlohmann::json Reference::to_json() const {
  nlohmann::json j = {{"objective", number_or_null(objective)},
                      {"x", x},
                      {"method", method},
                      {"certified", certified},
                      {"time_s", time_s}};
  if (starts > 0) {
    j["starts"] = starts;
    j["distinct_minima"] = distinct_minima;
    j["minima_spread"] = number_or_null(minima_spread);
  }
  if (best_hits > 0) {
    j["best_hits"] = best_hits;
    auto list = nlohmann::json::array();
    for (const Minimum& m : minima) list.push_back({{"objective", m.objective}, {"hits", m.hits}});
    j["minima"] = list;
  }
  return j;
}

Reference Reference::from_json(const nlohmann::json& j) {
  const auto number = [&](const char* key) {
    const auto& v = j.at(key);
    return v.is_null() ? std::numeric_limits<double>::quiet_NaN() : v.get<double>();
  };
  Reference r;
  r.objective = number("objective");
  r.x = j.at("x").get<std::vector<double>>();
  r.method = j.at("method").get<std::string>();
  r.certified = j.at("certified").get<bool>();
  r.time_s = j.at("time_s").get<double>();
  if (j.contains("starts")) {
    r.starts = j.at("starts").get<int>();
    r.distinct_minima = j.at("distinct_minima").get<int>();
    r.minima_spread = number("minima_spread");
  }
  if (j.contains("best_hits")) {
    r.best_hits = j.at("best_hits").get<int>();
    for (const auto& m : j.at("minima")) {
      r.minima.push_back({m.at("objective").get<double>(), m.at("hits").get<int>()});
    }
  }
  return r;
}

Reference read_reference(const nlohmann::json& value, int x_size) {
  if (!value.is_object()) throw InputError("\"reference\" is not an object");
  for (const auto& [key, v] : value.items()) {
    (void)v;
    static const char* known[] = {
        "objective", "x",         "method", "certified",       "time_s",
        "starts",    "best_hits", "minima", "distinct_minima", "minima_spread"};
    if (std::find(std::begin(known), std::end(known), key) == std::end(known)) {
      throw InputError("\"reference\" has an unknown key \"" + excerpt(key) + "\"");
    }
  }
  Reference r;
  if (!value.contains("objective")) throw InputError("\"reference\" has no \"objective\"");
  r.objective = read_finite(value.at("objective"), "\"reference\".\"objective\"");
  if (r.objective < 0.0) throw InputError("\"reference\".\"objective\" is negative");
  if (value.contains("x") && !value.at("x").is_null()) {
    const auto& x = value.at("x");
    if (!x.is_array() || (!x.empty() && static_cast<int>(x.size()) != x_size)) {
      throw InputError("\"reference\".\"x\" must hold " + std::to_string(x_size) + " numbers");
    }
    for (size_t i = 0; i < x.size(); ++i) {
      r.x.push_back(read_finite(x[i], "\"reference\".\"x\"[" + std::to_string(i) + "]"));
    }
  }
  const auto& method = value.contains("method") ? value.at("method") : nlohmann::json("");
  if (!method.is_string()) throw InputError("\"reference\".\"method\" is not a string");
  r.method = method.get<std::string>();
  if (r.method.empty()) r.method = "unnamed";
  if (value.contains("certified")) {
    if (!value.at("certified").is_boolean()) {
      throw InputError("\"reference\".\"certified\" is not true or false");
    }
    r.certified = value.at("certified").get<bool>();
  }
  // A search's record (what `kinbench generate` writes): checked, then kept only as a record
  // (the instance judges by the better of this reference and its own, docs/instances.md).
  auto count = [&](const nlohmann::json& v, const std::string& what) {
    if (!v.is_number_integer() || v.get<long long>() < 0 || v.get<long long>() > 1000000000) {
      throw InputError("\"reference\"." + what + " is not a count (an integer from 0 to 1e9)");
    }
    return static_cast<int>(v.get<long long>());
  };
  auto nonnegative = [&](const nlohmann::json& v, const std::string& what) {
    if (v.is_null()) return kNaN;
    const double d = read_finite(v, "\"reference\"." + what);
    if (d < 0.0) throw InputError("\"reference\"." + what + " is negative");
    return d;
  };
  if (value.contains("starts")) r.starts = count(value.at("starts"), "\"starts\"");
  if (value.contains("distinct_minima")) {
    r.distinct_minima = count(value.at("distinct_minima"), "\"distinct_minima\"");
  }
  if (value.contains("best_hits")) r.best_hits = count(value.at("best_hits"), "\"best_hits\"");
  if (value.contains("minima_spread")) {
    r.minima_spread = nonnegative(value.at("minima_spread"), "\"minima_spread\"");
  }
  if (value.contains("time_s")) r.time_s = nonnegative(value.at("time_s"), "\"time_s\"");
  if (value.contains("minima")) {
    const auto& list = value.at("minima");
    if (!list.is_array() || list.size() > static_cast<size_t>(kRecordedMinima)) {
      throw InputError("\"reference\".\"minima\" is not a list of at most " +
                       std::to_string(kRecordedMinima) + " minima");
    }
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string at = "\"minima\"[" + std::to_string(i) + "]";
      const auto& m = list[i];
      if (!m.is_object() || m.size() != 2 || !m.contains("objective") || !m.contains("hits")) {
        throw InputError("\"reference\"." + at + " is not {\"objective\": …, \"hits\": …}");
      }
      r.minima.push_back({nonnegative(m.at("objective"), at + ".\"objective\""),
                          count(m.at("hits"), at + ".\"hits\"")});
      if (!std::isfinite(r.minima.back().objective)) {
        throw InputError("\"reference\"." + at + ".\"objective\" is not a number");
      }
    }
  }
  if (r.best_hits > r.starts || r.distinct_minima > r.starts) {
    throw InputError("\"reference\" counts more best_hits or distinct_minima than starts");
  }
  return r;
}

double objective_gap(double objective, double reference, double floor) {
  if (!std::isfinite(objective) || !std::isfinite(reference)) return kNaN;
  return (objective - reference) / std::max(reference, floor);
}

namespace {

// Newton's method on ½‖r‖² with the exact Hessian JᵀJ + Σ r_i ∇²r_i (nested Jets,
// AnyProblem::lagrangian_hessian), damped à la Levenberg (H + μI, μ raised until it is positive
// definite and the step descends). Where the residuals stay large at the minimum, Gauss–Newton
// and so LM converge only linearly (a 10° arc with noise of 6 % of its chord: Ceres' LM takes
// 988 iterations, Newton 5); Newton converges quadratically. Returns true when it converged:
// a step of relative size 1e-13, or no decrease left to rounding, at μ below 1e-6 |H|.
bool newton_polish(const AnyProblem& problem, std::vector<double>* x, int max_iterations) {
  const int n = problem.num_parameters(), m = problem.num_residuals();
  Eigen::VectorXd r(m);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(m, n), H(n, n);
  Eigen::Map<Eigen::VectorXd> v(x->data(), n);
  double cost = problem.cost(x->data());
  double mu = 0.0;
  for (int it = 0; it < max_iterations && std::isfinite(cost); ++it) {
    if (!problem.evaluate(x->data(), r.data(), J.data())) return false;
    if (!problem.lagrangian_hessian(x->data(), 1.0, nullptr, H.data())) return false;
    const Eigen::VectorXd g = J.transpose() * r;
    const double size = std::max(H.diagonal().cwiseAbs().maxCoeff(), 1e-300);
    mu = std::max(mu / 10.0, 1e-15 * size);
    bool stepped = false;
    for (int attempt = 0; attempt < 60 && !stepped; ++attempt, mu *= 4.0) {
      const Eigen::LLT<Eigen::MatrixXd> llt(H + mu * Eigen::MatrixXd::Identity(n, n));
      if (llt.info() != Eigen::Success) continue;
      const Eigen::VectorXd step = llt.solve(-g);
      if (step.norm() <= 1e-13 * (1.0 + v.norm())) return mu <= 1e-6 * size;
      std::vector<double> trial(x->begin(), x->end());
      Eigen::Map<Eigen::VectorXd>(trial.data(), n) += step;
      const double trial_cost = problem.cost(trial.data());
      if (trial_cost <= cost) {
        const bool done = cost - trial_cost <= 1e-16 * cost;
        std::copy(trial.begin(), trial.end(), x->begin());  // in place: `v` maps x's buffer
        cost = trial_cost;
        stepped = true;
        if (done) return mu <= 1e-6 * size;
      }
    }
    if (!stepped) return mu <= 1e-6 * size;  // nothing descends: at a minimum to rounding
  }
  return false;
}

// Levenberg–Marquardt as Ceres' trust-region minimiser runs it with a dense QR linear solver
// and its default options (what the polish called until issue 28, item 6, when core stopped
// seeing Ceres; the same steps, so the same references and verdicts): Jacobi column scaling
// fixed at the start, the LM diagonal diag(JᵀJ) clamped to [1e-6, 1e32] and reused after a
// rejected step, the step from [J; sqrt(diag / radius)] by Householder QR, steps accepted at a
// relative decrease above 1e-3, the radius from 1e4 updated as Nielsen's, and Ceres' stopping
// tests (function, parameter and gradient tolerances, the radius floor, five invalid steps in
// a row). Tolerances at rounding: the polish decides between two minima whose objectives may
// differ by little, so it must not stop early on a slow approach. Returns true on convergence;
// *x is the last accepted point; *iterations counts iterations as Ceres' summary does.
bool levenberg_marquardt(const AnyProblem& problem, std::vector<double>* xs, int max_iterations,
                         int* iterations) {
  constexpr double kFunctionTolerance = 1e-15, kParameterTolerance = 1e-14;
  constexpr double kGradientTolerance = 1e-14, kMinRelativeDecrease = 1e-3;
  const int n = problem.num_parameters(), m = problem.num_residuals();
  Eigen::Map<Eigen::VectorXd> x(xs->data(), n);
  Eigen::VectorXd r(m), gradient(n), scale(n), diagonal(n), candidate(n), trial_r(m);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_jacobian(m, n);
  Eigen::MatrixXd jacobian(m, n), augmented(m + n, n);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(m + n);
  double cost = 0.0, gradient_max_norm = 0.0;
  // r, the scaled Jacobian and the gradient at x; false where they are not finite.
  auto linearize = [&](bool first) {
    if (!problem.evaluate(x.data(), r.data(), row_jacobian.data())) return false;
    if (!r.allFinite() || !row_jacobian.allFinite()) return false;
    cost = 0.5 * r.squaredNorm();
    jacobian = row_jacobian;
    gradient = jacobian.transpose() * r;
    gradient_max_norm = (x - (x - gradient)).lpNorm<Eigen::Infinity>();
    if (first) scale = (1.0 + jacobian.colwise().norm().array()).inverse().transpose();
    jacobian = jacobian * scale.asDiagonal();
    return true;
  };
  *iterations = 0;
  if (!linearize(true)) return false;
  double radius = 1e4, decrease_factor = 2.0;
  double x_norm = -1.0;  // as Ceres: unset until the first accepted step
  bool reuse_diagonal = false, successful = true;
  for (int iteration = 0, invalid = 0;; ++iteration) {
    ++*iterations;  // the summary of the iteration just ended
    if (iteration >= max_iterations) return false;
    if (successful && gradient_max_norm <= kGradientTolerance) return true;
    if (radius <= 1e-32) return true;
    if (!reuse_diagonal) {
      diagonal = jacobian.colwise().squaredNorm().transpose().cwiseMax(1e-6).cwiseMin(1e32);
    }
    reuse_diagonal = true;
    augmented.topRows(m) = jacobian;
    augmented.bottomRows(n) = (diagonal / radius).cwiseSqrt().asDiagonal();
    rhs.head(m) = r;
    Eigen::VectorXd step = -Eigen::VectorXd(augmented.householderQr().solve(rhs));
    double model_cost_change = 0.0;
    if (step.allFinite()) {
      const Eigen::VectorXd model_residuals = jacobian * step;
      model_cost_change = -model_residuals.dot(r + model_residuals / 2.0);
    }
    if (!(model_cost_change > 0.0)) {  // an invalid step: a smaller region
      if (++invalid >= 5) return false;
      radius /= decrease_factor;
      decrease_factor *= 2.0;
      successful = false;
      continue;
    }
    invalid = 0;
    candidate = x + step.cwiseProduct(scale);
    double candidate_cost = std::numeric_limits<double>::max();
    if (problem.evaluate(candidate.data(), trial_r.data(), nullptr) && trial_r.allFinite()) {
      candidate_cost = 0.5 * trial_r.squaredNorm();
    }
    if ((x - candidate).norm() <= kParameterTolerance * (x_norm + kParameterTolerance)) {
      return true;
    }
    if (std::abs(cost - candidate_cost) <= kFunctionTolerance * cost) return true;
    const double quality = (cost - candidate_cost) / model_cost_change;
    successful = quality > kMinRelativeDecrease;
    if (!successful) {
      radius /= decrease_factor;
      decrease_factor *= 2.0;
      continue;
    }
    const Eigen::VectorXd accepted = x;
    x = candidate;
    x_norm = x.norm();
    if (!linearize(false)) {
      x = accepted;  // Ceres keeps the last point whose iteration ended
      return false;
    }
    radius = std::min(1e16, radius / std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * quality - 1.0, 3)));
    decrease_factor = 2.0;
    reuse_diagonal = false;
  }
}

}  // namespace

LocalMinimum local_minimum(const AnyProblem& problem, std::vector<double> x, int max_iterations) {
  LocalMinimum out;
  out.converged = levenberg_marquardt(problem, &x, max_iterations, &out.iterations);
  // Where LM ran out of iterations, Newton on the exact Hessian finishes what LM approaches
  // only linearly. Small formulations only (dense n × n Hessian, nested Jets over every
  // residual: the costly part on large data, so not run where LM converged).
  if (!out.converged && problem.num_parameters() <= 64 && problem.num_equalities() == 0) {
    out.converged = newton_polish(problem, &x, max_iterations);
  }
  out.squared_norm = 2.0 * problem.cost(x.data());
  out.x = std::move(x);
  return out;
}

void record_minima(const std::vector<double>& objectives, const std::vector<bool>& converged,
                   double floor, Reference* ref) {
  const auto same = [floor](double a, double b) {
    return std::abs(a - b) <= 1e-9 * std::max({a, b, floor});
  };
  std::vector<double> ends;  // finite ends, ascending
  std::vector<double> minima;
  for (size_t i = 0; i < objectives.size(); ++i) {
    if (!std::isfinite(objectives[i])) continue;
    ends.push_back(objectives[i]);
    if (converged[i]) minima.push_back(objectives[i]);
  }
  std::sort(ends.begin(), ends.end());
  std::sort(minima.begin(), minima.end());
  ref->distinct_minima = 0;
  ref->minima.clear();
  for (size_t i = 0; i < minima.size(); ++i) {
    if (i > 0 && same(minima[i], minima[i - 1])) continue;
    ++ref->distinct_minima;
    if (static_cast<int>(ref->minima.size()) < kRecordedMinima) {
      int hits = 0;
      for (double e : ends) hits += same(e, minima[i]);
      ref->minima.push_back({minima[i], hits});
    }
  }
  ref->minima_spread = minima.empty() ? kNaN : minima.back() - minima.front();
  ref->best_hits = 0;
  if (!ends.empty()) {
    for (double e : ends) ref->best_hits += same(e, ends.front());
  }
}

Reference best_of_starts(const AnyProblem& problem, const std::vector<std::vector<double>>& starts,
                         double objective_scale, double floor) {
  Reference best;
  std::vector<double> objectives;
  std::vector<bool> converged;
  for (const auto& start : starts) {
    // Zero to rounding is the global minimum of a sum of squares: nothing left to find.
    if (best.objective <= kZeroObjective * floor) break;
    const LocalMinimum m = local_minimum(problem, start, 100);
    const double objective = objective_scale * m.squared_norm;
    ++best.starts;
    objectives.push_back(objective);
    converged.push_back(m.converged);
    if (!std::isfinite(objective)) continue;
    if (!(objective >= best.objective)) {
      best.objective = objective;
      best.x = m.x;
    }
  }
  record_minima(objectives, converged, floor, &best);
  return best;
}

// A verdict against a search's best minimum that only one start reached says so: kinbench
// found it, but a neighbour as narrow may have escaped every start.
std::string single_start_note(const Reference& ref) {
  if (!ref.single_start()) return "";
  return "the reference was reached by 1 of " + std::to_string(ref.starts) +
         " starts of its search (a narrow basin: one as narrow may have been missed)";
}

void assess(const VerdictContext& c, Judgement j, Outcome* out) {
  const Reference& ref = *c.reference;
  j.note = j.note.empty() ? single_start_note(ref)
                          : j.note + (ref.single_start() ? "; " + single_start_note(ref) : "");
  out->objective = j.objective;
  for (auto& [key, value] : j.solution.items()) out->solution[key] = std::move(value);
  const double gap = objective_gap(j.objective, ref.objective, c.floor);
  out->objective_floor = c.floor;
  const bool feasible = j.infeasible.empty();
  out->metrics.reserve(out->metrics.size() + 2 + j.metrics.size());
  out->metrics.insert(out->metrics.begin(),
                      {{"objective_gap", gap}, {"feasible", feasible ? 1.0 : 0.0}});
  out->metrics.insert(out->metrics.end(), std::make_move_iterator(j.metrics.begin()),
                      std::make_move_iterator(j.metrics.end()));
  SolveResult& r = out->result;
  if (r.status != Status::kOk) {
    // The solver stopped by a limit or gave up: that stays its status. Only a fact kinbench
    // checked is added.
    if (feasible && gap <= c.target_gap) {
      append(&r.reason, "kinbench: the answer reaches the reference nonetheless (objective gap " +
                            short_number(gap) + ")");
    }
    return;
  }
  if (!feasible) {
    r.status = Status::kWrongSolution;
    r.reason = "infeasible: " + j.infeasible;
    return;
  }
  if (!std::isfinite(j.objective) || !std::isfinite(ref.objective)) {
    r.status = Status::kWrongSolution;
    r.reason = std::isfinite(j.objective) ? "the instance has no finite reference to judge by"
                                          : "the answer's objective is not finite";
    return;
  }
  r.reason.clear();
  if (gap <= c.target_gap) {
    if (gap < -c.target_gap && !ref.certified) {
      append(&r.reason, "improved the reference: objective " + short_number(j.objective) +
                            " below the " + reference_text(ref));
    } else if (gap < -c.target_gap) {
      // Below a proven optimum: possible only by what the feasibility tolerance allows.
      append(&r.reason, "objective " + short_number(j.objective) + " below the " +
                            reference_text(ref) +
                            ": the answer is feasible only to the feasibility tolerance");
    }
    append(&r.reason, j.note);
    return;
  }
  // Above the target: in the reference's basin (stopped short, or approximate by design), or
  // somewhere else? A local polish from the answer tells.
  double polished = kNaN, distance = kNaN;
  bool polish_converged = false;
  if (j.polish_x.empty() && c.make_polish_x) j.polish_x = c.make_polish_x();
  const std::unique_ptr<AnyProblem> polish =
      c.make_polish && !j.polish_x.empty() ? c.make_polish() : nullptr;
  if (polish) {
    const LocalMinimum m = local_minimum(*polish, j.polish_x, kPolishIterations);
    polished = c.objective_scale * m.squared_norm;
    polish_converged = m.converged;
    distance = (Eigen::Map<const Eigen::VectorXd>(m.x.data(), m.x.size()) -
                Eigen::Map<const Eigen::VectorXd>(j.polish_x.data(), j.polish_x.size()))
                   .norm();
  }
  const double polished_gap = objective_gap(polished, ref.objective, c.floor);
  const std::string where = "objective " + short_number(j.objective) + ", " + reference_text(ref);
  // Descending to the reference (or below it) makes an answer inaccurate only when it is near:
  // within the basin distance (kBasinDistance unless the problem sets its own) of the polished
  // point in the polish formulation's normalised parameters, or within kBasinGap in objective. A
  // solution of another assembly mode, from which a descent happens to lead to the optimum, is not
  // an answer that stopped short.
  const bool near = distance <= c.basin_distance || gap <= kBasinGap;
  const bool below = polished_gap < -c.target_gap && !ref.certified;
  const bool reaches = below || polished_gap <= std::max(c.target_gap, 1e-9);
  // The reason names the test that decided: near by distance or by objective, or far by both.
  const std::string distance_text = short_number(distance) + " of the data's size";
  const std::string basin = short_number(c.basin_distance);
  const std::string basin_gap = short_number(kBasinGap);
  if (reaches && near) {
    r.status = Status::kInaccurate;
    r.reason = "objective gap " + short_number(gap) + " > target " + short_number(c.target_gap) +
               ": " + where + "; a local polish from the answer " +
               (below ? "goes below the reference, to " + short_number(polished)
                      : std::string("reaches the reference")) +
               (distance <= c.basin_distance
                    ? " (near it: " + distance_text + " away, within " + basin + ")"
                    : " (near it: objective gap within " + basin_gap + ")");
  } else if (reaches) {
    r.status = Status::kWrongSolution;
    r.reason = "far from the reference (" + distance_text + " away, beyond " + basin +
               ", and objective gap " + short_number(gap) + ", beyond " + basin_gap +
               "): " + where + "; a local polish from it descends to " +
               (below ? short_number(polished) : std::string("the reference"));
  } else if (std::isfinite(polished)) {
    r.status = Status::kWrongSolution;
    // At a local minimum the polish stays where it is (to the target); otherwise the answer
    // is not a minimum at all and the polish descends to one that is not the reference either.
    const bool stays = objective_gap(polished, j.objective, c.floor) >= -c.target_gap;
    // A zero gradient is not yet a minimum (a saddle, or a kink of the objective where a
    // residual is not differentiable): polishes from just beside the answer must not descend.
    const double beside = stays && polish_converged ? lowest_beside(c, *polish, j.polish_x) : kNaN;
    if (polish_converged && stays &&
        !(objective_gap(beside, j.objective, c.floor) < -c.target_gap)) {
      r.reason = "local minimum: " + where;
    } else if (polish_converged && stays) {
      r.reason = "not at a minimum (a saddle or a kink of the objective): " + where +
                 "; a local polish from beside it descends to " + short_number(beside);
    } else {
      r.reason = "not at a minimum: " + where + "; a local polish from it ends at " +
                 short_number(polished) + ", still above the reference";
    }
  } else {
    r.status = Status::kWrongSolution;
    r.reason = "objective gap " + short_number(gap) + " > target " + short_number(c.target_gap) +
               ": " + where;
  }
  append(&r.reason, j.note);
}

}  // namespace kinbench
