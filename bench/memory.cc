#include "bench/memory.h"

#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <thread>

// Sanitizers bring their own allocator (and their own malloc symbols): kinbench's would be a
// second definition, and AddressSanitizer's never returns null anyway.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define KINBENCH_COUNT_ALLOCATIONS 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || \
    __has_feature(memory_sanitizer)
#define KINBENCH_COUNT_ALLOCATIONS 0
#endif
#endif
#if !defined(KINBENCH_COUNT_ALLOCATIONS) && defined(__GLIBC__)
#define KINBENCH_COUNT_ALLOCATIONS 1
#endif
#ifndef KINBENCH_COUNT_ALLOCATIONS
#define KINBENCH_COUNT_ALLOCATIONS 0
#endif

namespace kinbench {
namespace {

// Constant-initialised: malloc runs before any constructor.
AllocationCounters g_own_counters;
AllocationCounters* g_counters = &g_own_counters;
std::string g_limit_text = "none set by kinbench";

// Called from inside malloc: lock-free, allocates nothing.
[[maybe_unused]] void count_failed_allocation() {
  g_counters->failed.fetch_add(1, std::memory_order_relaxed);
}

double soft_limit(int resource) {
  struct rlimit limit {};
  if (getrlimit(resource, &limit) != 0 || limit.rlim_cur == RLIM_INFINITY) {
    return std::numeric_limits<double>::infinity();
  }
  return static_cast<double>(limit.rlim_cur);
}

}  // namespace

bool allocation_failures_counted() { return KINBENCH_COUNT_ALLOCATIONS != 0; }

AllocationCounters& allocation_counters() { return *g_counters; }

void use_allocation_counters(AllocationCounters* counters) {
  g_counters = counters != nullptr ? counters : &g_own_counters;
}

std::uint64_t begin_allocation_step() {
  const std::uint64_t now = g_counters->failed.load(std::memory_order_relaxed);
  g_counters->at_step.store(now, std::memory_order_relaxed);
  return now;
}

std::uint64_t failed_allocations_in_step() {
  return g_counters->failed.load(std::memory_order_relaxed) -
         g_counters->at_step.load(std::memory_order_relaxed);
}

void set_memory_limit_text(std::string text) { g_limit_text = std::move(text); }

std::string out_of_memory_text(std::uint64_t failed) {
  return "out of memory (limit " + g_limit_text + "): " + std::to_string(failed) +
         (failed == 1 ? " allocation" : " allocations") + " failed";
}

double address_space_bytes() {
  double pages = 0.0;
  if (FILE* statm = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(statm, "%lf", &pages) != 1) pages = 0.0;
    std::fclose(statm);
  }
  return pages * static_cast<double>(sysconf(_SC_PAGESIZE));
}

double address_space_limit_bytes() { return soft_limit(RLIMIT_AS); }

namespace {

// VmData of /proc/self/status, bytes; 0 if unknown.
double data_segment_bytes() {
  double kib = 0.0;
  if (FILE* status = std::fopen("/proc/self/status", "r")) {
    char line[256];
    while (std::fgets(line, sizeof line, status) != nullptr) {
      if (std::sscanf(line, "VmData: %lf kB", &kib) == 1) break;
    }
    std::fclose(status);
  }
  return kib * 1024.0;
}

// The first number in `path`; +inf for "max", for a number beyond 2^60 (cgroup v1's "none"),
// or when the file cannot be read.
double cgroup_limit(const std::string& path) {
  double v = std::numeric_limits<double>::infinity();
  if (FILE* f = std::fopen(path.c_str(), "r")) {
    double read = 0.0;
    if (std::fscanf(f, "%lf", &read) == 1 && read > 0 && read < 1.15e18) v = read;
    std::fclose(f);
  }
  return v;
}

// This process's memory cgroup limit, bytes; +inf without one. The cgroup's own directory
// where this mount namespace shows it, else the mount's root (a container's own cgroup).
double cgroup_memory_limit_bytes() {
  double limit = std::numeric_limits<double>::infinity();
  if (FILE* f = std::fopen("/proc/self/cgroup", "r")) {
    char line[4096];
    while (std::fgets(line, sizeof line, f) != nullptr) {
      std::string text(line);
      while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
      const size_t a = text.find(':'), b = text.find(':', a + 1);
      if (a == std::string::npos || b == std::string::npos) continue;
      const std::string controllers = text.substr(a + 1, b - a - 1), path = text.substr(b + 1);
      std::string base, file;
      if (text.compare(0, a, "0") == 0 && controllers.empty()) {
        base = "/sys/fs/cgroup";  // v2
        file = "/memory.max";
      } else if (("," + controllers + ",").find(",memory,") != std::string::npos) {
        base = "/sys/fs/cgroup/memory";  // v1
        file = "/memory.limit_in_bytes";
      } else {
        continue;
      }
      if (access((base + path + file).c_str(), R_OK) == 0) {
        limit = std::min(limit, cgroup_limit(base + path + file));
      } else {
        limit = std::min(limit, cgroup_limit(base + file));
      }
    }
    std::fclose(f);
  }
  return limit;
}

}  // namespace

