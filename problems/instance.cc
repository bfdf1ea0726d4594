#include "problems/instance.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <map>
#include <set>

namespace kinbench {

std::string describe_range(const GeneratorParam& p) {
  const std::string times = p.relative_to.empty() ? "" : "·" + p.relative_to;
  return std::string(p.integer ? "an integer" : "a number") + " in " + (p.min_open ? "(" : "[") +
         shortest_text(p.min) + (p.min == 0.0 ? "" : times) + ", " + shortest_text(p.max) + times +
         (p.max_open ? ")" : "]");
}

namespace {

void check_known(const ProblemEntry& entry, const std::string& key) {
  if (std::any_of(entry.generator_params.begin(), entry.generator_params.end(),
                  [&](const GeneratorParam& p) { return p.name == key; })) {
    return;
  }
  std::string known;
  for (const auto& p : entry.generator_params) known += (known.empty() ? "" : ", ") + p.name;
  throw InputError("unknown generator parameter '" + excerpt(key) + "' of " + entry.name +
                   " (known: " + known + ")");
}

}  // namespace

nlohmann::json checked_generator_params(const ProblemEntry& entry, const nlohmann::json& params) {
  if (!params.is_object()) throw InputError("generator parameters must be an object");
  for (const auto& item : params.items()) check_known(entry, item.key());
  nlohmann::json out = nlohmann::json::object();
  for (const auto& p : entry.generator_params) {
    // −0 is 0: one value, one key, one written text ("0", never "-0").
    out[p.name] =
        params.contains(p.name) ? read_finite(params[p.name], p.name) + 0.0 : p.fallback + 0.0;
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

void check_generator_grid(const ProblemEntry& entry, const GeneratorGrid& grid) {
  // The values of each parameter: its list, or its fallback when the grid does not set it.
  std::map<std::string, std::vector<double>> values;
  for (const auto& p : entry.generator_params) values[p.name] = {p.fallback};
  for (const auto& [key, list] : grid) {
    check_known(entry, key);
    if (list.empty()) throw InputError("'" + excerpt(key) + "' is an empty list");
    values[key] = list;
  }
  const auto check = [&](const nlohmann::json& point) {
    try {
      (void)checked_generator_params(entry, point);
    } catch (const InputError& e) {
      std::string at;  // the grid's own keys at this point
      for (const auto& [key, list] : grid) {
        (at += at.empty() ? "" : ", ") += key + " = " + shortest_text(point[key].get<double>());
      }
      throw InputError((at.empty() ? std::string() : "at " + at + ": ") + e.what());
    }
  };
  nlohmann::json base = nlohmann::json::object();
  for (const auto& [key, list] : values) base[key] = list.front();
  // Every value of every parameter, the others at their first values: each range, and each
  // relative bound against the first value of its unit.
  for (const auto& [key, list] : values) {
    for (double v : list) {
      nlohmann::json point = base;
      point[key] = v;
      check(point);
    }
  }
  // A relative bound is linear in its unit (lo·unit <= v <= hi·unit), so the units for which a
  // value passes form an interval: it passes for every unit of the list when it passes for the
  // smallest and the largest. These points and the ones above are points of the grid, so an
  // error names a real one, and every pair (value, unit) of the grid is covered.
  for (const auto& p : entry.generator_params) {
    if (p.relative_to.empty() || !values.count(p.relative_to)) continue;
    const auto& units = values[p.relative_to];
    const auto [lo, hi] = std::minmax_element(units.begin(), units.end());
    for (double v : values[p.name]) {
      for (double unit : {*lo, *hi}) {
        nlohmann::json point = base;
        point[p.name] = v;
        point[p.relative_to] = unit;
        check(point);
      }
    }
  }
}

nlohmann::json generate_instance(const ProblemEntry& entry, const nlohmann::json& params) {
  return entry.generate(checked_generator_params(entry, params));
}

std::vector<nlohmann::json> generate_trajectory_instances(const ProblemEntry& entry,
                                                          const nlohmann::json& params, int steps) {
  if (!entry.generate_trajectory) throw InputError(entry.name + " has no trajectories");
  return entry.generate_trajectory(checked_generator_params(entry, params), steps);
}

namespace {

// nlohmann's message, its quoted token ("last read: '...'", "parsing '...'") cut to an
// excerpt: an unterminated 3 MB string is otherwise echoed whole.
std::string bounded_json_message(const std::string& what) {
  for (const char* marker : {"last read: '", "parsing '"}) {
    const auto at = what.find(marker);
    if (at == std::string::npos) continue;
    const auto from = at + std::string(marker).size();
    const auto to = what.rfind('\'');
    if (to == std::string::npos || to < from) return excerpt(what, 400);
    return what.substr(0, from) + excerpt(std::string_view(what).substr(from, to - from)) +
           what.substr(to);
  }
  return excerpt(what, 400);
}

}  // namespace

nlohmann::json parse_json_strict(const std::string& text) {
  std::vector<std::set<std::string>> keys;  // of the objects being parsed, outermost first
  int depth = 0;                            // of the arrays and objects being parsed
  const nlohmann::json::parser_callback_t check = [&](int, nlohmann::json::parse_event_t event,
                                                      nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (event == E::object_start || event == E::array_start) {
      // Before anything deeper is built: nlohmann's parser is iterative, but copying, comparing
      // and printing a value recurse, and 100,000 levels overflow the stack.
      if (++depth > kMaxJsonDepth) {
        throw InputError("malformed JSON: nested deeper than " + std::to_string(kMaxJsonDepth) +
                         " arrays and objects");
      }
    } else if (event == E::object_end || event == E::array_end) {
      --depth;
    }
    if (event == E::object_start) {
      keys.emplace_back();
    } else if (event == E::object_end) {
      if (!keys.empty()) keys.pop_back();
    } else if (event == E::key && !keys.empty()) {
      const std::string key = parsed.get<std::string>();
      if (!keys.back().insert(key).second) {
        throw InputError("the key \"" + excerpt(key) + "\" appears twice in one object");
      }
    }
    return true;
  };
  try {
    return nlohmann::json::parse(text, check);
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for numbers beyond double (1e400).
    throw InputError("malformed JSON: " + bounded_json_message(e.what()));
  }
}

std::unique_ptr<Instance> read_instance(const ProblemEntry& entry, const std::string& text,
                                        const nlohmann::json& overrides) {
  nlohmann::json doc = parse_json_strict(text);
  if (overrides.is_object() && doc.is_object()) doc.update(overrides);
  try {
    return entry.from_json(doc);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(std::string("unexpected JSON structure: ") + e.what());
  }
}

const NamedItem* find_direct_solver(const ProblemEntry& entry, const std::string& name) {
  for (const auto& d : entry.direct_solvers) {
    if (d.name == name) return &d;
  }
  return nullptr;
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
    const auto& given = doc.at("problem");
    throw InputError("\"problem\" is " +
                     (given.is_string() ? "\"" + excerpt(given.get<std::string>()) + "\""
                                        : excerpt(given.dump())) +
                     ", expected \"" + problem + "\"");
  }
  InstanceHeader header{"unnamed", ""};
  if (doc.contains("name")) {
    if (!doc.at("name").is_string()) throw InputError("\"name\" is not a string");
    header.name = doc.at("name").get<std::string>();
    // The rows' instance column and part of their key: never empty, no control characters.
    if (const std::string fault = name_fault(header.name); !fault.empty()) {
      throw InputError("\"name\" " + fault);
    }
  }
  if (doc.contains("source")) {
    if (!doc.at("source").is_string()) throw InputError("\"source\" is not a string");
    header.source = doc.at("source").get<std::string>();
  }
  return header;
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
