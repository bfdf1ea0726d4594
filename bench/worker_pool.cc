#include "bench/worker_pool.h"

#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>

#include "bench/csv.h"
#include "bench/io.h"
#include "bench/isolation.h"
#include "bench/memory.h"
#include "bench/solve.h"

namespace kinbench {
namespace {

using Clock = std::chrono::steady_clock;

// Frames from a worker: 'R' (a row), 'T' (the traces CSV lines of the row it sends next), 'F' (a
// reference), 'E' (a failure outside a solve), 'O' (an
// allocation failed in this job: retire me after it), 'D' (the job is done), 'X' (the worker
// cannot run as asked: the run stops), then the 8-byte length, then the bytes.
// A worker that cannot reach its parent (the pipe is gone) has no one to work for: it exits.
void send_frame(int fd, char type, const std::string& payload) {
  std::string frame(1, type);
  const std::uint64_t n = payload.size();
  frame.append(reinterpret_cast<const char*>(&n), sizeof n);
  frame += payload;
  try {
    write_all(fd, frame, "the pipe to the parent");
  } catch (const IoError&) {
    _exit(4);
  }
}

bool next_frame(std::string& buffer, char* type, std::string* payload) {
  constexpr size_t head = 1 + sizeof(std::uint64_t);
  if (buffer.size() < head) return false;
  std::uint64_t n = 0;
  std::memcpy(&n, buffer.data() + 1, sizeof n);
  if (buffer.size() < head + n) return false;
  *type = buffer[0];
  *payload = buffer.substr(head, n);
  buffer.erase(0, head + n);
  return true;
}

double job_budget_s(const Job& job) {
  // Warm-up plus repeats, each under the solve time limit (backends stop themselves there).
  return (job.settings.repeats + 1) * job.settings.time_limit_s;
}

// Reads exactly `n` bytes; false at end of file or on an error.
bool read_exact(int fd, void* data, size_t n) {
  auto* p = static_cast<char*>(data);
  while (n > 0) {
    const ssize_t got = ::read(fd, p, n);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    p += got;
    n -= static_cast<size_t>(got);
  }
  return true;
}

// What a worker does: takes a job index from `in`, computes the job's missing references, runs
// the job, sends each reference ('F') and row ('R') as it has it and 'D' when the job is done;
// then the next job, until the parent closes `in`. A failure outside a solve is an 'E' frame
// and the end of the worker. Never returns.
[[noreturn]] void worker_loop(const std::vector<Job>& jobs, const WorkerSettings& settings, int in,
                              int out) {
  for (;;) {
    std::uint64_t j = 0;
    if (!read_exact(in, &j, sizeof j) || j >= jobs.size()) _exit(0);
    const Job& job = jobs[j];
    const std::uint64_t failed_before = begin_allocation_step();
    try {
      // The references first (outside the timed solves, inside the watchdog's budget). One
      // computed while an allocation failed is not trusted (a multi-start that lost starts):
      // not sent, and the parent's failure rows say out of memory.
      for (size_t k = 0; k < job.instances.size(); ++k) {
        const Instance& instance = *job.instances[k];
        if (instance.known_reference() != nullptr) continue;  // inherited, or computed here
        const std::string text = instance.reference().to_json().dump();
        if (failed_allocations_in_step() > 0) {
          send_frame(out, 'E', "while computing the reference optimum of " + instance.name());
          _exit(3);
        }
        send_frame(out, 'F', std::to_string(k) + " " + text);
      }
      const auto emit = [&](const std::string& row) { send_frame(out, 'R', row); };
      const TraceSink trace = [&](const std::string& lines) {
        if (!lines.empty()) send_frame(out, 'T', lines);
      };
      if (settings.execute) {
        settings.execute(job, emit);
      } else {
        execute_job(job, settings.suite_name, settings.columns, emit,
                    settings.trace ? trace : TraceSink());
      }
    } catch (const std::exception& e) {
      send_frame(out, 'E', e.what());
      _exit(3);
    } catch (...) {
      send_frame(out, 'E', "an exception that is not a std::exception");
      _exit(3);
    }
    // A library that ran out of memory may keep what it did not free: the next job gets a
    // fresh worker.
    if (allocation_counters().failed.load() != failed_before) send_frame(out, 'O', std::string());
    send_frame(out, 'D', std::string());
  }
}

// A worker process and the job it runs (if any), with what it has sent of it so far.
struct Worker {
  pid_t pid = -1;
  int fd = -1;        // frames from the worker
  int job_fd = -1;    // job indices to the worker (a socket: a dead worker is EPIPE, no SIGPIPE)
  bool busy = false;  // running `job`
  size_t job = 0;
  int jobs_done = 0;
  int slot = 0;                // its place among the workers: its CPU under --pin
  int references_pending = 0;  // references it computes before its solves (sent as 'F')
  std::string buffer;          // bytes received, not yet a whole frame
  size_t rows = 0;             // rows received of the current job
  std::string trace;           // a 'T' frame: the traces lines of the row that comes next
  bool done = false;           // its 'D' frame arrived
  std::string error;           // an 'E' frame: the worker failed outside a solve
  Clock::time_point deadline;
  bool killed_for_time = false;
  bool retire_after_job = false;  // an 'O' frame: an allocation failed in its job
  // Its failed allocations (bench/memory.h), in a page shared with it: the parent reads them
  // when the worker dies in the middle of a row.
  AllocationCounters* counters = nullptr;
};

// The CPUs this process may run on (sched_getaffinity), in increasing order.
std::vector<int> allowed_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  std::vector<int> cpus;
  if (sched_getaffinity(0, sizeof set, &set) != 0) return cpus;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &set)) cpus.push_back(c);
  }
  return cpus;
}

