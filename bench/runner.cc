#include "bench/runner.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <set>

#include "bench/csv.h"
#include "bench/io.h"
#include "bench/memory.h"
#include "bench/meta.h"
#include "bench/progress.h"
#include "bench/resume.h"
#include "bench/trace_rows.h"
#include "bench/yardstick.h"
#include "solvers/registry.h"

namespace kinbench {

double default_memory_limit_bytes(int workers) {
  return 0.8 * physical_memory_bytes() / std::max(workers, 1);
}

WorkerMemory plan_worker_memory(double memory_limit_bytes, bool is_default) {
  WorkerMemory m;
  m.inherited = inherited_memory_limit();
  const double left = m.inherited.left_bytes;  // +inf without an inherited limit
  const double asked = memory_limit_bytes > 0.0 ? memory_limit_bytes : 0.0;
  const bool given = asked > 0.0 && !is_default;
  if (given && asked > left) {
    throw SuiteError("--memory-limit: " + bytes_text(asked) + " per worker cannot be granted: " +
                     m.inherited.text + "; ask for at most that, or raise the limit");
  }
  // The default, or none: what the inherited limit leaves must be worth running.
  if (!given && left < kMinWorkerMemoryBytes) {
    const bool data = m.inherited.text.find("ulimit -d") != std::string::npos;
    throw SuiteError(std::string(data ? "ulimit -d: " : "ulimit -v: ") + m.inherited.text +
                     ", less than the " + bytes_text(kMinWorkerMemoryBytes) +
                     " a worker needs at least; raise the limit, or give --memory-limit");
  }
  m.clamped = asked > left;
  m.allowance_bytes = std::min(asked, left);
  m.effective_bytes = asked > 0.0 ? m.allowance_bytes : left;
  m.text = std::isfinite(m.effective_bytes)
               ? bytes_text(m.effective_bytes) + " beyond the worker's start" +
                     (asked > 0.0 && !m.clamped ? "" : ", what the inherited limit leaves")
               : "none set by kinbench";
  return m;
}

std::string check_workers(int jobs, int cores, double physical_bytes) {
  if (jobs > cores) {
    return std::to_string(jobs) + " workers, but this process may run on " + std::to_string(cores) +
           (cores == 1 ? " core" : " cores") +
           " (sched_getaffinity), and workers beyond the cores time each other's solves; at "
           "most " +
           std::to_string(cores);
  }
  const double share = 0.8 * physical_bytes;
  if (physical_bytes > 0 && share / jobs < kMinWorkerMemoryBytes) {
    const int most = std::max(1, static_cast<int>(share / kMinWorkerMemoryBytes));
    return std::to_string(jobs) + " workers would each have " + bytes_text(share / jobs) +
           " of the " + bytes_text(share) + " (80 % of the physical memory), less than the " +
           bytes_text(kMinWorkerMemoryBytes) + " a worker needs at least; at most " +
           std::to_string(most);
  }
  return "";
}

namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_interrupted = 0;
void on_interrupt(int) { g_interrupted = 1; }

// SIGINT, SIGTERM and SIGHUP set g_interrupted from construction until destruction: from before
// the suite is expanded until meta.json is written, so that a second signal while the run
// finishes (a batch system's, after the terminal's) cannot kill it half-way (exit 143, meta
// "running"); the run then ends with exit 130 and meta "interrupted". SIGPIPE and SIGXFSZ are
// ignored meanwhile: a write beyond `ulimit -f` or to a closed pipe fails (EFBIG, EPIPE) and
// the run reports it, instead of dying between two of its files.
class InterruptHandlers {
 public:
  InterruptHandlers() {
    struct sigaction action {};
    action.sa_handler = on_interrupt;
    sigemptyset(&action.sa_mask);
    for (size_t i = 0; i < kInterruptSignals.size(); ++i) {
      sigaction(kInterruptSignals[i], &action, &old_[i]);
    }
    struct sigaction ignore {};
    ignore.sa_handler = SIG_IGN;
    sigemptyset(&ignore.sa_mask);
    for (size_t i = 0; i < kWriteFailureSignals.size(); ++i) {
      sigaction(kWriteFailureSignals[i], &ignore, &old_write_[i]);
    }
  }
  // The run it guarded has recorded its interrupt; the next run (in the same process: tests,
  // a program that runs several suites) starts afresh.
  ~InterruptHandlers() {
    for (size_t i = 0; i < kInterruptSignals.size(); ++i) {
      sigaction(kInterruptSignals[i], &old_[i], nullptr);
    }
    for (size_t i = 0; i < kWriteFailureSignals.size(); ++i) {
      sigaction(kWriteFailureSignals[i], &old_write_[i], nullptr);
    }
    g_interrupted = 0;
  }
  InterruptHandlers(const InterruptHandlers&) = delete;
  InterruptHandlers& operator=(const InterruptHandlers&) = delete;