InheritedMemoryLimit inherited_memory_limit() {
  InheritedMemoryLimit m;
  m.address_space_limit_bytes = soft_limit(RLIMIT_AS);
  m.address_space_bytes = address_space_bytes();
  m.data_limit_bytes = soft_limit(RLIMIT_DATA);
  m.data_bytes = data_segment_bytes();
  const double as_left = m.address_space_limit_bytes - m.address_space_bytes;
  const double data_left = m.data_limit_bytes - m.data_bytes;
  m.left_bytes = std::min(as_left, data_left);
  if (!std::isfinite(m.left_bytes)) return m;
  const bool data = data_left < as_left;
  m.text = std::string("the ") + (data ? "data-segment" : "address-space") +
           " limit this process inherited (" + (data ? "ulimit -d: " : "ulimit -v: ") +
           bytes_text(data ? m.data_limit_bytes : m.address_space_limit_bytes) +
           ") leaves a worker " + bytes_text(std::max(m.left_bytes, 0.0)) + " beyond the " +
           bytes_text(data ? m.data_bytes : m.address_space_bytes) + (data ? " of data" : "") +
           " it starts with";
  return m;
}

double physical_memory_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  const double physical =
      pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 0.0;
  const double cgroup = cgroup_memory_limit_bytes();
  return physical > 0.0 ? std::min(physical, cgroup) : (std::isfinite(cgroup) ? cgroup : 0.0);
}

int usable_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0) return CPU_COUNT(&set);
  return std::max(1u, std::thread::hardware_concurrency());
}

std::string bytes_text(double bytes) {
  if (!std::isfinite(bytes)) return "unlimited";
  const char* units[] = {"bytes", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  double v = bytes;
  while (v >= 1024.0 && u < 4) {
    v /= 1024.0;
    ++u;
  }
  char buf[48];
  if (u == 0) {
    std::snprintf(buf, sizeof buf, "%.0f bytes", v);
  } else {
    // %.2g: 2 as "2", 1.5 as "1.5".
    std::snprintf(buf, sizeof buf, v < 10 ? "%.2g %s" : "%.0f %s", v, units[u]);
  }
  return buf;
}

std::string limit_worker_address_space(double allowance_bytes, double* granted_bytes) {
  const InheritedMemoryLimit inherited = inherited_memory_limit();
  const double start = inherited.address_space_bytes;
  double allowance = allowance_bytes;
  if (allowance > inherited.left_bytes) {
    if (inherited.left_bytes < std::min(allowance_bytes, kMinWorkerMemoryBytes)) {
      return inherited.text + ", less than the " +
             bytes_text(std::min(allowance_bytes, kMinWorkerMemoryBytes)) + " it needs";
    }
    allowance = inherited.left_bytes;
  }
  const double want = start + allowance;
  const auto bytes = static_cast<rlim_t>(want);
  const struct rlimit limit = {bytes, bytes};
  if (setrlimit(RLIMIT_AS, &limit) != 0) {
    return std::string("setrlimit(RLIMIT_AS, ") + bytes_text(want) + "): " + std::strerror(errno);
  }
  if (granted_bytes != nullptr) *granted_bytes = allowance;
  return "";
}

}  // namespace kinbench

#if KINBENCH_COUNT_ALLOCATIONS
// glibc's allocator under its own names (exported by libc.so.6 since 2.2.5): the definitions
// below replace malloc & co. for the whole process (the executable's symbols come first in
// the dynamic linker's search), call glibc's, and count what failed. free, malloc_usable_size
// and the rest stay glibc's: the memory is glibc's either way.
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t count, std::size_t n);
void* __libc_realloc(void* p, std::size_t n);
void* __libc_memalign(std::size_t alignment, std::size_t n);

void* malloc(std::size_t n) noexcept {
  void* p = __libc_malloc(n);
  if (p == nullptr) kinbench::count_failed_allocation();
  return p;
}

void* calloc(std::size_t count, std::size_t n) noexcept {
  void* p = __libc_calloc(count, n);
  if (p == nullptr && count != 0 && n != 0) kinbench::count_failed_allocation();
  return p;
}

// realloc(p, 0) frees p and returns null: not a failure.
void* realloc(void* old, std::size_t n) noexcept {
  void* p = __libc_realloc(old, n);
  if (p == nullptr && n != 0) kinbench::count_failed_allocation();
  return p;
}

void* reallocarray(void* old, std::size_t count, std::size_t n) noexcept {
  std::size_t bytes = 0;
  if (__builtin_mul_overflow(count, n, &bytes)) {
    errno = ENOMEM;
    kinbench::count_failed_allocation();
    return nullptr;
  }
  return realloc(old, bytes);
}

// The aligned ones fail with EINVAL for a bad alignment (not memory) and ENOMEM for memory.
void* memalign(std::size_t alignment, std::size_t n) noexcept {
  void* p = __libc_memalign(alignment, n);
  if (p == nullptr && errno == ENOMEM) kinbench::count_failed_allocation();
  return p;
}

void* aligned_alloc(std::size_t alignment, std::size_t n) noexcept {
  if (alignment == 0 || (alignment & (alignment - 1)) != 0) {
    errno = EINVAL;
    return nullptr;
  }
  return memalign(alignment, n);
}

int posix_memalign(void** out, std::size_t alignment, std::size_t n) noexcept {
  if (alignment % sizeof(void*) != 0 || (alignment & (alignment - 1)) != 0 || alignment == 0) {
    return EINVAL;
  }
  const int saved = errno;
  void* p = memalign(alignment, n);
  if (p == nullptr) return ENOMEM;
  errno = saved;  // posix_memalign leaves errno alone
  *out = p;
  return 0;
}

void* valloc(std::size_t n) noexcept {
  return memalign(static_cast<std::size_t>(sysconf(_SC_PAGESIZE)), n);
}

void* pvalloc(std::size_t n) noexcept {
  const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  std::size_t rounded = 0;
  if (__builtin_add_overflow(n, page - 1, &rounded)) {
    errno = ENOMEM;
    kinbench::count_failed_allocation();
    return nullptr;
  }
  rounded &= ~(page - 1);
  return memalign(page, rounded == 0 ? page : rounded);
}
}  // extern "C"
#endif
