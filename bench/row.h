// One row of a run (docs/benchmarking.md, "A row"): a job's solves on each of its instances
// (one warm-up, then the timed repeats; the median, the fastest), under the job's settings
// (Job::settings, resolved once when the suite was expanded), judged, and written as one CSV
// row each. The process pool (bench/worker_pool.h) runs execute_job in its workers; nothing
// here knows about processes.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "bench/csv.h"
#include "bench/suite.h"
#include "core/outcome.h"

namespace kinbench {

// A row's settings from its job, no timed solve yet.
RowTiming row_settings(const Job& job);

// Runs one job in this process and returns its CSV rows (what a worker does); `emit` sees each
// row as soon as it is made. A row during whose solves an allocation failed (bench/memory.h) is
// `error` "out of memory (limit ...)", whatever the solver then claimed: the claim is in its
// reason and raw_status.
//
// With `trace` set, each row with an answer also gets its traced replay (bench/solve.h,
// solve_timed), and `trace` sees the row's traces CSV lines (bench/trace_rows.h; "" for none)
// just before `emit` sees the row: a run writes them before the row, so that a row in the
// results CSV always has its whole trace.
using TraceSink = std::function<void(const std::string& lines)>;
std::vector<std::string> execute_job(const Job& job, const std::string& suite_name,
                                     const CsvColumns& columns,
                                     const std::function<void(const std::string&)>& emit = nullptr,
                                     const TraceSink& trace = nullptr);

// The row of the job's `k`-th instance when its solve produced no outcome of its own (crash,
// timeout, worker error, not run after an earlier step's failure): `status`, `reason`, the
// instance's reference where it is known (the parent never computes one).
std::string failure_row(const Job& job, size_t k, const std::string& suite, Status status,
                        const std::string& reason, const CsvColumns& columns,
                        const std::string& raw_status = "");

// An Outcome during whose solves `failed` allocations failed (bench/memory.h): `error`
// "out of memory (limit ...): N allocations failed; the solver then reported <its status>:
// <its reason>"; raw_status keeps the backend's own status (the claimed status where it has
// none). No-op when `failed` is 0. execute_job and `kinbench solve` apply it.
void mark_out_of_memory(Outcome& outcome, std::uint64_t failed);

}  // namespace kinbench
