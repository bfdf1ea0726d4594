// The one isolation layer of kinbench's forked processes: `kinbench run`'s workers and the
// worker of `kinbench solve` (bench/worker_pool.h), and `kinbench check-backend`'s child
// (bench/conformance.h). A child made by fork() calls isolate_child() first: it ignores the
// interrupts (the parent handles them) and the write-failure signals (a failed write is an
// error, not a death), dies with its parent (PR_SET_PDEATHSIG), counts its failed allocations
// in a page it shares with the parent (bench/memory.h), and runs under its address-space limit.
// The parent keeps the watchdog (each caller's own: a job's budget, a check's time limit).
#pragma once

#include <sys/types.h>

#include <string>

#include "bench/memory.h"

namespace kinbench {

// A child's memory limit: RLIMIT_AS beyond the address space it starts with, clamped to what
// it inherits (limit_worker_address_space); 0: none of kinbench's, and `text` is what an
// out-of-memory message then names as the limit (an inherited `ulimit -v`, or none).
struct IsolationLimits {
  double memory_limit_bytes = 0.0;
  std::string memory_limit_text = "none set by kinbench";
};

// A page of AllocationCounters shared with the children forked after it; null when mmap fails
// (errno set). Released with unmap_shared_counters (null: nothing).
AllocationCounters* map_shared_counters();
void unmap_shared_counters(AllocationCounters* counters);

// In the child just after fork() from `parent`: the isolation above, with `counters` (from
// map_shared_counters; null: the process's own). Empty on success; else why the child cannot
// have its memory limit (it must then exit without running anything).
std::string isolate_child(pid_t parent, AllocationCounters* counters,
                          const IsolationLimits& limits);

// The parent's words for what a child's failed allocations ended: "out of memory (limit 2 MiB
// beyond the worker's start): 3 allocations failed".
std::string child_out_of_memory_text(const IsolationLimits& limits, std::uint64_t failed);

}  // namespace kinbench
