#include "bench/suite.h"

#include <fnmatch.h>
#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "bench/io.h"
#include "bench/solve.h"
#include "solvers/registry.h"

namespace kinbench {
namespace fs = std::filesystem;
namespace {

std::string read_file(const std::string& path) {
  try {
    return read_regular_file(path, max_input_bytes());
  } catch (const IoError& e) {
    throw SuiteError(e.what());
  }
}

void check_keys(const nlohmann::json& table, const std::set<std::string>& known,
                const std::string& where) {
  for (const auto& [key, value] : table.items()) {
    if (!known.count(key)) {
      std::string list;
      for (const auto& k : known) (list += list.empty() ? "" : ", ") += k;
      throw SuiteError(where + ": unknown key '" + excerpt(key) + "' (known: " + list + ")");
    }
  }
}

// A string or a list of strings: none empty, none twice, and a list not empty (an empty list
// is not the default: `solvers = []` asks for no solver, not for all of them).
std::vector<std::string> string_list(const nlohmann::json& table, const std::string& key,
                                     const std::string& where) {
  if (!table.contains(key)) return {};
  const auto& v = table.at(key);
  if (!v.is_string() && !v.is_array()) {
    throw SuiteError(where + ": '" + key + "' is not a string or a list");
  }
  if (v.is_array() && v.empty()) throw SuiteError(where + ": '" + key + "' is an empty list");
  std::vector<std::string> out;
  for (const auto& item : v.is_array() ? v : nlohmann::json::array({v})) {
    if (!item.is_string()) throw SuiteError(where + ": '" + key + "' holds a non-string");
    const std::string text = item.get<std::string>();
    if (text.empty()) throw SuiteError(where + ": '" + key + "' holds an empty string");
    if (std::find(out.begin(), out.end(), text) != out.end()) {
      throw SuiteError(where + ": '" + key + "' lists '" + excerpt(text) + "' twice");
    }
    out.push_back(text);
  }
  return out;
}

double number(const nlohmann::json& table, const std::string& key, double fallback, double lo,
              double hi, const std::string& where) {
  if (!table.contains(key)) return fallback;
  const auto& v = table.at(key);
  if (!v.is_number()) throw SuiteError(where + ": '" + key + "' is not a number");
  const double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi) {
    throw SuiteError(where + ": '" + key + "' = " + shortest_text(x) + " is outside [" +
                     shortest_text(lo) + ", " + shortest_text(hi) + "]");
  }
  return x;
}

int integer(const nlohmann::json& table, const std::string& key, int fallback, int lo, int hi,
            const std::string& where) {
  const double x = number(table, key, fallback, lo, hi, where);
  if (x != std::floor(x)) throw SuiteError(where + ": '" + key + "' is not an integer");
  return static_cast<int>(x);
}

// The repeats, time_limit_s, max_iterations and target_gap a suite or a group sets, each
// checked in its range (docs/suites.md).
RowSettingsLayer read_settings(const nlohmann::json& table, const std::string& where) {
  RowSettingsLayer l;
  if (table.contains("repeats")) l.repeats = integer(table, "repeats", 0, 1, 1000, where);
  if (table.contains("time_limit_s")) {
    l.time_limit_s = number(table, "time_limit_s", 0.0, 1e-3, 86400, where);
  }
  if (table.contains("max_iterations")) {
    l.max_iterations = integer(table, "max_iterations", 0, 1, 10000000, where);
  }
  if (table.contains("target_gap")) {
    l.target_gap = number(table, "target_gap", 0.0, 1e-15, 1e3, where);
  }
  return l;
}

// The problem's solvers, direct ones first, in their registry order.
std::vector<std::string> all_solvers(const ProblemEntry& entry) {
  std::vector<std::string> out;
  for (const auto& d : entry.direct_solvers) out.push_back(d.name);
  for (const auto& s : solver_registry()) out.push_back(s.name);
  return out;
}

bool glob_match(const std::string& pattern, const std::string& name) {
  return fnmatch(pattern.c_str(), name.c_str(), 0) == 0;
}

// Files matching `pattern` (wildcards in the last component only), sorted.
std::vector<std::string> resolve_files(const std::string& pattern, const std::string& base_dir,
                                       const std::string& where) {
  fs::path p(pattern);
  if (p.is_relative()) p = fs::path(base_dir) / p;
  const fs::path dir = p.parent_path(), leaf = p.filename();
  std::vector<std::string> out;
  const bool wild = leaf.string().find_first_of("*?[") != std::string::npos;
  if (!wild) {
    if (!fs::is_regular_file(p)) throw SuiteError(where + ": no file " + excerpt(p.string(), 400));
    return {p.lexically_normal().string()};
  }
  if (!fs::is_directory(dir)) {
    throw SuiteError(where + ": no file matches " + excerpt(p.string(), 400));
  }
  std::error_code ec;
  for (const auto& f : fs::directory_iterator(dir, ec)) {
    if (f.is_regular_file() && glob_match(leaf.string(), f.path().filename().string())) {
      out.push_back(f.path().lexically_normal().string());
    }
  }
  if (ec) throw SuiteError(where + ": cannot list " + dir.string() + ": " + ec.message());
  if (out.empty()) throw SuiteError(where + ": no file matches " + excerpt(p.string(), 400));
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

std::vector<SolverConfig> group_solvers(const SuiteGroup& group, const ProblemEntry& entry) {
  std::vector<SolverConfig> out;
  for (const auto& name : all_solvers(entry)) {
    if (std::any_of(group.solvers.begin(), group.solvers.end(),
                    [&](const std::string& p) { return glob_match(p, name); })) {
      out.push_back({name, name, {}});
    }
    for (const auto& t : group.solver_tables) {
      if (t.name == name) out.push_back(t);
    }
  }
  return out;
}

std::string fnv1a64(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string RowId::key() const {
  const char sep = '\x1f';  // ASCII unit separator: in no name, number or kind
  return problem + sep + instance + sep + formulation + sep + solver + sep + solver_options + sep +
         std::to_string(trial) + sep + seed + sep + noise + sep + init;
}

nlohmann::json settings_json(const RowSettingsLayer& layer) {
  nlohmann::json j = nlohmann::json::object();
  if (layer.repeats) j["repeats"] = *layer.repeats;
  if (layer.time_limit_s) j["time_limit_s"] = *layer.time_limit_s;
  if (layer.max_iterations) j["max_iterations"] = *layer.max_iterations;
  if (layer.target_gap) j["target_gap"] = *layer.target_gap;
  return j;
}

nlohmann::json settings_json(const RowSettings& s) {
  return {{"repeats", s.repeats},
          {"time_limit_s", s.time_limit_s},
          {"max_iterations", s.max_iterations},
          {"target_gap", s.target_gap}};
}

RowSettings job_settings(const Suite& suite, const SuiteGroup& group) {
  return suite.overrides.over(group.settings).over(suite.settings);
}

nlohmann::json SuiteFilters::to_json() const {
  nlohmann::json j = nlohmann::json::object();
  if (!problems.empty()) j["problem"] = problems;
  if (!solvers.empty()) j["solver"] = solvers;
  if (!instances.empty()) j["instance"] = instances;
  return j;
}

void apply_filters(Suite* suite, const SuiteFilters& filters) {
  if (filters.empty()) return;
  suite->filters = filters;
  suite->hash = "fnv1a64:" + fnv1a64(suite->hash + "\n# filters " + filters.to_json().dump());
}

Suite read_suite(const std::string& name_or_path, const std::string& suites_dir,
                 const SuiteOverrides& overrides) {
  std::string path = name_or_path;
  if (name_or_path.find('/') == std::string::npos && fs::path(name_or_path).extension().empty()) {
    for (const char* ext : {".toml", ".json"}) {
      const fs::path candidate = fs::path(suites_dir) / (name_or_path + ext);
      if (fs::is_regular_file(candidate)) {
        path = candidate.string();
        break;
      }
    }
  }
  const std::string text = read_file(path);
  nlohmann::json doc;
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".toml") {
    try {
      const toml::table table = toml::parse(text, path);
      std::stringstream json;
      json << toml::json_formatter{table};
      doc = parse_json_strict(json.str());
    } catch (const toml::parse_error& e) {
      const auto& where = e.source().begin;
      throw SuiteError(path + ":" + std::to_string(where.line) + ":" +
                       std::to_string(where.column) +
                       ": malformed TOML: " + excerpt(e.description(), 400));
    } catch (const InputError& e) {  // the converted text: nested deeper than kMaxJsonDepth
      std::string what = e.what();
      if (what.rfind("malformed JSON: ", 0) == 0) what = what.substr(16);
      throw SuiteError(path + ": malformed TOML: " + what);
    }
  } else if (ext == ".json") {
    try {
      doc = parse_json_strict(text);
    } catch (const InputError& e) {
      throw SuiteError(path + ": " + e.what());
    }
  } else {
    throw SuiteError(path + ": a suite is a .toml or .json file");
  }
  Suite suite = suite_from_json(doc, path, fs::path(path).parent_path().string(), overrides);
  suite.path = path;
  // The overrides decide rows as the file does: part of the suite's identity.
  suite.hash =
      "fnv1a64:" +
      fnv1a64(overrides.empty() ? text : text + "\n# overrides " + settings_json(overrides).dump());
  if (suite.name.empty()) suite.name = fs::path(path).stem().string();
  return suite;
}

namespace {

// A group's [group.generate] table: trials, seed, steps and a grid of generator parameters,
// each value checked against its range now (relative bounds are checked when generating).
void read_generate(const nlohmann::json& gen, const ProblemEntry& problem, const std::string& pat,
                   SuiteGroup& group) {
  const ProblemEntry* entry = &problem;
  const std::string gat = pat + ": generate";
  if (!gen.is_object()) throw SuiteError(gat + ": not a table");
  group.generated = true;
  group.trials = integer(gen, "trials", 1, 1, 100000, gat);
  group.steps = integer(gen, "steps", 0, 0, 100000, gat);
  if (group.steps > 0 && !entry->generate_trajectory) {
    throw SuiteError(gat + ": " + group.problem + " has no trajectories ('steps')");
  }
  // A grid value as a double, exactly: a JSON integer beyond 2^53 would silently round.
  const auto exact = [&](const nlohmann::json& v, const std::string& key) {
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      throw SuiteError(gat + ": '" + key + "' holds a value that is not a finite number");
    }
    const double x = v.get<double>() + 0.0;  // −0 is 0
    bool inexact = false;
    if (v.is_number_unsigned()) {
      inexact = !(x < 0x1p64) || static_cast<std::uint64_t>(x) != v.get<std::uint64_t>();
    } else if (v.is_number_integer()) {
      inexact = !(x < 0x1p63) || static_cast<std::int64_t>(x) != v.get<std::int64_t>();
    }
    if (inexact) {
      throw SuiteError(gat + ": '" + key + "' = " + v.dump() +
                       " is not exactly a double (integers beyond 2^53 are not)");
    }
    return x;
  };
  // The seed is the generator's own parameter: its range is checked with the grid below, by
  // the generator's checker, and the last trial's (seed + trials - 1) against the same range.
  const double seed = gen.contains("seed") ? exact(gen["seed"], "seed") : 1.0;
  for (const auto& item : gen.items()) {
    // (Not a structured binding: clang 14, which builds the fuzzer, cannot capture one.)
    const std::string key = item.key();
    const nlohmann::json& value = item.value();
    if (key == "trials" || key == "seed" || key == "steps") continue;
    const auto param = std::find_if(entry->generator_params.begin(), entry->generator_params.end(),
                                    [&](const GeneratorParam& p) { return p.name == key; });
    if (param == entry->generator_params.end()) {
      std::string list = "trials, seed";
      if (entry->generate_trajectory) list += ", steps";
      for (const auto& p : entry->generator_params) {
        if (p.name != "seed") list += ", " + p.name;
      }
      throw SuiteError(gat + ": unknown parameter '" + excerpt(key) + "' (known: " + list + ")");
    }
    std::vector<double> values;
    for (const auto& v : value.is_array() ? value : nlohmann::json::array({value})) {
      const double x = exact(v, key);
      // Values equal as numbers (−0 and 0, 1 and 1.0) would be two grid points of one instance.
      if (std::find(values.begin(), values.end(), x) != values.end()) {
        throw SuiteError(gat + ": '" + key + "' lists " + shortest_text(x) +
                         " twice (values equal as numbers are one grid point)");
      }
      values.push_back(x);
    }
    if (values.empty()) throw SuiteError(gat + ": '" + key + "' is an empty list");
    group.grid.emplace_back(key, values);
  }
  // Every grid point as a whole, with its own values of the related parameters (a noise
  // relative to a size in the same grid), and the first trial's seed.
  GeneratorGrid grid = group.grid;
  const auto seed_param =
      std::find_if(entry->generator_params.begin(), entry->generator_params.end(),
                   [](const GeneratorParam& p) { return p.name == "seed"; });
  if (seed_param != entry->generator_params.end()) {
    grid.emplace_back("seed", std::vector<double>{seed});
  } else if (gen.contains("seed")) {
    throw SuiteError(gat + ": " + group.problem + "'s generator takes no seed");
  }
  try {
    check_generator_grid(*entry, grid);
  } catch (const InputError& e) {
    throw SuiteError(gat + ": " + e.what());
  }
  group.seed = static_cast<std::uint64_t>(seed);
  // The last trial's seed too, in integers (9007199254740991 + 2 is no double: it would round
  // to 2^53, the seed of the trial before).
  const std::uint64_t last = group.seed + static_cast<std::uint64_t>(group.trials - 1);
  if (seed_param != entry->generator_params.end() &&
      !(static_cast<double>(last) <= seed_param->max &&
        static_cast<std::uint64_t>(static_cast<double>(last)) == last)) {
    throw SuiteError(gat + ": the last trial's seed, seed + trials - 1 = " + std::to_string(last) +
                     ", must be " + describe_range(*seed_param) + " too");
  }
}

// An option value of a solver table as text: strings as they are, integers in decimal, reals
// in shortest form, booleans as true/false.
std::string option_text(const nlohmann::json& v, const std::string& key, const std::string& at) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_number_integer()) return std::to_string(v.get<std::int64_t>());
  if (v.is_number_unsigned()) return std::to_string(v.get<std::uint64_t>());
  if (v.is_number_float()) return shortest_text(v.get<double>());
  throw SuiteError(at + ": option '" + excerpt(key) + "' is not a string, number or boolean");
}