// Pins the calling process to `cpu`; empty, or why it cannot be.
std::string pin_to_cpu(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  if (sched_setaffinity(0, sizeof set, &set) != 0) {
    return "a worker cannot be pinned to CPU " + std::to_string(cpu) +
           " (--pin): sched_setaffinity: " + std::strerror(errno);
  }
  return "";
}

class Pool {
 public:
  Pool(const std::vector<Job>& jobs, const WorkerSettings& settings, const WorkerEvents& events)
      : jobs_(jobs), settings_(settings), events_(events) {
    if (settings.pin) cpus_ = allowed_cpus();
  }
  // Left by an exception (a fork that failed): no worker outlives the pool.
  ~Pool() { stop_all(); }
  Pool(const Pool&) = delete;
  Pool& operator=(const Pool&) = delete;

  void run(const std::vector<size_t>& queue);

 private:
  void launch();
  void stop_all();
  void assign(Worker& w, size_t j);
  void retire(Worker& w);
  void renew_deadline(Worker& w) const;
  void receive(Worker& w, bool* eof);
  void take_frame(Worker& w, char type, const std::string& payload);
  void finish(const Worker& w, int wait_status);
  int free_slot() const;
  IsolationLimits limits() const {
    return {settings_.memory_limit_bytes, settings_.memory_limit_text};
  }
  std::string watchdog_text(const Job& job) const {
    return shortest_text(job_budget_s(job) + settings_.grace_s);
  }

  const std::vector<Job>& jobs_;
  const WorkerSettings& settings_;
  const WorkerEvents& events_;
  std::vector<Worker> running_;
  std::string fatal_;      // an 'X' frame: a worker cannot run as asked; the run stops
  std::vector<int> cpus_;  // under --pin: the CPUs this process may run on, in order
};

// The smallest slot no live worker holds (a retired one, which only exits, holds none): a
// worker started for one that ended or retired takes its slot.
int Pool::free_slot() const {
  for (int slot = 0;; ++slot) {
    if (std::none_of(running_.begin(), running_.end(),
                     [&](const Worker& w) { return w.job_fd >= 0 && w.slot == slot; })) {
      return slot;
    }
  }
}

