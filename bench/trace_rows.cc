#include "bench/trace_rows.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "bench/csv.h"
#include "bench/io.h"
#include "core/outcome.h"

namespace kinbench {
namespace {

std::string number(double v) { return std::isfinite(v) ? shortest_text(v + 0.0) : std::string(); }
std::string flag(int v) { return v < 0 ? std::string() : std::to_string(v); }

}  // namespace

bool same_answer(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!(std::abs(a[i] - b[i]) <= 1e-12 * std::max(1.0, std::abs(a[i])))) return false;
  }
  return true;
}

const std::string& trace_csv_header() {
  static const std::string header =
      "suite,problem,instance,formulation,solver,solver_options,trial,seed,noise,init,point,"
      "iteration,evaluations,jacobian_evaluations,parameters,time_s,objective,objective_gap,"
      "feasible,gradient_norm,step_norm,final,x_matches_row";
  return header;
}

std::string trace_csv_lines(const std::string& suite, const RowId& id,
                            const std::vector<TraceRow>& points) {
  if (points.empty()) return {};
  const std::string key = csv_line(
      {csv_text_cell(suite), csv_text_cell(id.problem), csv_text_cell(id.instance),
       csv_text_cell(id.formulation), csv_text_cell(id.solver), csv_text_cell(id.solver_options),
       std::to_string(id.trial), id.seed, id.noise, csv_text_cell(id.init)});
  std::string out;
  for (size_t k = 0; k < points.size(); ++k) {
    const TraceRow& p = points[k];
    out += key;
    out += ',';
    out += csv_line({std::to_string(k), std::to_string(p.counts.iteration),
                     std::to_string(p.counts.evaluations),
                     std::to_string(p.counts.jacobian_evaluations), std::to_string(p.parameters),
                     number(p.time_s), number(p.objective), number(p.objective_gap),
                     flag(p.feasible), number(p.counts.gradient_norm), number(p.counts.step_norm),
                     p.final ? "1" : "0", flag(p.x_matches_row)});
    out += '\n';
  }
  return out;
}

std::string merge_traces(const std::vector<std::string>& paths) {
  std::string out = trace_csv_header() + "\n";
  std::map<std::string, size_t> owner;  // suite and row key -> the file whose lines are kept
  for (size_t f = 0; f < paths.size(); ++f) {
    const std::string& path = paths[f];
    std::string text;
    try {
      text = read_own_file(path);
    } catch (const IoError& e) {
      throw SuiteError(e.what());
    }
    size_t complete = 0;
    const auto records = csv_parse(text, &complete);
    if (complete < text.size()) throw SuiteError(path + ": its last line is cut off");
    if (records.empty() || csv_line(records.front()) != trace_csv_header()) {
      throw SuiteError(path + ": not a traces file of this kinbench (its header differs)");
    }
    const IdColumns cols = id_columns(records.front(), path);
    for (size_t i = 1; i < records.size(); ++i) {
      if (records[i].size() != records.front().size()) {
        throw SuiteError(path + ": line " + std::to_string(i + 1) + " has " +
                         std::to_string(records[i].size()) + " fields, not " +
                         std::to_string(records.front().size()));
      }
      std::string key;
      try {
        key = csv_text_value(records[i][0]) + '\x1f' + row_key(records[i], cols);
      } catch (const SuiteError& e) {
        throw SuiteError(path + ": line " + std::to_string(i + 1) + ", " + e.what());
      }
      if (owner.emplace(key, f).first->second == f) out += csv_line(records[i]) + "\n";
    }
  }
  return out;
}

}  // namespace kinbench