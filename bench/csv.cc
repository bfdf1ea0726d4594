#include "bench/csv.h"

#include <charconv>
#include <cmath>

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
                                                   "trial",
                                                   "seed",
                                                   "noise",
                                                   "init",
                                                   "status",
                                                   "reason",
                                                   "iterations",
                                                   "evaluations",
                                                   "setup_time_s",
                                                   "solve_time_s",
                                                   "solve_time_min_s",
                                                   "repeats",
                                                   "objective",
                                                   "reference_objective"};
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

std::string csv_header(const std::vector<std::string>& metric_names) {
  std::string line;
  for (const auto& c : csv_fixed_columns()) {
    if (!line.empty()) line += ',';
    line += c;
  }
  for (const auto& m : metric_names) {
    line += ",metric_";
    line += m;
  }
  return line;
}

std::string csv_row(const RowKey& key, const Outcome& o,
                    const std::vector<std::string>& metric_names) {
  const SolveResult& r = o.result;
  const std::vector<std::string> fields = {key.suite,
                                           key.problem,
                                           key.instance,
                                           o.formulation,
                                           o.solver,
                                           std::to_string(key.trial),
                                           key.seed,
                                           key.noise,
                                           key.init,
                                           std::string(to_string(r.status)),
                                           r.reason,
                                           std::to_string(r.iterations),
                                           std::to_string(r.evaluations),
                                           number(r.setup_time_s),
                                           number(r.solve_time_s),
                                           number(key.solve_time_min_s),
                                           std::to_string(key.repeats),
                                           number(o.objective),
                                           number(o.reference ? o.reference->objective : NAN)};
  std::string line;
  for (size_t i = 0; i < fields.size(); ++i) {
    if (i > 0) line += ',';
    line += csv_escape(fields[i]);
  }
  for (const auto& name : metric_names) {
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

}  // namespace kinbench
