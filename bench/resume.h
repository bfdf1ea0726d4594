// What `kinbench run --resume` continues: the rows already in a results CSV, made from the
// same inputs (meta.json "inputs": the suite file, every instance file and generated group).
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "bench/suite.h"

namespace kinbench {

// meta.json "inputs": each input a job names (suite file, instance file, generated group),
// with a hash of its sources' content.
nlohmann::json input_hashes(const std::vector<Job>& jobs);

// The row keys (RowId::key) already in `csv_path`; none when it does not exist. An existing CSV
// needs `resume`, this suite's `header` (or no byte at all), rows of this suite only, and (when it
// holds rows) a meta file whose suite hash and inputs match `inputs`; otherwise SuiteError says
// which. A row cut by a killed run is dropped, and the file rewritten without it, so that its job
// runs again and the CSV stays one that merge accepts.
std::set<std::string> rows_to_resume(const std::string& csv_path, const std::string& meta_path,
                                     const Suite& suite, const std::string& header,
                                     const nlohmann::json& inputs, bool resume);

// On a resume, the traces file `traces_path` (bench/trace_rows.h) keeps only the lines of the
// rows in `present` (the rows its results CSV holds), and no torn last line: a run killed
// between a row's trace and its row wrote a trace its rerun writes again. Nothing when the file
// does not exist; a file that is not a traces CSV of this version (another header) is refused
// (SuiteError), never overwritten.
void keep_traces_of(const std::string& traces_path, const std::set<std::string>& present);

}  // namespace kinbench