// One solver table: { name = "ipopt", label = "ipopt:adaptive", options = { ... } }.
SolverConfig read_solver_table(const nlohmann::json& t, const ProblemEntry& entry,
                               const std::string& pat) {
  check_keys(t, {"name", "label", "options"}, pat + ": solver table");
  if (!t.contains("name") || !t["name"].is_string()) {
    throw SuiteError(pat + ": a solver table needs 'name' (a string)");
  }
  SolverConfig c;
  c.name = t["name"].get<std::string>();
  const std::string at = pat + ": solver '" + excerpt(c.name) + "'";
  if (find_direct_solver(entry, c.name) != nullptr) {
    throw SuiteError(at +
                     " is a direct method of the problem: it has no options (list it by name)");
  }
  const SolverEntry* backend = find_solver(c.name);
  if (backend == nullptr) {
    std::string list;
    for (const auto& s : solver_registry()) (list += list.empty() ? "" : ", ") += s.name;
    throw SuiteError(at + " is no backend (backends: " + list + ")");
  }
  c.label = c.name;
  if (t.contains("label")) {
    if (!t["label"].is_string()) throw SuiteError(at + ": 'label' is not a string");
    c.label = t["label"].get<std::string>();
    if (const std::string fault = name_fault(c.label); !fault.empty()) {
      throw SuiteError(at + ": 'label' " + fault);
    }
  }
  // The label says which backend ran: the name itself, or the name, ':' and a suffix, and no
  // other solver's name (a label "ipopt:lbfgs" on `ipopt` would read as the other backend).
  const bool well_formed =
      c.label == c.name || (c.label.size() > c.name.size() + 1 &&
                            c.label.compare(0, c.name.size() + 1, c.name + ":") == 0);
  if (!well_formed || c.label.find_first_of(",\"; \t\r\n*?[") != std::string::npos) {
    throw SuiteError(at + ": label '" + excerpt(c.label) + "' is not '" + c.name + "' or '" +
                     c.name + ":<suffix>' without spaces, commas, quotes or wildcards");
  }
  for (const auto& other : all_solvers(entry)) {
    if (other != c.name && other == c.label) {
      throw SuiteError(at + ": label '" + c.label + "' is another solver's name");
    }
  }
  if (t.contains("options")) {
    if (!t["options"].is_object()) throw SuiteError(at + ": 'options' is not a table");
    for (const auto& [key, value] : t["options"].items()) {
      c.options[key] = option_text(value, key, at);
    }
  }
  if (auto why = check_solver_options(entry, c.name, &c.options); !why.empty()) {
    throw SuiteError(pat + ": " + why);
  }
  // The rows' solver column must tell a configuration from the backend's defaults.
  if (!c.options.empty() && c.label == c.name) {
    throw SuiteError(at + ": a table with options needs a 'label' ('" + c.name + ":<suffix>')");
  }
  return c;
}

