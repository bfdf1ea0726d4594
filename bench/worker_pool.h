// The workers of `kinbench run`: jobs run in forked processes under a watchdog, so that a
// solver that crashes, hangs or throws becomes a row (crash, timeout, error), never a harness
// that stops. A worker is persistent: it takes a job's index over a socket, computes the job's
// missing references (inside the watchdog's budget, outside the timed solves), runs the job,
// sends each reference ('F') and each row ('R') back over a pipe as soon as it has it and 'D'
// when the job is done, then takes the next; an 'E' frame is a failure outside a solve, after
// which the worker exits. A worker that dies or is killed is replaced for the next job; one
// that ran kJobsPerWorker jobs is retired.
#pragma once

#include <array>
#include <csignal>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/csv.h"  // CsvColumns
#include "bench/row.h"  // execute_job, failure_row
#include "bench/suite.h"
#include "core/outcome.h"

namespace kinbench {

// The signals that interrupt a run. The harness handles them (runner.cc); the workers ignore
// them, so that one sent to the whole process group (Ctrl-C, a batch system's SIGTERM) never
// looks like a crash of a solver.
inline constexpr std::array<int, 3> kInterruptSignals = {SIGINT, SIGTERM, SIGHUP};
// The signals a failed write raises (a closed pipe, a file beyond `ulimit -f`): the CLI, the
// harness while it runs, and every worker ignore them, so that the write fails with EPIPE or
// EFBIG and is reported as the checked failure it is, instead of killing the process between
// two of its files (docs/benchmarking.md, "Writing, interrupting, resuming").
inline constexpr std::array<int, 2> kWriteFailureSignals = {SIGPIPE, SIGXFSZ};

// A worker could not be started as the run needs it (a pipe, fork, or its memory limit): the
// run stops; no row is made of it (run_workers).
class WorkerError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct WorkerSettings {
  std::string suite_name;
  CsvColumns columns;  // the CSV's param_ and metric_ columns
  int workers = 1;     // at once
  // Seconds a worker may run past the sum of its solves' time limits before it is killed.
  double grace_s = 5.0;
  // A worker runs this many jobs, then the next job gets a fresh one: what one job leaves
  // behind in a process (heap growth, a library's caches) stays bounded, and so does what a
  // corrupted process could blame on later jobs.
  int jobs_per_worker = 1000;
  // RLIMIT_AS of each worker beyond the address space it starts with, clamped to the limit it
  // inherits (bench/memory.h, limit_worker_address_space); 0: none of kinbench's. A worker that
  // cannot have it (setrlimit fails, or the inherited limit leaves less than the minimum)
  // stops the run: run_workers throws WorkerError.
  double memory_limit_bytes = 0.0;
  // What an out-of-memory row names as the limit when memory_limit_bytes is 0 (an inherited
  // `ulimit -v`, or none).
  std::string memory_limit_text = "none set by kinbench";
  // --pin: each worker runs on one CPU (sched_setaffinity right after its fork): the worker in
  // slot i (0 .. workers - 1; a replacement takes the slot of the one it replaces) on the i-th
  // CPU this process may run on, modulo their number. A worker that cannot be pinned stops the
  // run (WorkerError).
  bool pin = false;
  // What a worker runs for a job instead of execute_job (kinbench solve: one solve, its JSON),
  // emitting each row's text; and the text of a row the worker ended without (instead of the
  // CSV failure row), from its status and reason. Empty: a run's.
  std::function<void(const Job& job, const std::function<void(const std::string&)>& emit)> execute =
      nullptr;
  std::function<std::string(const Job& job, size_t k, Status status, const std::string& reason)>
      failure_text = nullptr;
  // Each row with an answer gets its traced replay (execute_job's `trace`), and its traces
  // lines reach WorkerEvents::trace just before the row reaches WorkerEvents::row.
  bool trace = false;
};

struct WorkerEvents {
  // The row of job.rows[k]: the worker's own, or the failure row made for a worker that ended
  // without it (the first missing row says why; the rest of a trajectory are `skipped`).
  std::function<void(const Job& job, size_t k, const std::string& row)> row;
  // The traces CSV lines (bench/trace_rows.h) of job.rows[k], from the worker, just before its
  // row; never for a failure row the parent makes. May be empty (no traces).
  std::function<void(const Job& job, size_t k, const std::string& lines)> trace;
  // The reference of `instance` arrived from a worker and was adopted (later jobs on the
  // instance fork with it).
  std::function<void(const Job& job, const Instance& instance)> reference;
  // Asked after every poll: true stops the run. Running workers are killed, and what they did
  // not finish gets no row (it is for --resume).
  std::function<bool()> stop;
  // After every poll (progress).
  std::function<void()> tick;
};

// Runs jobs[queue[0]], jobs[queue[1]], ... in workers, at most `settings.workers` at once, until
// all have ended or `events.stop()` says so. Throws WorkerError when a pipe or fork fails or a
// worker cannot set its memory limit (the running workers are killed first; the job it was
// given gets no row).
void run_workers(const std::vector<Job>& jobs, const std::vector<size_t>& queue,
                 const WorkerSettings& settings, const WorkerEvents& events);

}  // namespace kinbench