 private:
  std::array<struct sigaction, kInterruptSignals.size()> old_{};
  std::array<struct sigaction, kWriteFailureSignals.size()> old_write_{};
};

// An exclusive lock on `path` (flock, not blocking) holding the owner's pid; SuiteError naming
// the holder when another process has it. The file stays when the run ends (git ignores it):
// unlinking it would let a run that opened it just before lock a deleted file while the next
// one creates and locks a new one of the same name, both writing the CSV.
class OutputLock {
 public:
  explicit OutputLock(const std::string& path)
      : fd_(::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644)) {
    if (fd_ < 0) throw SuiteError(path + ": cannot create the lock file: " + std::strerror(errno));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      char buf[32] = {};
      const ssize_t n = ::pread(fd_, buf, sizeof buf - 1, 0);
      ::close(fd_);
      const std::string holder = n > 0 ? std::string(buf, static_cast<size_t>(n)) : "?";
      throw SuiteError(path.substr(0, path.size() - 5) + ": another kinbench run (pid " +
                       holder.substr(0, holder.find('\n')) +
                       ") is writing it; wait for it to end or choose another --out");
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd_, 0) != 0 || ::pwrite(fd_, pid.data(), pid.size(), 0) < 0) {
      // The pid is for the message of a second run only; the lock itself holds.
    }
  }
  ~OutputLock() { ::close(fd_); }
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

 private:
  int fd_;
};

// The results CSV, opened for appending. A new one (or an empty one) starts as its header,
// written whole or not at all (a temporary file renamed over it): a disk that is full at the
// start leaves no CSV, not an empty one that neither a new run nor --resume would take. A row
// that cannot be written stops the run: failed() names the error, and the CSV keeps every whole
// row before it (--resume cuts a torn last one).
class CsvAppender {
 public:
  CsvAppender(const std::string& path, const std::string& header) : path_(path) {
    std::error_code ec;
    const auto size = fs::file_size(path, ec);
    if (ec || size == 0) {
      write_file_atomic(path, header + "\n");
      created_ = true;
    }
    fd_ = ::open(path.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    if (fd_ < 0) {
      const std::string why = std::strerror(errno);
      discard();
      throw IoError(path + ": cannot write the file: " + why);
    }
  }
  ~CsvAppender() { close(); }
  CsvAppender(const CsvAppender&) = delete;
  CsvAppender& operator=(const CsvAppender&) = delete;

  // False (and failed() set) when the row could not be written, or an earlier one could not.
  bool append(const std::string& row) {
    if (!error_.empty()) return false;
    try {
      write_all(fd_, row + "\n", path_);
    } catch (const IoError& e) {
      error_ = e.what();
    }
    return error_.empty();
  }
  void close() {
    if (fd_ >= 0 && ::close(fd_) != 0 && error_.empty())
      error_ = path_ + ": " + std::strerror(errno);
    fd_ = -1;
  }
  const std::string& failed() const { return error_; }
  // A CSV this run created and wrote no row to is removed (the run failed before it started).
  void discard() {
    close();
    if (created_) ::unlink(path_.c_str());
    created_ = false;
  }

 private:
  std::string path_, error_;
  int fd_ = -1;
  bool created_ = false;
};

// What the references cost, per problem (meta.json "references"): each instance counted once,
// whether its reference was known before the run (an instance file's) or came from a worker.
class ReferenceLedger {
 public:
  void count(const Job& job, const Instance& instance) {
    const Reference* r = instance.known_reference();
    if (r == nullptr || !counted_.insert(&instance).second) return;
    Cost& c = costs_[job.problem->name];
    ++c.instances;
    c.certified += r->certified ? 1 : 0;
    c.total_s += r->time_s;
    c.max_s = std::max(c.max_s, r->time_s);
    if (!r->certified && r->starts > 0) {
      ++c.searched;
      c.starts += r->starts;
      c.single_start += r->single_start() ? 1 : 0;
      if (r->best_hits > 0) c.min_best_hits = std::min(c.min_best_hits, r->best_hits);
    }
  }
  nlohmann::json json() const {
    nlohmann::json references = nlohmann::json::object();
    for (const auto& [problem, c] : costs_) {
      references[problem] = {{"instances", c.instances},
                             {"certified", c.certified},
                             {"total_time_s", c.total_s},
                             {"max_time_s", c.max_s},
                             {"mean_time_s", c.total_s / std::max(1, c.instances)}};
      // The references no proof certifies, found by a search: its starts, and how sure it is
      // (Reference::best_hits: the starts that reached the best minimum; 1 is flagged).
      if (c.searched > 0) {
        references[problem]["searched"] = {
            {"instances", c.searched},
            {"mean_starts", static_cast<double>(c.starts) / c.searched},
            {"single_start", c.single_start},
            {"min_best_hits", c.min_best_hits == std::numeric_limits<int>::max()
                                  ? nlohmann::json(nullptr)
                                  : nlohmann::json(c.min_best_hits)}};
      }
    }
    return references;
  }

