#include "bench/resume.h"

#include <filesystem>
#include <map>
#include <utility>

#include "bench/csv.h"
#include "bench/io.h"
#include "bench/trace_rows.h"

namespace kinbench {
namespace {

// --resume continues rows made from the same inputs only: the suite file and every instance
// file and generated group as meta.json recorded them.
void check_inputs(const std::string& meta_path, const Suite& suite, const nlohmann::json& inputs) {
  nlohmann::json old;
  try {
    old = parse_json_strict(read_own_file(meta_path));
  } catch (const std::exception& e) {
    const bool missing = dynamic_cast<const IoError*>(&e) != nullptr;
    throw SuiteError(meta_path + ": " +
                     (missing ? std::string("missing or unreadable")
                              : "not a kinbench meta file (" + std::string(e.what()) + ")") +
                     ", so the rows beside it cannot be checked against this suite's inputs; "
                     "choose another --out");
  }
  const auto unusable = [&](const std::string& what) {
    return SuiteError(meta_path + ": " + what +
                      ", so the rows beside it cannot be checked against this suite's inputs; "
                      "choose another --out");
  };
  if (!old.is_object()) throw unusable("not a JSON object");
  if (old.contains("suite")) {
    const auto& s = old["suite"];
    if (!s.is_object() || (s.contains("hash") && !s["hash"].is_string())) {
      throw unusable("its \"suite\" is not an object with a \"hash\" text");
    }
    const std::string hash = s.value("hash", "");
    if (hash != suite.hash) {
      throw SuiteError(meta_path + ": the suite changed since its rows were written (hash " +
                       (hash.empty() ? std::string("?") : excerpt(hash)) + ", now " + suite.hash +
                       "); choose another --out");
    }
  }
  if (old.contains("inputs") && !old["inputs"].is_object()) {
    throw unusable("its \"inputs\" is not an object");
  }
  const nlohmann::json before = old.value("inputs", nlohmann::json::object());
  for (const auto& [input, hash] : inputs.items()) {
    if (!before.contains(input)) {
      throw SuiteError(meta_path + ": " + input +
                       " was not among the inputs of its rows; "
                       "choose another --out");
    }
    if (before[input] != hash) {
      throw SuiteError(meta_path + ": " + input +
                       " changed since its rows were written; "
                       "choose another --out");
    }
  }
}

}  // namespace

nlohmann::json input_hashes(const std::vector<Job>& jobs) {
  nlohmann::json inputs = nlohmann::json::object();
  std::map<std::string, std::string> hashes;  // input -> its sources' hashes, in order
  std::set<std::pair<std::string, std::string>> seen;
  for (const Job& job : jobs) {
    if (seen.insert({job.input, job.input_hash}).second) hashes[job.input] += job.input_hash;
  }
  for (const auto& [input, concatenated] : hashes) {
    inputs[utf8_escaped(input)] = "fnv1a64:" + fnv1a64(concatenated);
  }
  return inputs;
}

std::set<std::string> rows_to_resume(const std::string& csv_path, const std::string& meta_path,
                                     const Suite& suite, const std::string& header,
                                     const nlohmann::json& inputs, bool resume) {
  std::set<std::string> present;
  if (!std::filesystem::exists(csv_path)) return present;
  if (!resume) {
    throw SuiteError(csv_path + ": exists; add --resume to continue it, or choose another --out");
  }
  const std::string text = read_own_file(csv_path);
  // Empty: a run that stopped before its header (kinbench before issue 27 left such a file on
  // a full disk; now the header is written whole or not at all). It holds no row to mix up.
  if (text.empty()) return present;
  size_t complete = 0;
  const auto records = csv_parse(text, &complete);
  if (records.empty() || records.front().empty()) {
    throw SuiteError(csv_path + ": not a results CSV (no header)");
  }
  std::string found;
  for (size_t i = 0; i < records.front().size(); ++i) (found += i ? "," : "") += records.front()[i];
  if (found != header) {
    throw SuiteError(csv_path +
                     ": its header differs from this suite's (another suite, or "
                     "another kinbench version); choose another --out");
  }
  if (records.size() > 1) check_inputs(meta_path, suite, inputs);  // a header only mixes nothing
  const IdColumns cols = id_columns(records.front(), csv_path);
  std::string kept = text.substr(0, text.find('\n') + 1);  // the header
  bool torn = complete < text.size();
  for (size_t i = 1; i < records.size(); ++i) {
    if (records[i].size() != records.front().size()) {  // cut by a killed run
      torn = true;
      continue;
    }
    // A row that is not what kinbench writes (a trial `0abc`, a time `1.5xyz`) is refused, not
    // read as something else: resume would skip a job whose row it misread.
    const std::string where = csv_path + ": row " + std::to_string(i + 1);
    const std::vector<std::string> record = checked_record(records.front(), records[i], where);
    if (csv_text_value(record[0]) != suite.name) {
      throw SuiteError(csv_path + ": holds rows of suite '" + excerpt(csv_text_value(record[0])) +
                       "', not of '" + suite.name + "'; choose another --out");
    }
    try {
      present.insert(row_key(record, cols));
    } catch (const SuiteError& e) {
      throw SuiteError(where + ", " + e.what());
    }
    kept += csv_line(record) + "\n";
  }
  if (torn) write_file_atomic(csv_path, kept);
  return present;
}

void keep_traces_of(const std::string& traces_path, const std::set<std::string>& present) {
  std::error_code ec;
  if (!std::filesystem::exists(traces_path, ec)) return;
  const std::string text = read_own_file(traces_path);
  size_t complete = 0;
  const auto records = csv_parse(text, &complete);
  if (records.empty()) return;  // a header cut short: rewritten as a new file
  if (csv_line(records.front()) != trace_csv_header()) {
    throw SuiteError(traces_path +
                     ": not a traces file of this kinbench (its header differs); "
                     "choose another --out");
  }
  const IdColumns cols = id_columns(records.front(), traces_path);
  std::string kept = trace_csv_header() + "\n";
  bool changed = complete < text.size();
  for (size_t i = 1; i < records.size(); ++i) {
    std::string key;
    try {
      key = records[i].size() == records.front().size() ? row_key(records[i], cols) : "";
    } catch (const SuiteError&) {
      key.clear();
    }
    if (key.empty() || present.count(key) == 0) {
      changed = true;
      continue;
    }
    kept += csv_line(records[i]) + "\n";
  }
  if (changed) write_file_atomic(traces_path, kept);
}

}  // namespace kinbench
