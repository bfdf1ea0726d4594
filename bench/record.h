// The one record of a row (docs/csv-schema.md): what a results CSV row, `kinbench solve`'s JSON
// and the conformance child say about one judged solve, under one name per fact. csv_row
// writes it as CSV cells (bench/csv.h), `kinbench solve` as JSON beside the solution; the
// CSV's fixed columns are its keys, in its order.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/suite.h"  // RowId
#include "core/outcome.h"
#include "core/settings.h"

namespace kinbench {

// The timed solves behind a row's solve_time_s (their median): every sample, in the order they
// ran (the CSV's solve_times_s; its repeats, minimum, quartiles and maximum are read off them);
// and the settings the row ran under (its job's), so that every verdict and gap can be
// recomputed from the row alone.
struct RowTiming {
  std::vector<double> samples;
  RowSettings settings;
};

// The q-quantile (0 <= q <= 1) of `sorted` with linear interpolation between order statistics
// (numpy's default, Hyndman & Fan's type 7): the median is quantile(s, 0.5). NaN for none.
double quantile(const std::vector<double>& sorted, double q);

// The row's facts, in the CSV's fixed-column order: text columns as strings, counts as
// integers, reals as numbers or null (NaN, ±inf: no value), reference_certified as a boolean
// or null (no reference). `suite` is the run's suite name.
nlohmann::ordered_json row_record(const std::string& suite, const RowId& id,
                                  const RowTiming& timing, const Outcome& outcome);

// The fixed columns of the results CSV: row_record's keys.
const std::vector<std::string>& row_record_keys();

}  // namespace kinbench