 private:
  struct Cost {
    int instances = 0, certified = 0;
    double total_s = 0.0, max_s = 0.0;
    int searched = 0, single_start = 0, min_best_hits = std::numeric_limits<int>::max();
    long long starts = 0;
  };
  std::map<std::string, Cost> costs_;
  std::set<const Instance*> counted_;
};

// meta.json at the start of a run: build and machine, the suite and its inputs, the shard, and
// (after --resume) what the earlier runs into this CSV recorded, since they may have been on
// another machine or build.

// One session of a run (issue 28: meta.json accumulates): when it started and ended, its wall
// time, the rows it wrote, its workers, its status and command line, its machine yardstick.
nlohmann::json session_record(const nlohmann::json& meta) {
  nlohmann::json r = nlohmann::json::object();
  for (const char* key : {"started", "finished", "status", "command_line"}) {
    if (meta.contains(key) && meta[key].is_string()) r[key] = meta[key];
  }
  if (meta.contains("wall_time_s") && meta["wall_time_s"].is_number()) {
    r["wall_time_s"] = meta["wall_time_s"];
  }
  if (meta.contains("rows_written") && meta["rows_written"].is_number_integer()) {
    r["rows_written"] = meta["rows_written"];
  }
  if (meta.contains("/jobs/workers"_json_pointer) && meta["jobs"]["workers"].is_number_integer()) {
    r["workers"] = meta["jobs"]["workers"];
  }
  if (meta.contains("yardstick")) r["yardstick"] = checked_yardstick(meta["yardstick"]);
  return r;
}

// The sessions a meta file records: its own list (each entry re-read field by field: a
// tampered file passes on nothing else), or, from a kinbench before the list, the one session
// its top level describes.
nlohmann::json earlier_sessions(const nlohmann::json& old) {
  nlohmann::json out = nlohmann::json::array();
  if (old.contains("sessions") && old["sessions"].is_array()) {
    for (const auto& s : old["sessions"]) {
      if (s.is_object()) out.push_back(session_record(s));
    }
  } else if (old.contains("started")) {
    nlohmann::json s = old;
    if (s.contains("jobs") && !s["jobs"].is_object()) s.erase("jobs");
    out.push_back(session_record(s));
  }
  return out;
}

// meta.json's totals over its sessions: how many, the rows they wrote, their wall time.
nlohmann::json session_totals(const nlohmann::json& sessions) {
  std::int64_t rows = 0;
  double wall = 0.0;
  for (const auto& s : sessions) {
    if (s.contains("rows_written")) rows += s["rows_written"].get<std::int64_t>();
    if (s.contains("wall_time_s")) wall += s["wall_time_s"].get<double>();
  }
  return {{"sessions", sessions.size()}, {"rows_written", rows}, {"wall_time_s", wall}};
}

nlohmann::json start_meta(const Suite& suite, const RunOptions& options,
                          const std::string& meta_path, const nlohmann::json& inputs,
                          const nlohmann::json& jobs) {
  nlohmann::json meta = build_and_machine_info();
  if (options.resume && fs::exists(meta_path)) {
    try {
      // Bounded in depth (parse_json_strict): a tampered meta file nested 100,000 deep would
      // overflow the stack when copied into earlier_runs.
      nlohmann::json old = parse_json_strict(read_own_file(meta_path));
      if (!old.is_object()) throw InputError("not an object");
      nlohmann::json history = old.value("earlier_runs", nlohmann::json::array());
      if (!history.is_array()) history = nlohmann::json::array();
      meta["sessions"] = earlier_sessions(old);
      old.erase("earlier_runs");
      old.erase("sessions");
      old.erase("totals");
      history.push_back(old);
      meta["earlier_runs"] = history;
    } catch (const InputError&) {
      meta["earlier_runs"] = "unreadable";
    } catch (const nlohmann::json::exception&) {
      meta["earlier_runs"] = "unreadable";
    }
  }
  meta["suite"] = {{"name", utf8_escaped(suite.name)},
                   {"file", utf8_escaped(suite.path)},
                   {"hash", suite.hash},
                   {"overrides", settings_json(suite.overrides)},
                   {"filters", suite.filters.to_json()}};
  meta["inputs"] = inputs;
  meta["command_line"] = utf8_escaped(options.command_line);
  meta["started"] = utc_now();
  meta["shard"] = {{"k", options.shard}, {"n", options.shards}};
  meta["jobs"] = jobs;
  meta.update(settings_json(suite.settings));
  nlohmann::json seeds = nlohmann::json::array();
  for (size_t g = 0; g < suite.groups.size(); ++g) {
    if (suite.groups[g].generated) {
      seeds.push_back({{"group", g + 1},
                       {"problem", suite.groups[g].problem},
                       {"base_seed", suite.groups[g].seed},
                       {"trials", suite.groups[g].trials}});
    }
  }
  meta["seeds"] = seeds;
  // Every backend's effective native settings at the suite's iteration cap and time limit (a
  // group's own time limit replaces the time entries; a row's own options are in its
  // solver_options column, over these), and the suite's solver tables.
  const SolveOptions suite_options = options_for(suite.settings);
  nlohmann::json backends = nlohmann::json::object();
  for (const auto& entry : solver_registry()) {
    nlohmann::json defaults = nlohmann::json::object();
    for (const auto& [key, value] : entry.make()->effective_options(suite_options)) {
      defaults[key] = utf8_escaped(value);
    }
    nlohmann::json libraries = nlohmann::json::object();
    for (const auto& library : entry.libraries) {
      libraries[utf8_escaped(library.name)] = utf8_escaped(library.version);
    }
    backends[entry.name] = {{"description", utf8_escaped(entry.description)},
                            {"defaults", defaults},
                            {"libraries", libraries}};
  }
  meta["backends"] = backends;
  nlohmann::json configurations = nlohmann::json::array();
  for (size_t g = 0; g < suite.groups.size(); ++g) {
    for (const auto& c : suite.groups[g].solver_tables) {
      configurations.push_back({{"group", g + 1},
                                {"label", utf8_escaped(c.label)},
                                {"backend", c.name},
                                {"solver_options", utf8_escaped(canonical_options(c.options))}});
    }
  }
  meta["solver_configurations"] = configurations;
  meta["timing"] =
      "one warm-up solve, then `repeats` timed solves (steady clock); solve_time_s is their "
      "median, solve_time_min_s the minimum; docs/benchmarking.md";
  meta["status"] = "running";
  return meta;
}

// meta.json "jobs": the workers, the jobs, and the memory limit the workers ran under.
nlohmann::json jobs_meta(const RunOptions& options, const RunSummary& summary,
                         const WorkerMemory& memory) {
  const auto finite_or_null = [](double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  };
  return {
      {"workers", options.jobs},
      {"pin", options.pin},
      {"total", summary.jobs_total},
      {"already_present", summary.jobs_resumed},
      // What a worker could allocate beyond its start: kinbench's limit, or what an inherited
      // one left (0: no limit at all).
      {"memory_limit_bytes", std::isfinite(memory.effective_bytes) ? memory.effective_bytes : 0.0},
      {"memory_limit",
       {{"requested_bytes", options.memory_limit_bytes},
        {"source", options.memory_limit_bytes <= 0.0 ? "none"
                   : options.memory_limit_default    ? "default"
                                                     : "--memory-limit"},
        {"inherited_address_space_limit_bytes",
         finite_or_null(memory.inherited.address_space_limit_bytes)},
        {"inherited_data_limit_bytes", finite_or_null(memory.inherited.data_limit_bytes)},
        {"worker_start_bytes", memory.inherited.address_space_bytes},
        {"clamped_to_inherited_limit", memory.clamped}}}};
}

// This shard's jobs (j mod N == K - 1), minus those whose rows are all present; counts them
// into `summary`, and the rows to write into `rows_total`.
std::vector<size_t> jobs_to_run(const std::vector<Job>& all, const RunOptions& options,
                                const std::set<std::string>& present, RunSummary* summary,
                                int* rows_total) {
  std::vector<size_t> queue;
  for (size_t j = 0; j < all.size(); ++j) {
    if (static_cast<int>(j % options.shards) != options.shard - 1) continue;
    ++summary->jobs_total;
    const bool done = std::all_of(all[j].rows.begin(), all[j].rows.end(),
                                  [&](const RowId& id) { return present.count(id.key()) > 0; });
    if (done) {
      ++summary->jobs_resumed;
    } else {
      queue.push_back(j);
      *rows_total += static_cast<int>(all[j].rows.size());
    }
  }
  return queue;
}

// The meta file beside a results CSV: results[.shard-K-of-N].csv -> meta[.shard-K-of-N].json.
// `results_file` must be so named.
std::string meta_name(std::string results_file) {
  results_file.replace(0, 7, "meta");
  results_file.replace(results_file.size() - 4, 4, ".json");
  return results_file;
}

}  // namespace

