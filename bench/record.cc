#include "bench/record.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace kinbench {
namespace {

// A real as JSON: null for NaN and ±inf (no value), −0 as 0 (one value, one text).
nlohmann::ordered_json real(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v + 0.0) : nlohmann::ordered_json(nullptr);
}

// Every sample in its shortest round-trip text, ';'-separated ("" for none).
std::string sample_list(const std::vector<double>& samples) {
  std::string text;
  for (double v : samples) {
    if (!text.empty()) text += ';';
    text += std::isfinite(v) ? shortest_text(v + 0.0) : std::string("nan");
  }
  return text;
}

}  // namespace

double quantile(const std::vector<double>& sorted, double q) {
  if (sorted.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double at = q * static_cast<double>(sorted.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (at - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
}

nlohmann::ordered_json row_record(const std::string& suite, const RowId& id,
                                  const RowTiming& timing, const Outcome& o) {
  const SolveResult& r = o.result;
  const Reference* ref = o.reference.get();
  nlohmann::ordered_json j;
  j["suite"] = suite;
  j["problem"] = id.problem;
  j["instance"] = id.instance;
  j["formulation"] = id.formulation;
  j["solver"] = id.solver;
  j["solver_options"] = id.solver_options;
  j["trial"] = id.trial;
  j["seed"] = id.seed;
  j["noise"] = id.noise;
  j["init"] = id.init;
  j["status"] = std::string(to_string(r.status));
  j["reason"] = r.reason;
  j["raw_status"] = r.raw_status;
  j["iterations"] = r.iterations;
  j["evaluations"] = r.evaluations;
  j["jacobian_evaluations"] = r.jacobian_evaluations;
  j["setup_time_s"] = real(r.setup_time_s);
  j["solve_time_s"] = real(r.solve_time_s);
  std::vector<double> sorted = timing.samples;
  std::sort(sorted.begin(), sorted.end());
  j["solve_time_min_s"] = real(quantile(sorted, 0.0));
  j["solve_time_q1_s"] = real(quantile(sorted, 0.25));
  j["solve_time_q3_s"] = real(quantile(sorted, 0.75));
  j["solve_time_max_s"] = real(quantile(sorted, 1.0));
  j["solve_times_s"] = sample_list(timing.samples);
  j["repeats"] = static_cast<int>(timing.samples.size());
  j["objective"] = real(o.objective);
  j["reference_objective"] = ref ? real(ref->objective) : nullptr;
  j["reference_certified"] = ref ? nlohmann::ordered_json(ref->certified) : nullptr;
  j["reference_hits"] =
      ref && ref->best_hits > 0 ? nlohmann::ordered_json(ref->best_hits) : nullptr;
  j["objective_floor"] = real(o.objective_floor);
  j["target_gap"] = real(timing.settings.target_gap);
  j["time_limit_s"] = real(timing.settings.time_limit_s);
  j["max_iterations"] = timing.settings.max_iterations;
  return j;
}

const std::vector<std::string>& row_record_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> out;
    const nlohmann::ordered_json record = row_record("", RowId{}, RowTiming{}, Outcome{});
    for (const auto& [key, value] : record.items()) out.push_back(key);
    return out;
  }();
  return keys;
}

}  // namespace kinbench