// The group's `solvers`: names and globs over the problem's solvers, and solver tables.
void read_solvers(const nlohmann::json& g, const ProblemEntry& entry, const std::string& pat,
                  SuiteGroup* group) {
  const auto known = all_solvers(entry);
  if (g.contains("solvers")) {
    const auto& v = g.at("solvers");
    // An empty list asks for no solver: an error, not the default of all of them.
    if (v.is_array() && v.empty()) throw SuiteError(pat + ": 'solvers' is an empty list");
    const nlohmann::json items = v.is_array() ? v : nlohmann::json::array({v});
    for (const auto& item : items) {
      if (item.is_object()) {
        group->solver_tables.push_back(read_solver_table(item, entry, pat));
        continue;
      }
      if (!item.is_string()) {
        throw SuiteError(pat + ": 'solvers' holds something that is not a name or a table");
      }
      const std::string s = item.get<std::string>();
      if (s.empty()) throw SuiteError(pat + ": 'solvers' holds an empty string");
      if (std::find(group->solvers.begin(), group->solvers.end(), s) != group->solvers.end()) {
        throw SuiteError(pat + ": 'solvers' lists '" + excerpt(s) + "' twice");
      }
      if (std::none_of(known.begin(), known.end(),
                       [&](const std::string& n) { return glob_match(s, n); })) {
        std::string list;
        for (const auto& n : known) (list += list.empty() ? "" : ", ") += n;
        throw SuiteError(pat + ": solver '" + excerpt(s) + "' matches none of " + list);
      }
      group->solvers.push_back(s);
    }
  }
  if (group->solvers.empty() && group->solver_tables.empty()) group->solvers = {"*"};
  std::set<std::string> labels;
  for (const auto& c : group_solvers(*group, entry)) {
    if (!labels.insert(c.label).second) {
      throw SuiteError(pat + ": two solver entries are labelled '" + excerpt(c.label) +
                       "' (give each table its own 'label')");
    }
  }
}