void release_counters(Worker& w) {
  unmap_shared_counters(w.counters);
  w.counters = nullptr;
}

// A worker's budget for its next row (or for the references before its first), from now.
void Pool::renew_deadline(Worker& w) const {
  w.deadline = Clock::now() +
               std::chrono::duration_cast<Clock::duration>(
                   std::chrono::duration<double>(job_budget_s(jobs_[w.job]) + settings_.grace_s));
}

void Pool::launch() {
  int pipe_fds[2];
  if (pipe2(pipe_fds, O_CLOEXEC) != 0) {
    throw WorkerError(std::string("pipe: ") + std::strerror(errno));
  }
  int job_fds[2];
  if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, job_fds) != 0) {
    ::close(pipe_fds[0]);
    ::close(pipe_fds[1]);
    throw WorkerError(std::string("socketpair: ") + std::strerror(errno));
  }
  AllocationCounters* counters = map_shared_counters();
  if (counters == nullptr) {
    const std::string why = std::strerror(errno);
    for (int fd : {pipe_fds[0], pipe_fds[1], job_fds[0], job_fds[1]}) ::close(fd);
    throw WorkerError("mmap: " + why);
  }
  const int slot = free_slot();
  if (settings_.pin && cpus_.empty()) {
    for (int fd : {pipe_fds[0], pipe_fds[1], job_fds[0], job_fds[1]}) ::close(fd);
    unmap_shared_counters(counters);
    throw WorkerError("--pin: sched_getaffinity gives no CPU to pin the workers to");
  }
  std::fflush(nullptr);
  const pid_t parent = ::getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    const std::string why = std::strerror(errno);
    for (int fd : {pipe_fds[0], pipe_fds[1], job_fds[0], job_fds[1]}) ::close(fd);
    unmap_shared_counters(counters);
    throw WorkerError("fork: " + why);
  }
  if (pid == 0) {
    // The isolation of every kinbench child (bench/isolation.h); a worker that cannot have its
    // memory limit stops the run.
    const std::string why = isolate_child(parent, counters, limits());
    if (!why.empty()) {
      send_frame(pipe_fds[1], 'X', "a worker cannot have its memory limit: " + why);
      _exit(6);
    }
    if (settings_.pin) {
      if (const std::string why_not = pin_to_cpu(cpus_[slot % cpus_.size()]); !why_not.empty()) {
        send_frame(pipe_fds[1], 'X', why_not);
        _exit(6);
      }
    }
    // The other workers' channels are not this one's: a copy of their job socket here would
    // keep them from seeing the parent close it.
    for (auto& other : running_) {
      ::close(other.fd);
      ::close(other.job_fd);
      release_counters(other);
    }
    ::close(pipe_fds[0]);
    ::close(job_fds[0]);
    worker_loop(jobs_, settings_, job_fds[1], pipe_fds[1]);
  }
  ::close(pipe_fds[1]);
  ::close(job_fds[1]);
  Worker w;
  w.pid = pid;
  w.fd = pipe_fds[0];
  w.job_fd = job_fds[0];
  w.counters = counters;
  w.slot = slot;
  running_.push_back(std::move(w));
}

void Pool::assign(Worker& w, size_t j) {
  w.busy = true;
  w.job = j;
  w.rows = 0;
  w.done = false;
  w.error.clear();
  w.killed_for_time = false;
  w.retire_after_job = false;
  w.references_pending = 0;
  for (const auto& instance : jobs_[j].instances) {
    w.references_pending += instance->known_reference() == nullptr ? 1 : 0;
  }
  renew_deadline(w);
  const std::uint64_t index = j;
  // A worker that died since its last job cannot take it: its end of file follows, and the job
  // gets its rows from finish() as any job of a dead worker.
  if (::send(w.job_fd, &index, sizeof index, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof index)) {
    kill(w.pid, SIGKILL);
  }
}

