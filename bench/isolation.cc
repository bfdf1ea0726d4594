#include "bench/isolation.h"

#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <unistd.h>

#include <new>

#include "bench/worker_pool.h"  // kInterruptSignals, kWriteFailureSignals

namespace kinbench {

AllocationCounters* map_shared_counters() {
  void* page = ::mmap(nullptr, sizeof(AllocationCounters), PROT_READ | PROT_WRITE,
                      MAP_SHARED | MAP_ANONYMOUS, -1, 0);
  if (page == MAP_FAILED) return nullptr;
  return new (page) AllocationCounters;
}

void unmap_shared_counters(AllocationCounters* counters) {
  if (counters != nullptr) ::munmap(counters, sizeof(AllocationCounters));
}

std::string isolate_child(pid_t parent, AllocationCounters* counters,
                          const IsolationLimits& limits) {
  // Interrupts are the parent's to handle (it kills its children with SIGKILL).
  for (int sig : kInterruptSignals) signal(sig, SIG_IGN);
  // A write that fails (a backend printing to a closed pipe) is the write's failure, not the
  // child's death: whatever the parent's program set.
  for (int sig : kWriteFailureSignals) signal(sig, SIG_IGN);
  // A child dies with its parent: a killed harness (kill -9, an out-of-memory kill) leaves no
  // solver running on. The check after the call covers a parent that died before it.
  prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent) _exit(5);
  if (counters != nullptr) use_allocation_counters(counters);
  if (limits.memory_limit_bytes > 0.0) {
    // Beyond the address space the child starts with: the parent's mappings (and, under
    // AddressSanitizer, its terabytes of reserved shadow) are not the solve's to pay for.
    double granted = 0.0;
    const std::string why = limit_worker_address_space(limits.memory_limit_bytes, &granted);
    if (!why.empty()) return why;
    set_memory_limit_text(bytes_text(granted) + " beyond the worker's start");
  } else {
    set_memory_limit_text(limits.memory_limit_text);
  }
  return {};
}

std::string child_out_of_memory_text(const IsolationLimits& limits, std::uint64_t failed) {
  // (The child set its limit's text after fork; the parent has the same words.)
  const std::string limit =
      limits.memory_limit_bytes > 0.0
          ? bytes_text(limits.memory_limit_bytes) + " beyond the worker's start"
          : limits.memory_limit_text;
  return "out of memory (limit " + limit + "): " + std::to_string(failed) +
         (failed == 1 ? " allocation" : " allocations") + " failed";
}

}  // namespace kinbench
