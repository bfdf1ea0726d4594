// The memory of the harness's workers (docs/benchmarking.md, "Memory"): the address-space limit
// a worker runs under, and a count of the allocations that failed in this process, so that a
// row whose solve ran out of memory is `error` "out of memory", never the backend's reading of
// it (MUMPS's failed ALLOCATE as Ipopt's Error_In_Step_Computation, a bad_alloc caught inside a
// library as a failed solve).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

namespace kinbench {

// Failed allocations of a process. kinbench's own malloc, calloc, realloc, reallocarray,
// posix_memalign, aligned_alloc, memalign, valloc and pvalloc (bench/memory.cc) pass every call
// to glibc's allocator and count the calls that return null for want of memory: C and Fortran
// libraries (Ipopt, MUMPS) allocate with malloc, and operator new does too, so every failure
// of the process is counted before the library that made the call sees it. Where a sanitizer
// replaces the allocator (AddressSanitizer aborts where malloc would return null) nothing is
// counted: allocation_failures_counted() is false.
struct AllocationCounters {
  std::atomic<std::uint64_t> failed{0};
  std::atomic<std::uint64_t> at_step{0};  // `failed` when the current step began
};
static_assert(std::atomic<std::uint64_t>::is_always_lock_free,
              "the counters are shared with another process and updated inside malloc");

bool allocation_failures_counted();
// This process's counters: its own, or (in a worker) the page it shares with its parent, so
// that the parent knows of a failure in a worker that then died.
AllocationCounters& allocation_counters();
void use_allocation_counters(AllocationCounters* counters);
// A step (a row's solves, a job's references) begins now; returns the failures so far.
std::uint64_t begin_allocation_step();
// The allocations that failed since the step began.
std::uint64_t failed_allocations_in_step();

// What this process's rows call the limit they ran out of ("2 MiB beyond the worker's start"),
// set once by a worker; and "out of memory (limit <it>): N allocation(s) failed".
void set_memory_limit_text(std::string text);
std::string out_of_memory_text(std::uint64_t failed);

// The address space this process maps now (VmSize, /proc/self/statm), bytes; 0 if unknown.
double address_space_bytes();
// The soft RLIMIT_AS this process runs under, bytes; +inf when there is none.
double address_space_limit_bytes();

// The tighter of the memory limits this process inherited, as a worker forked now would have
// them: RLIMIT_AS (`ulimit -v`) against its address space, RLIMIT_DATA (`ulimit -d`) against
// its data segment (VmData: the heap and private mappings, what malloc takes).
struct InheritedMemoryLimit {
  double address_space_limit_bytes = 0.0, address_space_bytes = 0.0;  // +inf: no limit
  double data_limit_bytes = 0.0, data_bytes = 0.0;
  double left_bytes = 0.0;  // what the tighter one leaves beyond what is used now; +inf: none
  // "the address-space limit this process inherited (ulimit -v: 977 MiB) leaves a worker 938
  // MiB beyond the 38 MiB it starts with"; empty without a limit.
  std::string text;
};
InheritedMemoryLimit inherited_memory_limit();

// The memory this process may use: the machine's physical memory, or its memory cgroup's limit
// (v2 memory.max, v1 memory.limit_in_bytes) when that is less; bytes, 0 if unknown.
double physical_memory_bytes();
// The cores this process may run on (sched_getaffinity); at least 1.
int usable_cores();
// "2 MiB", "1.5 GiB", "512 bytes".
std::string bytes_text(double bytes);

// The least address space a worker is given beyond its start when kinbench chooses the limit
// (the default, or one clamped to an inherited `ulimit -v`), and the least a share of the
// machine's memory may give each of --jobs workers: the paper suite needs 20 MiB a worker, the
// default suite's largest instances a few tens. A --memory-limit the user gives may be less.
inline constexpr double kMinWorkerMemoryBytes = 256.0 * 1024 * 1024;

// In a worker just after fork: RLIMIT_AS (soft and hard) to the address space it starts with
// plus `allowance_bytes`, clamped to what the limits it inherited leave (inherited_memory_limit).
// Empty on success; else why not: setrlimit failed, or the inherited limits leave less than
// min(allowance, kMinWorkerMemoryBytes). `granted_bytes` gets what it has beyond its start.
std::string limit_worker_address_space(double allowance_bytes, double* granted_bytes);

}  // namespace kinbench
