#include "problems/instance.h"

#include <array>
#include <cmath>

#include "solvers/registry.h"

namespace kinbench {

SolveResult run_backend(std::string_view solver, const AnyProblem& problem,
                        const SolveOptions& options) {
  const SolverEntry* entry = find_solver(solver);
  if (entry == nullptr) {
    SolveResult result;
    result.status = Status::kError;
    result.reason = "no solver named '" + std::string(solver) + "'";
    return result;
  }
  const auto backend = entry->make();
  if (auto why = backend->unsupported_reason(problem.traits()); !why.empty()) return skipped(why);
  // A backend's exception is a result (status error), not the end of the run.
  try {
    return backend->solve(problem, options);
  } catch (const std::exception& e) {
    SolveResult result;
    result.status = Status::kError;
    result.reason = std::string("the backend threw: ") + e.what();
    result.raw_status = "exception";
    return result;
  }
}

double read_finite(const nlohmann::json& value, const std::string& what) {
  if (!value.is_number()) {
    throw InputError(what + " is not a number (found " + std::string(value.type_name()) + ")");
  }
  const double v = value.get<double>();
  if (!std::isfinite(v)) throw InputError(what + " is not finite (overflow, Inf or NaN)");
  return v;
}

std::vector<std::array<double, 3>> read_points(const nlohmann::json& doc, const std::string& key) {
  if (!doc.contains(key)) throw InputError("missing key \"" + key + "\"");
  const auto& list = doc.at(key);
  if (!list.is_array()) throw InputError("\"" + key + "\" is not an array of [x, y, z] points");
  std::vector<std::array<double, 3>> points;
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string where = "\"" + key + "\"[" + std::to_string(i) + "]";
    if (!list[i].is_array() || list[i].size() != 3) {
      throw InputError(where + " is not a point [x, y, z]");
    }
    std::array<double, 3> p{};
    for (int k = 0; k < 3; ++k)
      p[k] = read_finite(list[i][k], where + "[" + std::to_string(k) + "]");
    points.push_back(p);
  }
  return points;
}

Eigen::Vector3d read_vector3(const nlohmann::json& obj, const std::string& key,
                             const std::string& where) {
  const std::string what = where + ".\"" + key + "\"";
  if (!obj.contains(key) || !obj[key].is_array() || obj[key].size() != 3) {
    throw InputError(what + " is not a 3-vector");
  }
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v(i) = read_finite(obj[key][i], what + " entry");
  return v;
}

InstanceHeader read_header(const nlohmann::json& doc, const std::string& problem) {
  if (!doc.is_object()) throw InputError("the instance is not a JSON object");
  if (doc.contains("problem") && doc.at("problem") != problem) {
    throw InputError("\"problem\" is " + doc.at("problem").dump() + ", expected \"" + problem +
                     "\"");
  }
  return {doc.value("name", std::string("unnamed")), doc.value("source", std::string())};
}

nlohmann::json header_json(const std::string& problem, const std::string& name,
                           const std::string& source) {
  nlohmann::json doc;
  doc["problem"] = problem;
  doc["name"] = name;
  if (!source.empty()) doc["source"] = source;
  return doc;
}

nlohmann::json vector_json(const Eigen::Vector3d& v) { return {v(0), v(1), v(2)}; }

nlohmann::json points_json(const Eigen::Ref<const Eigen::Matrix3Xd>& points) {
  auto list = nlohmann::json::array();
  for (Eigen::Index i = 0; i < points.cols(); ++i) list.push_back(vector_json(points.col(i)));
  return list;
}

}  // namespace kinbench