void hold_interrupts() {
  // Never restored, not even by a static destructor at exit: a signal while the process ends
  // must not kill it either.
  struct sigaction action {};
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  for (int sig : kInterruptSignals) sigaction(sig, &action, nullptr);
}

std::string traces_path_of(const std::string& results_path) {
  const fs::path path(results_path);
  const std::string name = path.filename().string();
  std::string traces;
  if (name.rfind("results", 0) == 0) {
    traces = "traces" + name.substr(7);
  } else {
    const std::string stem = path.stem().string();
    traces = (stem.empty() ? name : stem) + ".traces.csv";
  }
  return (path.parent_path() / traces).string();
}

std::string results_name(const RunOptions& o) {
  if (!o.sharded && o.shards <= 1) return "results.csv";
  return "results.shard-" + std::to_string(o.shard) + "-of-" + std::to_string(o.shards) + ".csv";
}

namespace {

// The run's shard and workers as asked: SuiteError when they cannot be.
void check_run_options(const RunOptions& options) {
  if (options.shards < 1 || options.shard < 1 || options.shard > options.shards) {
    throw SuiteError("--shard: expected K/N with 1 <= K <= N");
  }
  if (options.jobs < 1) throw SuiteError("--jobs: must be at least 1");
  if (const int cores = usable_cores(); options.pin && options.jobs > cores) {
    throw SuiteError("--pin: " + std::to_string(options.jobs) +
                     " workers, but this process may run on " + std::to_string(cores) +
                     (cores == 1 ? " core" : " cores") +
                     " (sched_getaffinity): one core per worker is at most " +
                     std::to_string(cores) + " workers");
  }
  if (const std::string why = check_workers(options.jobs, usable_cores(), physical_memory_bytes());
      !why.empty()) {
    throw SuiteError("--jobs: " + why);
  }
}

// meta.json at the end of a session: when and how it ended, the rows it wrote and the CSV
// holds (earlier runs' included: merge --require-complete checks the CSV it describes against
// it, a complete meta beside a truncated CSV is no whole run), and this session after the
// earlier ones (a --resume's) with the totals the report quotes.
void finish_meta(nlohmann::json* meta, const RunSummary& summary, size_t rows_before,
                 const char* status) {
  nlohmann::json& m = *meta;
  m["finished"] = utc_now();
  m["wall_time_s"] = summary.wall_s;
  m["status"] = status;
  m["rows_written"] = summary.rows_written;
  m["csv_rows"] = rows_before + static_cast<size_t>(summary.rows_written);
  if (!m.contains("sessions") || !m["sessions"].is_array()) m["sessions"] = nlohmann::json::array();
  m["sessions"].push_back(session_record(m));
  m["totals"] = session_totals(m["sessions"]);
}

WorkerSettings worker_settings(const std::string& suite_name, const CsvColumns& columns,
                               const RunOptions& options, const WorkerMemory& memory) {
  WorkerSettings settings{suite_name,
                          columns,
                          options.jobs,
                          options.grace_s,
                          options.jobs_per_worker,
                          memory.allowance_bytes};
  settings.memory_limit_text = memory.text;
  settings.trace = options.trace;
  settings.pin = options.pin;
  return settings;
}

// meta.json "yardstick" at the end of a session (bench/yardstick.h): the kernel timed again when
// the run got to its end (`status` "complete"), else an end of null; beside the start's.
nlohmann::json end_yardstick(const nlohmann::json& start, const std::string& status) {
  return yardstick_json(start, status == "complete" ? measure_yardstick() : nlohmann::json());
}

}  // namespace

