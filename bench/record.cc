#include "bench/record.h"

#include <cmath>

namespace kinbench {
namespace {

// A real as JSON: null for NaN and ±inf (no value), −0 as 0 (one value, one text).
nlohmann::ordered_json real(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v + 0.0) : nlohmann::ordered_json(nullptr);
}

}  // namespace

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
  j["solve_time_min_s"] = real(timing.solve_time_min_s);
  j["repeats"] = timing.repeats;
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
