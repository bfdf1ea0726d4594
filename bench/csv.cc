#include "bench/csv.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <set>

#include "bench/io.h"
#include "bench/suite.h"
#include "problems/instance.h"

namespace kinbench {
namespace {

// Shortest text that reads back as the same double; empty for NaN and ±inf (no value).
std::string number(double v) { return std::isfinite(v) ? shortest_text(v) : std::string(); }

}  // namespace

const std::vector<std::string>& csv_fixed_columns() {
  static const std::vector<std::string> columns = {"suite",
                                                   "problem",
                                                   "instance",
                                                   "formulation",
                                                   "solver",
                                                   "solver_options",
                                                   "trial",
                                                   "seed",
                                                   "noise",
                                                   "init",
                                                   "status",
                                                   "reason",
                                                   "raw_status",
                                                   "iterations",
                                                   "evaluations",
                                                   "jacobian_evaluations",
                                                   "setup_time_s",
                                                   "solve_time_s",
                                                   "solve_time_min_s",
                                                   "repeats",
                                                   "objective",
                                                   "reference_objective",
                                                   "reference_certified",
                                                   "reference_hits"};
  return columns;
}

std::string csv_escape(const std::string& field) {
  if (field.find_first_of(",\"\r\n") == std::string::npos) return field;
  std::string out = "\"";
  for (char c : field) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string csv_header(const CsvColumns& columns) {
  std::string line;
  for (const auto& c : csv_fixed_columns()) {
    if (!line.empty()) line += ',';
    line += c;
  }
  for (const auto& p : columns.params) {
    line += ",param_";
    line += p;
  }
  for (const auto& m : columns.metrics) {
    line += ",metric_";
    line += m;
  }
  return line;
}

std::string csv_row(const std::string& suite, const RowId& id, const RowTiming& timing,
                    const Outcome& o, const nlohmann::json& params, const CsvColumns& columns) {
  const SolveResult& r = o.result;
  const std::vector<std::string> fields = {
      suite,
      id.problem,
      id.instance,
      id.formulation,
      id.solver,
      id.solver_options,
      std::to_string(id.trial),
      id.seed,
      id.noise,
      id.init,
      std::string(to_string(r.status)),
      r.reason,
      r.raw_status,
      std::to_string(r.iterations),
      std::to_string(r.evaluations),
      std::to_string(r.jacobian_evaluations),
      number(r.setup_time_s),
      number(r.solve_time_s),
      number(timing.solve_time_min_s),
      std::to_string(timing.repeats),
      number(o.objective),
      number(o.reference ? o.reference->objective : NAN),
      !o.reference             ? ""
      : o.reference->certified ? "1"
                               : "0",
      o.reference && o.reference->best_hits > 0 ? std::to_string(o.reference->best_hits) : ""};
  std::string line;
  for (size_t i = 0; i < fields.size(); ++i) {
    if (i > 0) line += ',';
    line += csv_escape(fields[i]);
  }
  for (const auto& name : columns.params) {
    line += ",";
    if (params.is_object() && params.contains(name)) line += number(params[name].get<double>());
  }
  for (const auto& name : columns.metrics) {
    line += ",";
    for (const auto& [k, v] : o.metrics) {
      if (k == name) line += number(v);
    }
  }
  return line;
}

}  // namespace kinbench

namespace kinbench {

std::vector<std::vector<std::string>> csv_parse(const std::string& text, size_t* complete) {
  std::vector<std::vector<std::string>> records;
  std::vector<std::string> record;
  std::string field;
  bool quoted = false, field_started = false;
  size_t done = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < text.size() && text[i + 1] == '"') {
          field += '"';
          ++i;
        } else {
          quoted = false;
        }
      } else {
        field += c;
      }
    } else if (c == '"' && !field_started) {
      quoted = field_started = true;
    } else if (c == ',') {
      record.push_back(std::move(field));
      field.clear();
      field_started = false;
    } else if (c == '\n' || c == '\r') {
      if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
      record.push_back(std::move(field));
      field.clear();
      field_started = false;
      records.push_back(std::move(record));
      record.clear();
      done = i + 1;
    } else {
      field += c;
      field_started = true;
    }
  }
  if (complete) *complete = done;
  return records;
}

std::string csv_line(const std::vector<std::string>& fields) {
  std::string line;
  for (size_t i = 0; i < fields.size(); ++i) (line += i ? "," : "") += csv_escape(fields[i]);
  return line;
}

IdColumns id_columns(const std::vector<std::string>& header, const std::string& where) {
  auto at = [&](const char* name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw SuiteError(where + ": the header has no column '" + name + "'");
    return static_cast<int>(it - header.begin());
  };
  return {at("problem"), at("instance"), at("formulation"), at("solver"), at("solver_options"),
          at("trial"),   at("seed"),     at("noise"),       at("init")};
}

std::string row_key(const std::vector<std::string>& record, const IdColumns& c) {
  RowId id{record[c.problem], record[c.instance],       record[c.formulation],
           record[c.solver],  record[c.solver_options], std::atoi(record[c.trial].c_str()),
           record[c.seed],    record[c.noise],          record[c.init]};
  return id.key();
}

std::string merge_csv(const std::vector<std::string>& paths, int* duplicates) {
  std::string out;
  std::vector<std::string> header;
  std::set<std::string> seen;
  int dropped = 0;
  for (const auto& path : paths) {
    std::string text;
    try {
      text = read_own_file(path);
    } catch (const IoError& e) {
      throw SuiteError(e.what());  // no such file, a directory, ...
    }
    size_t complete = 0;
    const auto records = csv_parse(text, &complete);
    if (records.empty()) throw SuiteError(path + ": empty (no header)");
    if (complete < text.size()) throw SuiteError(path + ": its last row is cut off");
    if (header.empty()) {
      header = records.front();
      out = csv_line(header) + "\n";
    } else if (records.front() != header) {
      throw SuiteError(path + ": its header differs from " + paths.front() + "'s");
    }
    const IdColumns cols = id_columns(header, path);
    for (size_t i = 1; i < records.size(); ++i) {
      if (records[i].size() != header.size()) {
        throw SuiteError(path + ": row " + std::to_string(i + 1) + " has " +
                         std::to_string(records[i].size()) + " fields, the header " +
                         std::to_string(header.size()));
      }
      // Within one suite a row id is unique; rows of different suites are kept apart.
      if (!seen.insert(records[i][0] + '\x1f' + row_key(records[i], cols)).second) {
        ++dropped;
        continue;
      }
      out += csv_line(records[i]) + "\n";
    }
  }
  if (duplicates) *duplicates = dropped;
  return out;
}

}  // namespace kinbench