// No more jobs for `w`: it exits when it reads the end of its job socket.
void Pool::retire(Worker& w) {
  if (w.job_fd >= 0) ::close(w.job_fd);
  w.job_fd = -1;
}

void Pool::take_frame(Worker& w, char type, const std::string& payload) {
  const Job& job = jobs_[w.job];
  if (type == 'T') {
    w.trace = payload;
  } else if (type == 'R' && w.rows < job.rows.size()) {
    if (!w.trace.empty() && events_.trace) events_.trace(job, w.rows, w.trace);
    w.trace.clear();
    events_.row(job, w.rows, payload);
    ++w.rows;
    renew_deadline(w);
  } else if (type == 'F') {
    // A reference the worker computed: the parent keeps it for the instance's later jobs, its
    // failure rows and meta.json.
    const size_t space = payload.find(' ');
    const size_t k = std::strtoul(payload.substr(0, space).c_str(), nullptr, 10);
    if (space != std::string::npos && k < job.instances.size()) {
      const Instance& instance = *job.instances[k];
      try {
        instance.adopt_reference(
            Reference::from_json(nlohmann::json::parse(payload.substr(space + 1))));
        events_.reference(job, instance);
      } catch (const nlohmann::json::exception&) {
        // Not expected (the worker wrote it with to_json); the next job recomputes it.
      }
      --w.references_pending;
    }
    renew_deadline(w);
  } else if (type == 'E') {
    w.error = payload;
  } else if (type == 'O') {
    w.retire_after_job = true;
  } else if (type == 'X') {
    fatal_ = payload;
  } else if (type == 'D') {
    w.done = true;
  }
}

// Reads what is there, hands over every whole frame; `eof` when the worker closed its end.
void Pool::receive(Worker& w, bool* eof) {
  char buf[65536];
  const ssize_t n = ::read(w.fd, buf, sizeof buf);
  if (n > 0) {
    w.buffer.append(buf, static_cast<size_t>(n));
  } else if (n == 0 || errno != EINTR) {
    *eof = true;
  }
  char type;
  std::string payload;
  while (next_frame(w.buffer, &type, &payload)) take_frame(w, type, payload);
}

// A finished worker: its rows are in; the first missing one says why, the rest were not run.
void Pool::finish(const Worker& w, int wait_status) {
  const Job& job = jobs_[w.job];
  std::string why;
  Status status = Status::kError;
  if (w.killed_for_time && w.references_pending > 0) {
    status = Status::kTimeout;
    why = "the instance's reference optimum was not found within the watchdog's " +
          watchdog_text(job) +
          " s (warm-up and repeats at the time limit, plus grace); the worker was killed";
  } else if (w.killed_for_time) {
    status = Status::kTimeout;
    why = "the worker outran the watchdog (" + watchdog_text(job) +
          " s for warm-up and repeats at the time limit, plus grace) and was killed";
  } else if (WIFSIGNALED(wait_status)) {
    status = Status::kCrash;
    const int sig = WTERMSIG(wait_status);
    why = "the worker died of signal " + std::to_string(sig) + " (" + strsignal(sig) + ")";
  } else if (!w.error.empty()) {
    why = "the worker failed outside a solve: " + w.error;
  } else if (WIFEXITED(wait_status) && WEXITSTATUS(wait_status) != 0) {
    why = "the worker exited with code " + std::to_string(WEXITSTATUS(wait_status));
  } else if (w.rows < job.rows.size()) {
    why = "the worker ended without all its rows";
  }
  // An allocation failed in the row it did not finish (or in its references): out of memory,
  // whatever followed (a library that aborts, a hang, a bad_alloc that escaped).
  std::string raw;
  if (w.counters != nullptr) {
    const std::uint64_t failed = w.counters->failed.load() - w.counters->at_step.load();
    if (failed > 0 && w.rows < job.rows.size()) {
      raw = why;
      why = child_out_of_memory_text(limits(), failed) + "; then " + why;
      status = Status::kError;
    }
  }
  const auto failure = [&](size_t k, Status s, const std::string& reason, const std::string& r) {
    return settings_.failure_text
               ? settings_.failure_text(job, k, s, reason)
               : failure_row(job, k, settings_.suite_name, s, reason, settings_.columns, r);
  };
  for (size_t k = w.rows; k < job.rows.size(); ++k) {
    events_.row(job, k,
                k == w.rows ? failure(k, status, why, raw)
                            : failure(k, Status::kSkipped,
                                      "not run: an earlier step of this trajectory ended with " +
                                          std::string(to_string(status)),
                                      ""));
  }
}

