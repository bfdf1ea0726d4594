// The results CSV (docs/design.md, "Results"): long format, one row per solve, failures
// included; the fixed columns first, then one metric_<name> column per metric of the problem.
#pragma once

#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include "bench/record.h"  // RowTiming
#include "bench/suite.h"   // RowId
#include "problems/instance.h"

namespace kinbench {

// The fixed columns, in order.
const std::vector<std::string>& csv_fixed_columns();

// The columns after the fixed ones: param_<key> for the generator parameters of the suite's
// problems (an instance file's rows leave them empty), then metric_<name>.
struct CsvColumns {
  std::vector<std::string> params, metrics;
};

std::string csv_header(const CsvColumns& columns);

// One row: the suite, the row's identity (its nine key columns, docs/csv-schema.md), its
// timing, the Outcome's status, times, objective, reference and metrics, and the generator
// parameters `params` of its instance (an object; null for an instance file).
std::string csv_row(const std::string& suite, const RowId& id, const RowTiming& timing,
                    const Outcome& outcome, const nlohmann::json& params,
                    const CsvColumns& columns);

// RFC 4180 quoting: fields with a comma, quote or line break are quoted, quotes doubled.
std::string csv_escape(const std::string& field);

// Text cells (suite, problem, instance, formulation, solver, solver_options, init, status,
// reason, raw_status) against spreadsheet formulas (docs/csv-schema.md, "Format"): a text that
// starts with = + - @, a tab, a CR or an apostrophe is written with one more apostrophe in
// front; csv_text_value removes it again (a cell without it, written by an earlier kinbench,
// is its own value). Applied before csv_escape's quoting and after csv_parse's unquoting.
std::string csv_text_cell(const std::string& text);
std::string csv_text_value(const std::string& cell);

// One parsed record of a results CSV with `header` (the same number of fields), checked the
// way kinbench wrote it: integer columns whole numbers >= 0, the seed empty or one, real
// columns (noise, times, objectives, param_*, metric_*) empty or a finite number read to its
// last character, the status one of the vocabulary. Returns the record with its text cells
// as this version writes them (csv_text_cell). SuiteError "`where`, column 'c': 'cell' is
// ..." otherwise.
std::vector<std::string> checked_record(const std::vector<std::string>& header,
                                        const std::vector<std::string>& record,
                                        const std::string& where);

// The fields as one CSV line (each escaped, comma-separated, no line break).
std::string csv_line(const std::vector<std::string>& fields);

// Where the row id's fields (problem, instance, formulation, solver, solver_options, trial,
// seed, noise, init) are in a results CSV's header; SuiteError naming `where` when one is
// missing.
struct IdColumns {
  int problem, instance, formulation, solver, solver_options, trial, seed, noise, init;
};
IdColumns id_columns(const std::vector<std::string>& header, const std::string& where);
// The row id key (RowId::key) of one parsed record, of the values its text cells stand for
// (csv_text_value); SuiteError when its trial is not a whole number >= 0.
std::string row_key(const std::vector<std::string>& record, const IdColumns& columns);

// Merges result CSVs: identical headers required, every row checked (checked_record),
// duplicate rows (same suite and RowId) dropped (the first is kept), a file whose last row is
// cut off refused. Returns the merged text;
// `duplicates` counts the dropped rows. Throws SuiteError naming the file at fault.
std::string merge_csv(const std::vector<std::string>& paths, int* duplicates);

}  // namespace kinbench

namespace kinbench {

// RFC 4180 records of `text`. `complete` is set to the length of the prefix that holds only
// whole records (each ended by a line break): what a crash mid-write leaves after it is cut.
std::vector<std::vector<std::string>> csv_parse(const std::string& text, size_t* complete);

}  // namespace kinbench