RunSummary run_suite(const Suite& suite, const RunOptions& options) {
  const auto started = Clock::now();
  RunSummary summary;
  check_run_options(options);
  const InterruptHandlers interrupts;
  // The suite is expanded (its instances built and checked) before anything is written: a suite
  // that cannot run leaves no output directory behind, and an interrupt meanwhile stops the
  // expansion and the run at once, with nothing written or changed.
  const auto interrupted = [] { return g_interrupted != 0; };
  const auto stopped_before_start = [&] {
    summary.interrupted = true;
    summary.wall_s = std::chrono::duration<double>(Clock::now() - started).count();
    return summary;
  };
  std::vector<Job> all;
  try {
    all = expand(suite, interrupted);
  } catch (const ExpansionStopped&) {
    return stopped_before_start();
  }
  // With the instances built: what each worker starts with, and the limit it can have.
  const WorkerMemory memory =
      plan_worker_memory(options.memory_limit_bytes, options.memory_limit_default);
  if (interrupted()) return stopped_before_start();
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir)) {
    throw SuiteError(options.out_dir + ": cannot create the output directory");
  }
  summary.csv_path = (fs::path(options.out_dir) / results_name(options)).string();
  summary.meta_path = (fs::path(options.out_dir) / meta_name(results_name(options))).string();
  // One run at a time per CSV: a second one (a resume started twice) would write every row
  // twice. The lock is released when the run ends, however it ends.
  const OutputLock lock(summary.csv_path + ".lock");
  const CsvColumns columns{suite_params(suite), suite_metrics(suite)};
  const std::string header = csv_header(columns);
  const nlohmann::json inputs = input_hashes(all);
  std::set<std::string> present =
      rows_to_resume(summary.csv_path, summary.meta_path, suite, header, inputs, options.resume);
  const size_t rows_before = present.size();  // the rows the CSV holds (each key once)
  int rows_total = 0;
  const std::vector<size_t> queue = jobs_to_run(all, options, present, &summary, &rows_total);
  if (interrupted()) return stopped_before_start();

  // References are computed in the workers (worker_pool.h); those known before any worker (an
  // instance file's, checked when it was read) are counted now.
  ReferenceLedger references;
  for (size_t j : queue) {
    for (const auto& instance : all[j].instances) references.count(all[j], *instance);
  }
  // The machine yardstick before any worker starts (bench/yardstick.h).
  const nlohmann::json yardstick_start = measure_yardstick();
  // The traces: on a resume, only those of the rows the results CSV holds (one killed between a
  // row's trace and its row wrote a trace that its rerun writes again).
  // A run that fails before it starts leaves neither file it created.
  if (options.trace) {
    summary.traces_path = traces_path_of(summary.csv_path);
    keep_traces_of(summary.traces_path, present);
  }
  CsvAppender csv(summary.csv_path, header);
  std::optional<CsvAppender> traces;
  try {
    if (options.trace) traces.emplace(summary.traces_path, trace_csv_header());
  } catch (const IoError&) {
    csv.discard();
    throw;
  }
  nlohmann::json meta =
      start_meta(suite, options, summary.meta_path, inputs, jobs_meta(options, summary, memory));
  meta["yardstick"] = yardstick_json(yardstick_start, nullptr);
  meta["references"] = references.json();  // filled in as the workers compute them
  try {
    write_file_atomic(summary.meta_path, meta.dump(2) + "\n");
  } catch (const IoError&) {
    csv.discard();  // a new CSV with no row: the run never started
    if (traces) traces->discard();
    throw;
  }
  summary.started = true;

  Progress progress(options.progress, rows_total, started);
  WorkerEvents events;
  // A row's trace lines arrive just before the row (WorkerEvents::trace) and are written just
  // before it: a row in the results CSV has its whole trace.
  std::string pending_trace;
  events.trace = [&](const Job&, size_t, const std::string& lines) { pending_trace = lines; };
  const auto failed = [&]() -> const std::string& {
    return traces && !traces->failed().empty() ? traces->failed() : csv.failed();
  };
  events.row = [&](const Job& job, size_t k, const std::string& row) {
    std::string lines;
    lines.swap(pending_trace);
    if (!failed().empty()) return;
    if (present.insert(job.rows[k].key()).second) {
      if (traces && !lines.empty()) {
        lines.pop_back();  // append() ends it
        if (!traces->append(lines)) return;
      }
      if (!csv.append(row)) return;
      ++summary.rows_written;
    }
    progress.row_done();
  };
  events.reference = [&](const Job& job, const Instance& instance) {
    references.count(job, instance);
  };
  events.stop = [&] { return g_interrupted != 0 || !failed().empty(); };
  events.tick = [&] { progress.report(false); };
  const WorkerSettings settings = worker_settings(suite.name, columns, options, memory);
  // The workers could not run (WorkerError), or the harness itself failed: meta.json says
  // "failed" with the error before the error goes on to the caller.
  std::string worker_error;
  std::exception_ptr failure;
  try {
    run_workers(all, queue, settings, events);
  } catch (const std::exception& e) {
    worker_error = e.what();
    failure = std::current_exception();
  }
  summary.interrupted = g_interrupted != 0;
  progress.report(true);
  if (traces) traces->close();
  csv.close();

  const std::string write_error = failed();
  const char* status = !write_error.empty()    ? "write_failed"
                       : !worker_error.empty() ? "failed"
                       : summary.interrupted   ? "interrupted"
                                               : "complete";
  meta["yardstick"] = end_yardstick(yardstick_start, status);
  summary.wall_s = std::chrono::duration<double>(Clock::now() - started).count();
  finish_meta(&meta, summary, rows_before, status);
  meta["references"] = references.json();
  meta["jobs"] = jobs_meta(options, summary, memory);
  meta["traces"] = traces ? nlohmann::json(fs::path(summary.traces_path).filename().string())
                          : nlohmann::json(nullptr);
  const std::string error = !write_error.empty() ? write_error : worker_error;
  if (!error.empty()) {
    meta[!write_error.empty() ? "write_error" : "error"] = utf8_escaped(error);
    try {
      write_file_atomic(summary.meta_path, meta.dump(2) + "\n");
    } catch (const IoError&) {
      // The disk that refused a row may refuse this too; the row's error is the one to report.
    }
    if (!write_error.empty()) throw IoError(write_error);
    std::rethrow_exception(failure);
  }
  write_file_atomic(summary.meta_path, meta.dump(2) + "\n");
  return summary;
}

