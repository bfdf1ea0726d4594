// A row's trace (docs/benchmarking.md, "Traces"; docs/csv-schema.md, traces.csv): the iterates
// of its untimed, traced replay (core/trace.h), each judged with kinbench's objective, and the
// replay's answer as the last point; written long-format, one CSV line per point, keyed by the
// row's key, beside the results CSV.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "bench/suite.h"  // RowId
#include "core/trace.h"

namespace kinbench {

struct TraceRow {
  TraceCounts counts;
  int parameters = 0;  // the formulation's parameter count n (Moré–Wild's n_p)
  double time_s = 0.0;
  // kinbench's objective of the point (Σ r², the user's units), its gap to the reference, and
  // whether it is feasible (-1: the point is no answer: NaN objective).
  double objective = std::numeric_limits<double>::quiet_NaN();
  double objective_gap = std::numeric_limits<double>::quiet_NaN();
  int feasible = -1;
  bool final = false;      // the replay's answer: the trace's last point
  int x_matches_row = -1;  // on the final point: 1 when it is the timed row's answer, else 0
};

// Whether two answers are the same: every parameter within 1e-12 · max(1, |a|) (the traced
// replay of a deterministic backend ends bit-identical; a hook that changed the iterates would
// not).
bool same_answer(const std::vector<double>& a, const std::vector<double>& b);

// The traces CSV's header: the suite, the row key's nine columns, then the point's.
const std::string& trace_csv_header();

// The lines (each ended by '\n') of one row's trace; "" for none.
std::string trace_csv_lines(const std::string& suite, const RowId& id,
                            const std::vector<TraceRow>& points);

// Merges traces files (kinbench merge: those beside the merged results CSVs): the same header
// required, a file whose last line is cut off refused, and each row's lines (suite and key)
// taken from the first file that has them, so that a row two shards both ran is not traced
// twice. Returns the merged text. Throws SuiteError naming the file at fault.
std::string merge_traces(const std::vector<std::string>& paths);

}  // namespace kinbench