// One [[group]] (the `index`-th, from 1): its problem, solvers, formulations, inits, sources.
SuiteGroup read_group(const nlohmann::json& g, int index, const std::string& where,
                      const std::string& base_dir, const Suite& suite,
                      const SuiteOverrides& overrides) {
  const std::string at = where + ": group " + std::to_string(index);
  if (!g.is_object()) throw SuiteError(at + ": not a table");
  check_keys(g,
             {"problem", "solvers", "formulations", "init", "files", "generate", "repeats",
              "time_limit_s", "max_iterations", "target_gap"},
             at);
  SuiteGroup group;
  if (!g.contains("problem") || !g["problem"].is_string()) {
    throw SuiteError(at + ": 'problem' (a string) is missing");
  }
  group.problem = g["problem"].get<std::string>();
  const ProblemEntry* entry = find_problem(group.problem);
  if (entry == nullptr) {
    throw SuiteError(at + ": unknown problem '" + excerpt(group.problem) + "'");
  }
  const std::string pat = at + " (" + group.problem + ")";
  read_solvers(g, *entry, pat, &group);
  group.formulations = string_list(g, "formulations", pat);
  for (const auto& f : group.formulations) {
    if (std::none_of(entry->formulations.begin(), entry->formulations.end(),
                     [&](const FormulationInfo& i) { return i.name == f; })) {
      throw SuiteError(pat + ": unknown formulation '" + excerpt(f) + "'");
    }
  }
  group.inits = string_list(g, "init", pat);
  if (group.inits.empty()) group.inits = {"default"};
  for (const auto& f : string_list(g, "files", pat)) {
    for (auto& file : resolve_files(f, base_dir, pat)) group.files.push_back(std::move(file));
  }
  group.settings = read_settings(g, pat);
  // A solver table's native options may tighten the group's bounds (after the command line's
  // overrides), never lift them (docs/backend-options.md, "Bounds"): refused here, before
  // anything runs.
  const RowSettings rows = overrides.over(group.settings).over(suite.settings);
  SolveOptions limits;
  limits.time_limit_s = rows.time_limit_s;
  limits.max_iterations = rows.max_iterations;
  for (const auto& c : group.solver_tables) {
    if (auto why = check_solver_limits(c.name, c.options, limits); !why.empty()) {
      throw SuiteError(pat + ": solver table '" + c.label + "': " + why);
    }
  }
  if (g.contains("generate")) read_generate(g["generate"], *entry, pat, group);
  if (group.files.empty() && !group.generated) {
    throw SuiteError(pat + ": neither 'files' nor 'generate'");
  }
  const bool previous =
      std::find(group.inits.begin(), group.inits.end(), "previous") != group.inits.end();
  if (previous && group.steps == 0) {
    throw SuiteError(pat + ": init 'previous' needs trajectories (generate.steps > 0)");
  }
  return group;
}

}  // namespace