namespace {

// A count in a meta file: a JSON integer in [lo, hi], read without wrapping (2^32 + 1 is no 1,
// 2^64 + 1 no integer at all); nullopt otherwise.
std::optional<std::int64_t> count_at(const nlohmann::json& doc, const char* pointer,
                                     std::int64_t lo, std::int64_t hi) {
  const nlohmann::json::json_pointer at(pointer);
  if (!doc.contains(at)) return std::nullopt;
  const nlohmann::json& v = doc.at(at);
  std::int64_t x = 0;
  if (v.is_number_unsigned()) {
    if (v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi)) return std::nullopt;
    x = static_cast<std::int64_t>(v.get<std::uint64_t>());
  } else if (v.is_number_integer()) {
    x = v.get<std::int64_t>();
  } else {
    return std::nullopt;
  }
  if (x < lo || x > hi) return std::nullopt;
  return x;
}

// K and N of a file named results.shard-K-of-N.csv (digits only); nullopt for another name.
std::optional<std::pair<std::int64_t, std::int64_t>> shard_of_name(const std::string& name) {
  const std::string head = "results.shard-", mid = "-of-", tail = ".csv";
  if (name.rfind(head, 0) != 0 || name.size() < head.size() + tail.size() ||
      name.compare(name.size() - tail.size(), tail.size(), tail) != 0) {
    return std::nullopt;
  }
  const std::string body = name.substr(head.size(), name.size() - head.size() - tail.size());
  const auto sep = body.find(mid);
  if (sep == std::string::npos) return std::nullopt;
  const auto digits = [](const std::string& t) -> std::optional<std::int64_t> {
    std::int64_t v = 0;
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (t.empty() || ec != std::errc() || end != t.data() + t.size() || t[0] == '+') {
      return std::nullopt;
    }
    return v;
  };
  const auto k = digits(body.substr(0, sep)), n = digits(body.substr(sep + mid.size()));
  if (!k || !n) return std::nullopt;
  return std::make_pair(*k, *n);
}

}  // namespace

