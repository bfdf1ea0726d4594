// The harness: runs a suite's jobs in worker processes under a watchdog and appends one CSV
// row per solve (docs/benchmarking.md). A worker that dies of a signal, outlives its time
// limit, or fails outside a solve yields rows with status crash, timeout or error, and the run
// goes on. Rows are written whole and flushed as they arrive; an interrupt (SIGINT, SIGTERM)
// stops the workers and leaves a valid CSV that --resume continues.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "bench/csv.h"  // merge_csv
#include "bench/memory.h"
#include "bench/suite.h"
#include "bench/worker_pool.h"  // execute_job

namespace kinbench {

struct RunOptions {
  std::string out_dir;
  bool resume = false;
  int shard = 1, shards = 1;  // run jobs j (0-based, suite order) with j % shards == shard - 1
  // --shard was given (even 1/1): the files are named results.shard-K-of-N.csv, so that a merge
  // over results.shard-*-of-N.csv finds every shard whatever N is.
  bool sharded = false;
  // Concurrent workers: at most the cores this process may run on, and no more than 80 % of the
  // physical memory can give kMinWorkerMemoryBytes each (check_workers).
  int jobs = 1;
  std::string command_line;  // recorded in meta.json
  bool progress = true;      // on stderr
  // Seconds a worker may run past the sum of its solves' time limits before it is killed.
  double grace_s = 5.0;
  // Jobs a worker process runs before a fresh one takes over (bench/worker_pool.h).
  int jobs_per_worker = 1000;
  // Address space each worker may add to what it starts with (RLIMIT_AS), bytes; 0: none of
  // kinbench's. A solve that needs more fails to allocate, and its row is `error` "out of
  // memory (limit ...)" (bench/memory.h), instead of pushing the machine into swap or the
  // kernel's out-of-memory killer. An address-space limit the process inherited (`ulimit -v`)
  // that leaves less is a refusal of the run (SuiteError, before anything is written), unless
  // memory_limit_default: then the limit is clamped to it; either way meta.json records the
  // limit the workers get.
  double memory_limit_bytes = 0.0;
  // memory_limit_bytes is kinbench's default (default_memory_limit_bytes), not the user's.
  bool memory_limit_default = false;
  // Each row with an answer gets its traced replay, written to traces[.shard-K-of-N].csv
  // beside the results CSV (docs/benchmarking.md, "Traces"); `kinbench run --no-trace` clears it.
  bool trace = true;
  // --pin: each worker on one CPU of those this process may run on (WorkerSettings::pin);
  // refused (SuiteError) when `jobs` exceeds them.
  bool pin = false;
};

// The default per-worker memory limit: 80 % of the machine's physical memory shared among
// `workers`.
double default_memory_limit_bytes(int workers);

// What the workers may allocate (a memory limit against the address-space and data limits the
// process inherited), decided before anything is written.
struct WorkerMemory {
  double allowance_bytes = 0.0;    // RLIMIT_AS beyond the worker's start; 0: none of kinbench's
  double effective_bytes = 0.0;    // what a worker can have beyond its start; +inf: unlimited
  InheritedMemoryLimit inherited;  // ulimit -v and -d, and what they leave a worker
  bool clamped = false;            // the default was lowered to fit the inherited limit
  std::string text;                // the limit as out-of-memory rows name it
};

// The plan for `memory_limit_bytes` per worker (0: none of kinbench's; `is_default`: kinbench's
// default_memory_limit_bytes, not the user's). Throws SuiteError when the workers cannot have
// it: a limit the user gave above what an inherited `ulimit -v` or `ulimit -d` leaves, or (the
// default, or none) less than kMinWorkerMemoryBytes left. A default above what is left is
// clamped to it.
WorkerMemory plan_worker_memory(double memory_limit_bytes, bool is_default);

// Why `jobs` workers are too many on a machine whose process may use `cores` cores and has
// `physical_bytes` of memory (0: unknown): more workers than cores time each other's solves,
// and 80 % of the memory must give each at least kMinWorkerMemoryBytes. Empty when they fit.
std::string check_workers(int jobs, int cores, double physical_bytes);

struct RunSummary {
  std::string csv_path, meta_path;
  std::string traces_path;  // empty when the run records no traces
  int jobs_total = 0;       // in this shard
  int jobs_resumed = 0;     // skipped: all their rows were already in the CSV
  int rows_written = 0;
  bool interrupted = false;
  // meta.json was written: false when an interrupt came before the run started (while the
  // suite was expanded): then nothing was written or changed.
  bool started = false;
  double wall_s = 0.0;
};

// For a program whose work is run_suite (the CLI): SIGINT, SIGTERM and SIGHUP only mark the run
// interrupted, for the rest of the process, so that a signal after run_suite has written
// meta.json cannot kill the program before it exits (run_suite itself handles them while it
// runs, and restores what was there before). A signal before run_suite starts interrupts it.
void hold_interrupts();

// Throws SuiteError for what the user must fix (the output exists without --resume, its
// header differs, the directory cannot be written, too many --jobs, a memory limit that cannot
// be granted), IoError for a write that failed (meta.json then says "write_failed" where it can
// be written; a run that fails before its first row leaves no results CSV), WorkerError when
// the workers cannot run (meta.json "failed").
RunSummary run_suite(const Suite& suite, const RunOptions& options);

// The CSV file name of a run: results.csv, or results.shard-K-of-N.csv when sharded.
std::string results_name(const RunOptions& options);
// The traces file beside a results CSV: results[.shard-K-of-N].csv -> traces[...].csv; any other
// name.csv -> name.traces.csv. `results_path` may have a directory.
std::string traces_path_of(const std::string& results_path);

// For a merge that must be a whole run (merge --require-complete): each CSV's meta file beside
// it (results[.shard-K-of-N].csv -> meta[...].json) says "status": "complete" at its top level
// (entries under earlier_runs carry their own status and are not what counts); all of them come
// from the same suite (suite.hash), commit and shard count N, and the shards 1..N each appear
// exactly once. Throws SuiteError naming the first file at fault.
void require_complete_shards(const std::vector<std::string>& paths);

}  // namespace kinbench