Suite suite_from_json(const nlohmann::json& doc, const std::string& where,
                      const std::string& base_dir, const SuiteOverrides& overrides) {
  if (!doc.is_object()) throw SuiteError(where + ": a suite is a table (object)");
  check_keys(
      doc,
      {"name", "description", "repeats", "time_limit_s", "max_iterations", "target_gap", "group"},
      where);
  Suite suite;
  if (doc.contains("name")) {
    if (!doc["name"].is_string()) throw SuiteError(where + ": 'name' is not a string");
    suite.name = doc["name"].get<std::string>();
    // The rows' suite column, which merge keeps apart: never empty, no control characters.
    if (const std::string fault = name_fault(suite.name); !fault.empty()) {
      throw SuiteError(where + ": 'name' " + fault);
    }
  }
  if (doc.contains("description") && !doc["description"].is_string()) {
    throw SuiteError(where + ": 'description' is not a string");
  }
  suite.overrides = overrides;
  suite.settings = overrides.over(read_settings(doc, where)).over(RowSettings{});
  if (!doc.contains("group") || !doc["group"].is_array() || doc["group"].empty()) {
    throw SuiteError(where + ": no [[group]] (a suite needs at least one)");
  }
  int index = 0;
  for (const auto& g : doc["group"]) {
    suite.groups.push_back(read_group(g, ++index, where, base_dir, suite, overrides));
  }
  return suite;
}

