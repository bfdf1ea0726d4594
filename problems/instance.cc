#include "problems/instance.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <set>

namespace kinbench {

std::string describe_range(const GeneratorParam& p) {
  const std::string times = p.relative_to.empty() ? "" : "·" + p.relative_to;
  return std::string(p.integer ? "an integer" : "a number") + " in " + (p.min_open ? "(" : "[") +
         shortest_text(p.min) + (p.min == 0.0 ? "" : times) + ", " + shortest_text(p.max) + times +
         (p.max_open ? ")" : "]");
}

nlohmann::json checked_generator_params(const ProblemEntry& entry, const nlohmann::json& params) {
  if (!params.is_object()) throw InputError("generator parameters must be an object");
  std::string known;
  for (const auto& p : entry.generator_params) known += (known.empty() ? "" : ", ") + p.name;
  for (const auto& item : params.items()) {
    const std::string key = item.key();
    if (std::none_of(entry.generator_params.begin(), entry.generator_params.end(),
                     [&](const GeneratorParam& p) { return p.name == key; })) {
      throw InputError("unknown generator parameter '" + key + "' of " + entry.name +
                       " (known: " + known + ")");
    }
  }
  nlohmann::json out = nlohmann::json::object();
  for (const auto& p : entry.generator_params) {
    out[p.name] = params.contains(p.name) ? read_finite(params[p.name], p.name) : p.fallback;
  }
  // Absolute ranges first, so a relative bound is never computed from an invalid unit.
  std::vector<const GeneratorParam*> order;
  for (const auto& p : entry.generator_params) {
    if (p.relative_to.empty()) order.push_back(&p);
  }
  for (const auto& p : entry.generator_params) {
    if (!p.relative_to.empty()) order.push_back(&p);
  }
  for (const GeneratorParam* param : order) {
    const GeneratorParam& p = *param;
    const double v = out[p.name].get<double>();
    double unit = 1.0;
    if (!p.relative_to.empty()) unit = out.at(p.relative_to).get<double>();
    const double lo = p.min * unit, hi = p.max * unit;
    const bool in = (p.min_open ? v > lo : v >= lo) && (p.max_open ? v < hi : v <= hi) &&
                    (!p.integer || v == std::floor(v));
    if (!in) {
      std::string with;
      if (!p.relative_to.empty()) with = " (" + p.relative_to + " = " + shortest_text(unit) + ")";
      throw InputError(p.name + " must be " + describe_range(p) + with + ", not " +
                       shortest_text(v));
    }
  }
  return out;
}

nlohmann::json generate_instance(const ProblemEntry& entry, const nlohmann::json& params) {
  return entry.generate(checked_generator_params(entry, params));
}

std::vector<nlohmann::json> generate_trajectory_instances(const ProblemEntry& entry,
                                                          const nlohmann::json& params, int steps) {
  if (!entry.generate_trajectory) throw InputError(entry.name + " has no trajectories");
  return entry.generate_trajectory(checked_generator_params(entry, params), steps);
}

nlohmann::json parse_json_strict(const std::string& text) {
  std::vector<std::set<std::string>> keys;  // of the objects being parsed, outermost first
  const nlohmann::json::parser_callback_t check = [&](int, nlohmann::json::parse_event_t event,
                                                      nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (event == E::object_start) {
      keys.emplace_back();
    } else if (event == E::object_end) {
      if (!keys.empty()) keys.pop_back();
    } else if (event == E::key && !keys.empty()) {
      const std::string key = parsed.get<std::string>();
      if (!keys.back().insert(key).second) {
        throw InputError("the key \"" + key + "\" appears twice in one object");
      }
    }
    return true;
  };
  return nlohmann::json::parse(text, check);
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