void require_complete_shards(const std::vector<std::string>& paths) {
  struct Seen {
    std::string path, suite_hash, commit;
    std::int64_t n = 0;
  };
  std::optional<Seen> first;
  std::map<std::int64_t, std::string> shards;  // k -> the CSV that holds it
  for (const auto& path : paths) {
    const fs::path csv(path);
    const std::string name = csv.filename().string();
    if (name.rfind("results", 0) != 0 || csv.extension() != ".csv") {
      throw SuiteError(path +
                       ": not a results[.shard-K-of-N].csv file, so it has no meta file "
                       "to check (--require-complete)");
    }
    const std::string meta_path = (csv.parent_path() / meta_name(name)).string();
    nlohmann::json meta;
    try {
      meta = parse_json_strict(read_own_file(meta_path));
    } catch (const IoError& e) {
      throw SuiteError(std::string(e.what()) + " (the meta file of " + path + ")");
    } catch (const InputError& e) {
      throw SuiteError(meta_path + ": not valid JSON (" + e.what() + ")");
    }
    if (!meta.is_object()) throw SuiteError(meta_path + ": not a kinbench meta file");
    // A text field: absent or null is "", another type is a tampered file.
    auto text_at = [&](const char* pointer) {
      const nlohmann::json::json_pointer at(pointer);
      if (!meta.contains(at) || meta.at(at).is_null()) return std::string();
      if (!meta.at(at).is_string()) {
        throw SuiteError(meta_path + ": " + pointer + " is not a text");
      }
      return meta.at(at).get<std::string>();
    };
    const std::string status = text_at("/status");
    if (status != "complete") {
      throw SuiteError(meta_path + ": the run is \"" + (status.empty() ? "?" : excerpt(status)) +
                       "\", not complete (resume it with the same command plus --resume)");
    }
    Seen s{path, text_at("/suite/hash"), text_at("/git/commit"), 1};
    if (s.suite_hash.empty())
      throw SuiteError(meta_path + ": no /suite/hash: not a kinbench meta file");
    std::int64_t k = 1;
    if (meta.contains("shard")) {
      // The range of --shard: 1 <= k <= n <= 1000000, read without wrapping.
      const auto mk = count_at(meta, "/shard/k", 1, 1000000);
      const auto mn = count_at(meta, "/shard/n", 1, 1000000);
      if (!mk || !mn || *mk > *mn) {
        throw SuiteError(meta_path + ": no valid shard k/n (" + excerpt(meta["shard"].dump()) +
                         "; 1 <= k <= n <= 1000000)");
      }
      k = *mk;
      s.n = *mn;
    }
    // The meta file of results.shard-K-of-N.csv is shard K of N; that of results.csv a whole run.
    const auto named = shard_of_name(name);
    if ((named && (named->first != k || named->second != s.n)) ||
        (name == "results.csv" && (k != 1 || s.n != 1))) {
      throw SuiteError(meta_path + ": says shard " + std::to_string(k) + " of " +
                       std::to_string(s.n) + ", but it is the meta file of " + name);
    }
    // The CSV it describes holds every row the run wrote: a complete meta beside a truncated
    // or grown CSV is no whole run.
    const auto rows = count_at(meta, "/csv_rows", 0, std::numeric_limits<std::int64_t>::max());
    if (!rows) {
      throw SuiteError(meta_path +
                       ": no valid csv_rows (the row count of a complete run; a meta file "
                       "written before kinbench recorded it cannot vouch for its CSV)");
    }
    std::string text;
    try {
      text = read_own_file(path);
    } catch (const IoError& e) {
      throw SuiteError(e.what());
    }
    size_t complete = 0;
    const auto records = csv_parse(text, &complete);
    if (complete < text.size()) throw SuiteError(path + ": its last row is cut off");
    const std::int64_t found = records.empty() ? 0 : static_cast<std::int64_t>(records.size()) - 1;
    if (found != *rows) {
      throw SuiteError(path + ": holds " + std::to_string(found) + " rows, but " + meta_path +
                       " says the complete run wrote " + std::to_string(*rows) +
                       " (a truncated or altered CSV)");
    }
    if (!first) {
      first = s;
    } else if (s.suite_hash != first->suite_hash) {
      throw SuiteError(meta_path + ": suite " + excerpt(s.suite_hash) + ", but " + first->path +
                       "'s is " + excerpt(first->suite_hash) + ": shards of different suites");
    } else if (s.n != first->n) {
      throw SuiteError(meta_path + ": shard " + std::to_string(k) + " of " + std::to_string(s.n) +
                       ", but " + first->path + " is one of " + std::to_string(first->n));
    } else if (s.commit != first->commit) {
      throw SuiteError(meta_path + ": built from commit " + excerpt(s.commit) + ", " + first->path +
                       " from " + excerpt(first->commit) + ": shards of different builds");
    }
    if (const auto [it, fresh] = shards.emplace(k, path); !fresh) {
      throw SuiteError(path + ": shard " + std::to_string(k) + " again (also " + it->second + ")");
    }
  }
  if (first && static_cast<std::int64_t>(shards.size()) != first->n) {
    std::string missing;
    for (std::int64_t k = 1; k <= first->n && missing.size() < 60; ++k) {
      if (!shards.count(k)) missing += (missing.empty() ? "" : ", ") + std::to_string(k);
    }
    throw SuiteError("shards missing from the merge: " + missing + " (of " +
                     std::to_string(first->n) + ")");
  }
}

}  // namespace kinbench
