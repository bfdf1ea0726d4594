#include "bench/csv.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <set>
#include <string_view>

#include "bench/io.h"
#include "bench/suite.h"
#include "problems/instance.h"

namespace kinbench {
namespace {

// Shortest text that reads back as the same double; empty for NaN and ±inf (no value); −0 is
// written as 0 (one value, one text: a key never tells −0 from 0).
std::string number(double v) { return std::isfinite(v) ? shortest_text(v + 0.0) : std::string(); }

// The characters that make a spreadsheet read a cell as a formula (OWASP's CSV injection list),
// and the apostrophe that escapes them.
constexpr std::string_view kFormulaStart = "=+-@\t\r";
bool needs_apostrophe(std::string_view text) {
  return !text.empty() &&
         (kFormulaStart.find(text.front()) != std::string_view::npos || text.front() == '\'');
}

// The columns that hold text (the others hold numbers, or are empty).
bool is_text_column(std::string_view name) {
  static const std::set<std::string, std::less<>> text = {
      "suite",          "problem", "instance", "formulation", "solver",
      "solver_options", "init",    "status",   "reason",      "raw_status"};
  return text.count(name) > 0;
}

}  // namespace

const std::vector<std::string>& csv_fixed_columns() { return row_record_keys(); }

std::string csv_text_cell(const std::string& text) {
  return needs_apostrophe(text) ? "'" + text : text;
}

std::string csv_text_value(const std::string& cell) {
  if (cell.size() >= 2 && cell.front() == '\'' &&
      needs_apostrophe(std::string_view(cell).substr(1))) {
    return cell.substr(1);
  }
  return cell;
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
  std::string line;
  const nlohmann::ordered_json record = row_record(suite, id, timing, o);
  for (const auto& [name, value] : record.items()) {
    if (!line.empty()) line += ',';
    std::string cell;
    if (value.is_string()) {
      // Text cells escaped against spreadsheet formulas (docs/csv-schema.md, "Format").
      const auto& text = value.get_ref<const std::string&>();
      cell = is_text_column(name) ? csv_text_cell(text) : text;
    } else if (value.is_boolean()) {
      cell.push_back(value.get<bool>() ? '1' : '0');
    } else if (value.is_number_integer()) {
      cell = std::to_string(value.get<std::int64_t>());
    } else if (value.is_number()) {
      cell = number(value.get<double>());
    }
    line += csv_escape(cell);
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
  int trial = 0;
  const std::string& t = record[c.trial];
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), trial);
  if (ec != std::errc() || end != t.data() + t.size() || trial < 0) {
    throw SuiteError("column 'trial': '" + excerpt(t) + "' is not a trial number");
  }
  // The text columns as the values they stand for: the key is RowId::key of the values.
  RowId id{csv_text_value(record[c.problem]),
           csv_text_value(record[c.instance]),
           csv_text_value(record[c.formulation]),
           csv_text_value(record[c.solver]),
           csv_text_value(record[c.solver_options]),
           trial,
           record[c.seed],
           record[c.noise],
           csv_text_value(record[c.init])};
  return id.key();
}

namespace {

bool whole_integer(const std::string& cell, long long lo) {
  long long v = 0;
  const auto [end, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  return ec == std::errc() && end == cell.data() + cell.size() && v >= lo;
}

bool whole_number(const std::string& cell) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  return ec == std::errc() && end == cell.data() + cell.size() && std::isfinite(v);
}

}  // namespace

std::vector<std::string> checked_record(const std::vector<std::string>& header,
                                        const std::vector<std::string>& record,
                                        const std::string& where) {
  static const std::set<std::string, std::less<>> integers = {"trial", "iterations", "evaluations",
                                                              "jacobian_evaluations", "repeats"};
  static const std::set<std::string, std::less<>> reals = {"noise",
                                                           "setup_time_s",
                                                           "solve_time_s",
                                                           "solve_time_min_s",
                                                           "solve_time_q1_s",
                                                           "solve_time_q3_s",
                                                           "solve_time_max_s",
                                                           "objective",
                                                           "reference_objective"};
  std::vector<std::string> out = record;
  for (size_t k = 0; k < header.size() && k < record.size(); ++k) {
    const std::string& name = header[k];
    const std::string& cell = record[k];
    const auto refuse = [&](const char* what) {
      throw SuiteError(where + ", column '" + excerpt(name) + "': '" + excerpt(cell) + "' is " +
                       what);
    };
    if (is_text_column(name)) {
      // Written by an earlier kinbench without the apostrophe, or by this one with it: the
      // same value, and the cell as this version writes it.
      out[k] = csv_text_cell(csv_text_value(cell));
      if (name == "status" && !status_from_string(cell)) refuse("not a status");
    } else if (integers.count(name)) {
      if (!whole_integer(cell, 0)) refuse("not a whole number >= 0");
    } else if (name == "seed") {
      if (!cell.empty() && !whole_integer(cell, 0)) refuse("not a seed (a whole number >= 0)");
    } else if (reals.count(name) || name.rfind("param_", 0) == 0 || name.rfind("metric_", 0) == 0) {
      if (!cell.empty() && !whole_number(cell)) refuse("not a finite number");
    } else if (name == "solve_times_s") {
      size_t from = 0;
      while (!cell.empty() && from <= cell.size()) {
        const size_t to = std::min(cell.find(';', from), cell.size());
        if (!whole_number(cell.substr(from, to - from))) {
          refuse("not a ';'-separated list of finite numbers");
        }
        from = to + 1;
      }
    }
  }
  return out;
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
      for (size_t k = 0; k < header.size(); ++k) {
        if (std::find(header.begin(), header.begin() + k, header[k]) != header.begin() + k) {
          throw SuiteError(path + ": its header names the column '" + excerpt(header[k]) +
                           "' twice");
        }
      }
      out = csv_line(header) + "\n";
    } else if (records.front() != header) {
      throw SuiteError(path + ": its header differs from " + paths.front() + "'s");
    }
    const IdColumns cols = id_columns(header, path);
    for (size_t i = 1; i < records.size(); ++i) {
      const std::string where = path + ": row " + std::to_string(i + 1);
      if (records[i].size() != header.size()) {
        throw SuiteError(where + " has " + std::to_string(records[i].size()) +
                         " fields, the header " + std::to_string(header.size()));
      }
      // Every cell read back must be what kinbench writes: a trial `0abc` is no trial 0.
      const std::vector<std::string> record = checked_record(header, records[i], where);
      std::string key;
      try {
        key = row_key(record, cols);
      } catch (const SuiteError& e) {
        throw SuiteError(where + ", " + e.what());
      }
      // Within one suite a row id is unique; rows of different suites are kept apart.
      if (!seen.insert(csv_text_value(record[0]) + '\x1f' + key).second) {
        ++dropped;
        continue;
      }
      out += csv_line(record) + "\n";
    }
  }
  if (duplicates) *duplicates = dropped;
  return out;
}

}  // namespace kinbench