std::vector<std::string> suite_metrics(const Suite& suite) {
  std::vector<std::string> out = verdict_metric_names();  // every problem's
  for (const auto& p : problem_registry()) {
    const bool used = std::any_of(suite.groups.begin(), suite.groups.end(),
                                  [&](const SuiteGroup& g) { return g.problem == p.name; });
    if (!used) continue;
    for (const auto& m : p.metrics) {
      if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(m);
    }
  }
  return out;
}

std::vector<std::string> suite_params(const Suite& suite) {
  std::vector<std::string> out;
  for (const auto& p : problem_registry()) {
    const bool used = std::any_of(suite.groups.begin(), suite.groups.end(),
                                  [&](const SuiteGroup& g) { return g.problem == p.name; });
    if (!used) continue;
    for (const auto& g : p.generator_params) {
      if (g.name == "seed" || g.name == "noise") continue;
      if (std::find(out.begin(), out.end(), g.name) == out.end()) out.push_back(g.name);
    }
  }
  return out;
}

namespace {

// One source of a group: one instance, or the steps of one trajectory.
struct Source {
  std::vector<std::shared_ptr<const Instance>> instances;
  std::vector<std::string> names;  // the rows' instance column
  int trial = 0;
  std::string seed, noise;
  bool trajectory = false;
  std::string input, hash;  // what it was read or generated from, and its content's hash
  nlohmann::json params;    // the generator's checked parameters; null for a file
};

std::shared_ptr<const Instance> build(const ProblemEntry& entry, const nlohmann::json& doc,
                                      const std::string& where) {
  try {
    return entry.from_json(doc);
  } catch (const InputError& e) {
    throw SuiteError(where + ": " + e.what());
  } catch (const nlohmann::json::exception& e) {
    throw SuiteError(where + ": unexpected JSON structure: " + e.what());
  }
}

void check_stop(const std::function<bool()>& stop) {
  if (stop && stop()) throw ExpansionStopped("the suite's expansion was stopped");
}

std::vector<Source> sources_of(const SuiteGroup& g, const ProblemEntry& entry,
                               const std::string& at, const std::function<bool()>& stop) {
  std::vector<Source> out;
  for (const auto& file : g.files) {
    check_stop(stop);
    const std::string text = read_file(file);
    Source s;
    s.input = "instance file " + file;
    s.hash = fnv1a64(text);
    try {
      s.instances.push_back(read_instance(entry, text));
    } catch (const InputError& e) {
      throw SuiteError(file + ": " + e.what());
    }
    s.names.push_back(s.instances.back()->name());
    out.push_back(std::move(s));
  }
  if (!g.generated) return out;
  // The grid's points in odometer order (the last key varies fastest).
  std::vector<size_t> at_index(g.grid.size(), 0);
  while (true) {
    nlohmann::json params = nlohmann::json::object();
    std::string label = g.steps > 0 ? "trajectory" : "synthetic";
    for (size_t k = 0; k < g.grid.size(); ++k) {
      const double v = g.grid[k].second[at_index[k]];
      params[g.grid[k].first] = v;
      // The noise is the row's noise column, not part of the instance's name.
      if (g.grid[k].first != "noise") label += ":" + g.grid[k].first + "=" + shortest_text(v);
    }
    for (int t = 0; t < g.trials; ++t) {
      check_stop(stop);
      Source s;
      s.trial = t;
      const std::uint64_t seed = g.seed + static_cast<std::uint64_t>(t);
      s.seed = std::to_string(seed);
      params["seed"] = static_cast<double>(seed);
      const std::string where = at + ": generate " + params.dump();
      s.input = at + ": the generated instances";
      try {
        s.params = checked_generator_params(entry, params);
      } catch (const InputError& e) {
        throw SuiteError(where + ": " + e.what());
      }
      // The noise column is the noise the instance was made with: the checked parameter (a
      // default the grid leaves out included), not the grid's text.
      if (s.params.is_object() && s.params.contains("noise") && s.params["noise"].is_number()) {
        s.noise = shortest_text(s.params["noise"].get<double>());
      }
      try {
        std::string docs;
        if (g.steps > 0) {
          s.trajectory = true;
          const auto steps = generate_trajectory_instances(entry, params, g.steps);
          for (size_t k = 0; k < steps.size(); ++k) {
            s.instances.push_back(build(entry, steps[k], where));
            s.names.push_back(label + ":step=" + std::to_string(k));
            docs += steps[k].dump();
          }
        } else {
          const nlohmann::json doc = generate_instance(entry, params);
          s.instances.push_back(build(entry, doc, where));
          s.names.push_back(label);
          docs = doc.dump();
        }
        s.hash = fnv1a64(docs);
      } catch (const InputError& e) {
        throw SuiteError(where + ": " + e.what());
      }
      out.push_back(std::move(s));
    }
    size_t k = g.grid.size();
    while (k > 0 && ++at_index[k - 1] == g.grid[k - 1].second.size()) at_index[--k] = 0;
    if (k == 0) break;
  }
  return out;
}

}  // namespace