void Pool::run(const std::vector<size_t>& queue) {
  size_t next = 0;
  auto busy = [&] {
    return std::any_of(running_.begin(), running_.end(), [](const Worker& w) { return w.busy; });
  };
  while ((next < queue.size() || busy()) && !events_.stop() && fatal_.empty()) {
    // Idle workers take the next jobs; new ones start while fewer than `workers` run. Once the
    // queue is empty, idle workers are retired.
    for (auto& w : running_) {
      if (w.busy || w.job_fd < 0) continue;
      if (next < queue.size() && w.jobs_done < std::max(1, settings_.jobs_per_worker) &&
          !w.retire_after_job) {
        assign(w, queue[next++]);
      } else {
        retire(w);
      }
    }
    const auto alive = std::count_if(running_.begin(), running_.end(),
                                     [](const Worker& w) { return w.job_fd >= 0; });
    for (auto n = alive; n < settings_.workers && next < queue.size(); ++n) {
      launch();
      assign(running_.back(), queue[next++]);
    }
    std::vector<pollfd> fds;
    for (const auto& w : running_) fds.push_back({w.fd, POLLIN, 0});
    const int ready = poll(fds.data(), fds.size(), 100);
    if (ready < 0 && errno != EINTR) throw SuiteError(std::string("poll: ") + std::strerror(errno));
    for (size_t i = 0; i < running_.size(); ++i) {
      Worker& w = running_[i];
      bool eof = false;
      if (ready > 0 && (fds[i].revents & (POLLIN | POLLHUP | POLLERR))) receive(w, &eof);
      if (!fatal_.empty()) break;
      if (w.busy && w.done) {  // the job ended in order: its rows are in
        if (!events_.stop()) finish(w, 0);
        w.busy = false;
        ++w.jobs_done;
      }
      if (!eof && w.busy && Clock::now() > w.deadline && !w.killed_for_time) {
        kill(w.pid, SIGKILL);
        w.killed_for_time = true;
      }
      if (eof) {
        int status = 0;
        waitpid(w.pid, &status, 0);
        ::close(w.fd);
        retire(w);
        // Stopped meanwhile: what the worker did not finish is for --resume, not a row.
        if (w.busy && !events_.stop() && fatal_.empty()) finish(w, status);
        release_counters(w);
        w.pid = -1;
      }
    }
    running_.erase(
        std::remove_if(running_.begin(), running_.end(), [](const Worker& w) { return w.pid < 0; }),
        running_.end());
    events_.tick();
  }
  stop_all();  // stopped, or done: nothing unfinished of theirs is kept
  if (!fatal_.empty()) throw WorkerError(fatal_);
}

void Pool::stop_all() {
  for (auto& w : running_) {
    kill(w.pid, SIGKILL);
    int status = 0;
    waitpid(w.pid, &status, 0);
    ::close(w.fd);
    retire(w);
    release_counters(w);
  }
  running_.clear();
}

}  // namespace

void run_workers(const std::vector<Job>& jobs, const std::vector<size_t>& queue,
                 const WorkerSettings& settings, const WorkerEvents& events) {
  // Solvers run single-threaded unless the user says otherwise.
  setenv("OMP_NUM_THREADS", "1", 0);
  Pool(jobs, settings, events).run(queue);
}

}  // namespace kinbench