SuiteSize suite_size(const Suite& suite) {
  SuiteSize size;
  for (const SuiteGroup& g : suite.groups) {
    const ProblemEntry& entry = *find_problem(g.problem);
    double grid = g.generated ? g.trials : 0.0;
    for (const auto& param : g.grid) grid *= static_cast<double>(param.second.size());
    const double sources = static_cast<double>(g.files.size()) + grid;
    size.instances += static_cast<double>(g.files.size()) + grid * std::max(1, g.steps);
    double runs = 0.0;  // jobs per source
    for (const auto& config : group_solvers(g, entry)) {
      const std::string& name = config.name;
      if (const NamedItem* direct = find_direct_solver(entry, name)) {
        runs += direct->uses_initial_guess() ? static_cast<double>(g.inits.size()) : 1.0;
        continue;
      }
      const auto backend = find_solver(name)->make();
      for (const auto& info : entry.formulations) {
        if (!g.formulations.empty() && std::find(g.formulations.begin(), g.formulations.end(),
                                                 info.name) == g.formulations.end()) {
          continue;
        }
        FormulationTraits traits;
        traits.has_equalities = info.has_equalities;
        if (backend->unsupported_reason(traits).empty()) {
          runs += static_cast<double>(g.inits.size());
        }
      }
    }
    size.jobs += sources * runs;
  }
  return size;
}

namespace {

// Refuses a suite of more jobs or instances than suite.max_jobs, counted before anything is
// built: a grid of 1e11 jobs is refused at once, not after it has filled the memory.
void check_size(const Suite& suite) {
  const SuiteSize size = suite_size(suite);
  if (size.jobs > static_cast<double>(suite.max_jobs) ||
      size.instances > static_cast<double>(suite.max_jobs)) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "expands to %.4g jobs on %.4g instances", size.jobs,
                  size.instances);
    throw SuiteError((suite.path.empty() ? std::string("the suite") : suite.path) + ": " + buf +
                     ", above the limit of " + std::to_string(suite.max_jobs) +
                     " (kinbench run --max-jobs N raises it)");
  }
}

// The command line's selection (SuiteFilters) and which of its globs selected something: each
// must (a typo is an error, not a smaller run).
struct Selection {
  const SuiteFilters& filters;
  std::vector<bool> problem_used, solver_used, instance_used;
  explicit Selection(const SuiteFilters& f)
      : filters(f),
        problem_used(f.problems.size()),
        solver_used(f.solvers.size()),
        instance_used(f.instances.size()) {}
  static bool selects(const std::vector<std::string>& globs, const std::string& name,
                      std::vector<bool>* used) {
    if (globs.empty()) return true;
    bool any = false;
    for (size_t i = 0; i < globs.size(); ++i) {
      if (glob_match(globs[i], name)) any = (*used)[i] = true;
    }
    return any;
  }
  bool problem(const std::string& name) { return selects(filters.problems, name, &problem_used); }
  bool solver(const std::string& label) { return selects(filters.solvers, label, &solver_used); }
  // A trajectory is selected whole, by any of its steps' names.
  bool source(const std::vector<std::string>& names) {
    if (filters.instances.empty()) return true;
    bool any = false;
    for (const auto& name : names) any = selects(filters.instances, name, &instance_used) || any;
    return any;
  }
  void check_all_used(const std::string& where, bool no_jobs) const {
    for (const auto& [flag, globs, used] :
         {std::tuple{"--problem", &filters.problems, &problem_used},
          std::tuple{"--solver", &filters.solvers, &solver_used},
          std::tuple{"--instance", &filters.instances, &instance_used}}) {
      for (size_t i = 0; i < globs->size(); ++i) {
        if (!(*used)[i]) {
          throw SuiteError(std::string(flag) + ": '" + excerpt((*globs)[i]) +
                           "' selects nothing of " + where +
                           (flag == std::string("--instance") || filters.problems.empty()
                                ? ""
                                : " (within the selected problems)"));
        }
      }
    }
    if (!filters.empty() && no_jobs) {
      throw SuiteError("--problem, --solver and --instance together select no row of " + where);
    }
  }
};

// The (formulation, init) pairs one solver configuration runs on the group's instances: a
// direct solver once (per init kind when it takes a guess), an iterative one on every
// formulation it takes by structure (as `kinbench list`: a backend that cannot take
// equalities gets no job; one that skips an instance for its size writes a `skipped` row).
std::vector<std::pair<std::string, std::string>> runs_of(
    const SuiteGroup& g, const ProblemEntry& entry, const std::vector<std::string>& formulations,
    const NamedItem* direct, const std::string& solver) {
  std::vector<std::pair<std::string, std::string>> runs;
  if (direct != nullptr) {
    if (direct->uses_initial_guess()) {
      for (const auto& init : g.inits) runs.emplace_back(kClosedForm, init);
    } else {
      runs.emplace_back(kClosedForm, "none");
    }
    return runs;
  }
  const auto backend = find_solver(solver)->make();
  for (const auto& f : formulations) {
    FormulationTraits traits;
    for (const auto& info : entry.formulations) {
      if (info.name == f) traits.has_equalities = info.has_equalities;
    }
    if (!backend->unsupported_reason(traits).empty()) continue;
    for (const auto& init : g.inits) runs.emplace_back(f, init);
  }
  return runs;
}

}  // namespace

std::vector<Job> expand(const Suite& suite, const std::function<bool()>& stop) {
  check_size(suite);
  std::vector<Job> jobs;
  std::set<std::string> seen;
  Selection selection(suite.filters);
  for (size_t gi = 0; gi < suite.groups.size(); ++gi) {
    const SuiteGroup& g = suite.groups[gi];
    if (!selection.problem(g.problem)) continue;
    const ProblemEntry& entry = *find_problem(g.problem);
    const std::string at = (suite.path.empty() ? std::string("the command line") : suite.path) +
                           ": group " + std::to_string(gi + 1);
    const std::vector<SolverConfig> solvers = group_solvers(g, entry);
    const RowSettings settings = job_settings(suite, g);
    std::vector<std::string> formulations = g.formulations;
    if (formulations.empty()) {
      for (const auto& f : entry.formulations) formulations.push_back(f.name);
    }
    // Per init kind: "" once some instance provided it, else the last refusal.
    std::map<std::string, std::string> init_ok;
    for (const Source& source : sources_of(g, entry, at, stop)) {
      check_stop(stop);
      if (!selection.source(source.names)) continue;
      for (const auto& config : solvers) {
        if (!selection.solver(config.label)) continue;
        const NamedItem* direct = find_direct_solver(entry, config.name);
        for (const auto& [formulation, init] :
             runs_of(g, entry, formulations, direct, config.name)) {
          // An init kind this instance cannot provide (truth-perturbed without a truth) is
          // no solve of it: no job, no row (docs/suites.md).
          const std::string guess_formulation =
              direct != nullptr ? direct->guess_formulation : formulation;
          if (init != "none" && init != "default" && init != "previous") {
            try {
              (void)source.instances.front()->initial_guess(guess_formulation, init);
              init_ok[init] = "";
            } catch (const InputError& e) {
              if (!init_ok.count(init)) init_ok[init] = e.what();
              continue;
            }
          }
          Job job;
          job.group = static_cast<int>(gi);
          job.problem = &entry;
          job.solver = config.label;
          job.backend = config.name;
          job.backend_options = config.options;
          job.formulation = formulation;
          job.guess_formulation = guess_formulation;
          job.init = init;
          job.settings = settings;
          job.instances = source.instances;
          job.input = source.input;
          job.input_hash = source.hash;
          job.trajectory = source.trajectory;
          job.params = source.params;
          for (const auto& name : source.names) {
            RowId id{entry.name,
                     name,
                     formulation,
                     config.label,
                     canonical_options(config.options),
                     source.trial,
                     source.seed,
                     source.noise,
                     init};
            if (!seen.insert(id.key()).second) {
              throw SuiteError(at + ": the row (" + entry.name + ", " + name + ", " + formulation +
                               ", " + config.label + ", trial " + std::to_string(source.trial) +
                               ", init " + init +
                               ") is already in the suite (instance files of one group need "
                               "distinct \"name\"s)");
            }
            job.rows.push_back(std::move(id));
          }
          jobs.push_back(std::move(job));
        }
      }
    }
    for (const auto& [init, why] : init_ok) {
      if (!why.empty()) {
        throw SuiteError(at + ": init '" + excerpt(init) +
                         "' fits none of the group's instances: " + why);
      }
    }
  }
  selection.check_all_used(suite.path.empty() ? std::string("the suite") : suite.path,
                           jobs.empty());
  return jobs;
}

}  // namespace kinbench
