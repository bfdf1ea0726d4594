#include "bench/runner.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "bench/csv.h"
#include "bench/io.h"
#include "bench/meta.h"

namespace kinbench {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_interrupted = 0;
void on_interrupt(int) { g_interrupted = 1; }

// SIGINT, SIGTERM and SIGHUP set g_interrupted from construction until destruction: from before
// the suite is expanded until meta.json is written, so that a second signal while the run
// finishes (a batch system's, after the terminal's) cannot kill it half-way (exit 143, meta
// "running"); the run then ends with exit 130 and meta "interrupted".
class InterruptHandlers {
 public:
  InterruptHandlers() {
    struct sigaction action {};
    action.sa_handler = on_interrupt;
    sigemptyset(&action.sa_mask);
    for (size_t i = 0; i < kSignals.size(); ++i) sigaction(kSignals[i], &action, &old_[i]);
  }
  // The run it guarded has recorded its interrupt; the next run (in the same process: tests,
  // a program that runs several suites) starts afresh.
  ~InterruptHandlers() {
    for (size_t i = 0; i < kSignals.size(); ++i) sigaction(kSignals[i], &old_[i], nullptr);
    g_interrupted = 0;
  }
  InterruptHandlers(const InterruptHandlers&) = delete;
  InterruptHandlers& operator=(const InterruptHandlers&) = delete;

  static constexpr std::array<int, 3> kSignals = {SIGINT, SIGTERM, SIGHUP};

 private:
  std::array<struct sigaction, 3> old_{};
};

// The harness's own files (results CSVs, meta.json): regular files, of any size.
std::string read_all(const std::string& path) {
  return read_regular_file(path, std::numeric_limits<std::size_t>::max());
}

std::string duration_text(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  }
  return buf;
}

// The row of a solve that produced no outcome of its own (crash, timeout, worker error, not
// run after an earlier step's failure).
std::string failure_row(const Job& job, size_t k, const std::string& suite, Status status,
                        const std::string& reason, const std::vector<std::string>& metrics) {
  const RowId& id = job.rows[k];
  Outcome o;
  // The instance's reference stays in the row: analysis counts it as a target not reached.
  // Only a known one: the parent never computes a reference (a worker that timed out while
  // computing it must not hang the harness now).
  if (k < job.instances.size() && job.instances[k]->known_reference() != nullptr) {
    o.reference =
        std::shared_ptr<const Reference>(job.instances[k], job.instances[k]->known_reference());
  }
  o.solver = job.solver;
  o.formulation = job.formulation;
  o.result.status = status;
  o.result.reason = reason;
  o.result.solve_time_s = NAN;
  o.result.setup_time_s = NAN;
  RowKey key{suite, id.problem, id.instance, id.trial, id.seed, id.noise, id.init, 0, NAN};
  return csv_row(key, o, metrics);
}

// Column indices of the RowId fields in a results CSV header.
struct IdColumns {
  int problem, instance, formulation, solver, trial, seed, noise, init;
};

IdColumns id_columns(const std::vector<std::string>& header, const std::string& where) {
  auto at = [&](const char* name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw SuiteError(where + ": the header has no column '" + name + "'");
    return static_cast<int>(it - header.begin());
  };
  return {at("problem"), at("instance"), at("formulation"), at("solver"),
          at("trial"),   at("seed"),     at("noise"),       at("init")};
}

std::string key_of(const std::vector<std::string>& record, const IdColumns& c) {
  RowId id{record[c.problem],
           record[c.instance],
           record[c.formulation],
           record[c.solver],
           std::atoi(record[c.trial].c_str()),
           record[c.seed],
           record[c.noise],
           record[c.init]};
  return id.key();
}

// A running worker.
struct Worker {
  pid_t pid = -1;
  int fd = -1;
  size_t job = 0;
  int references_pending = 0;  // references it computes before its solves (sent as 'F')
  std::string buffer;          // bytes received, not yet a whole frame
  size_t rows = 0;             // rows received
  std::string error;           // an 'E' frame: the worker failed outside a solve
  Clock::time_point deadline;
  bool killed_for_time = false;
};

// Frames from a worker: 'R' or 'E', then the 8-byte length, then the bytes.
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
  return (job.repeats + 1) * job.time_limit_s;
}

// An exclusive lock on `path` (flock, not blocking) holding the owner's pid; SuiteError naming
// the holder when another process has it.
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

// --resume continues rows made from the same inputs only: the suite file and every instance
// file and generated group as meta.json recorded them. `has_rows`: the CSV holds rows (a CSV
// with a header only has nothing to mix).
void check_inputs(const std::string& meta_path, const Suite& suite, const nlohmann::json& inputs,
                  bool has_rows) {
  if (!has_rows) return;
  nlohmann::json old;
  try {
    old = nlohmann::json::parse(read_all(meta_path));
  } catch (const std::exception&) {
    throw SuiteError(meta_path +
                     ": missing or unreadable, so the rows beside it cannot be "
                     "checked against this suite's inputs; choose another --out");
  }
  if (old.contains("suite") && old["suite"].value("hash", "") != suite.hash) {
    throw SuiteError(meta_path + ": the suite changed since its rows were written (hash " +
                     old["suite"].value("hash", "?") + ", now " + suite.hash +
                     "); choose another --out");
  }
  const nlohmann::json before = old.value("inputs", nlohmann::json::object());
  for (const auto& [input, hash] : inputs.items()) {
    if (!before.contains(input)) {
      throw SuiteError(meta_path + ": " + input +
                       " was not among the inputs of its rows; "
                       "choose another --out");
    }
    if (before[input] != hash) {
      throw SuiteError(meta_path + ": " + input +
                       " changed since its rows were written; "
                       "choose another --out");
    }
  }
}

}  // namespace

void hold_interrupts() {
  // Never restored, not even by a static destructor at exit: a signal while the process ends
  // must not kill it either.
  struct sigaction action {};
  action.sa_handler = on_interrupt;
  sigemptyset(&action.sa_mask);
  for (int sig : InterruptHandlers::kSignals) sigaction(sig, &action, nullptr);
}

bool interrupt_received() { return g_interrupted != 0; }

std::string results_name(const RunOptions& o) {
  if (!o.sharded && o.shards <= 1) return "results.csv";
  return "results.shard-" + std::to_string(o.shard) + "-of-" + std::to_string(o.shards) + ".csv";
}

std::vector<std::string> execute_job(const Job& job, const std::string& suite_name,
                                     const std::vector<std::string>& metrics,
                                     const std::function<void(const std::string&)>& emit) {
  std::vector<std::string> rows;
  const bool direct = job.formulation == kClosedForm;
  Outcome previous;
  for (size_t k = 0; k < job.instances.size(); ++k) {
    const Instance& instance = *job.instances[k];
    const RowId& id = job.rows[k];
    SolveOptions options;
    options.max_iterations = job.max_iterations;
    options.time_limit_s = job.time_limit_s;
    options.target_gap = job.target_gap;
    Outcome o;
    bool have_outcome = false;
    try {
      if (job.init == "previous") {
        // The first step starts near its (known) pose; each later one from the step before.
        options.initial_guess = k == 0 || previous.solution.is_null()
                                    ? instance.initial_guess(job.formulation, "truth-perturbed")
                                    : instance.initial_guess_from(job.formulation, previous);
      } else if (job.init != "none" && job.init != "default") {
        options.initial_guess = instance.initial_guess(job.formulation, job.init);
      }
      const std::string formulation = direct ? "" : job.formulation;
      o = instance.solve(job.solver, formulation, options);  // warm-up
      std::vector<double> times;
      for (int r = 0; r < job.repeats && o.result.status != Status::kSkipped; ++r) {
        o = instance.solve(job.solver, formulation, options);
        times.push_back(o.result.solve_time_s);
      }
      RowKey key{suite_name, id.problem, id.instance, id.trial,
                 id.seed,    id.noise,   id.init,     static_cast<int>(times.size()),
                 NAN};
      if (!times.empty()) {
        std::sort(times.begin(), times.end());
        const size_t mid = times.size() / 2;
        o.result.solve_time_s = times.size() % 2 ? times[mid] : 0.5 * (times[mid - 1] + times[mid]);
        key.solve_time_min_s = times.front();
      }
      o.formulation = job.formulation;
      rows.push_back(csv_row(key, o, metrics));
      have_outcome = true;
    } catch (const InputError& e) {
      rows.push_back(failure_row(job, k, suite_name, Status::kInvalidInput, e.what(), metrics));
    } catch (const std::exception& e) {
      rows.push_back(failure_row(job, k, suite_name, Status::kError,
                                 std::string("exception: ") + e.what(), metrics));
    }
    if (emit) emit(rows.back());
    previous = have_outcome ? o : Outcome{};
  }
  return rows;
}

RunSummary run_suite(const Suite& suite, const RunOptions& options) {
  const auto started = Clock::now();
  RunSummary summary;
  if (options.shards < 1 || options.shard < 1 || options.shard > options.shards) {
    throw SuiteError("--shard: expected K/N with 1 <= K <= N");
  }
  if (options.jobs < 1) throw SuiteError("--jobs: must be at least 1");
  const InterruptHandlers interrupts;
  // The suite is expanded (its instances built and checked) before anything is written: a suite
  // that cannot run leaves no output directory behind.
  const std::vector<Job> all = expand(suite);
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec || !fs::is_directory(options.out_dir)) {
    throw SuiteError(options.out_dir + ": cannot create the output directory");
  }
  const std::string csv_path = (fs::path(options.out_dir) / results_name(options)).string();
  std::string meta_name = results_name(options);
  meta_name.replace(0, 7, "meta");  // results[.shard-K-of-N].csv -> meta[...].json
  meta_name.replace(meta_name.size() - 4, 4, ".json");
  const std::string meta_path = (fs::path(options.out_dir) / meta_name).string();
  summary.csv_path = csv_path;
  summary.meta_path = meta_path;

  // One run at a time per CSV: a second one (a resume started twice) would write every row
  // twice. The lock is released when the run ends, however it ends.
  const OutputLock lock(csv_path + ".lock");
  const std::vector<std::string> metrics = suite_metrics(suite);
  const std::string header = csv_header(metrics);

  // What the rows are made from: the suite file and every instance file or generated group,
  // with a hash of their content (meta.json "inputs").
  nlohmann::json inputs = nlohmann::json::object();
  {
    std::map<std::string, std::string> hashes;  // input -> its sources' hashes, in order
    std::set<std::pair<std::string, std::string>> seen;
    for (const Job& job : all) {
      if (seen.insert({job.input, job.input_hash}).second) hashes[job.input] += job.input_hash;
    }
    for (const auto& [input, concatenated] : hashes) {
      inputs[utf8_escaped(input)] = "fnv1a64:" + fnv1a64(concatenated);
    }
  }

  // Resume: the keys of the rows already written, and the file cut after its last whole row.
  std::set<std::string> present;
  if (fs::exists(csv_path)) {
    if (!options.resume) {
      throw SuiteError(csv_path + ": exists; add --resume to continue it, or choose another --out");
    }
    const std::string text = read_all(csv_path);
    size_t complete = 0;
    const auto records = csv_parse(text, &complete);
    if (records.empty() || records.front().empty()) {
      throw SuiteError(csv_path + ": not a results CSV (no header)");
    }
    std::string found;
    for (size_t i = 0; i < records.front().size(); ++i) {
      (found += i ? "," : "") += records.front()[i];
    }
    if (found != header) {
      throw SuiteError(csv_path +
                       ": its header differs from this suite's (another suite, or "
                       "another kinbench version); choose another --out");
    }
    check_inputs(meta_path, suite, inputs, records.size() > 1);
    const IdColumns cols = id_columns(records.front(), csv_path);
    std::string kept = text.substr(0, text.find('\n') + 1);  // the header
    bool torn = complete < text.size();
    for (size_t i = 1; i < records.size(); ++i) {
      // A row without the header's fields was cut by a killed run: it is dropped (its job
      // runs again), so that the file stays one that merge accepts.
      if (records[i].size() != records.front().size()) {
        torn = true;
        continue;
      }
      if (records[i][0] != suite.name) {
        throw SuiteError(csv_path + ": holds rows of suite '" + records[i][0] + "', not of '" +
                         suite.name + "'; choose another --out");
      }
      present.insert(key_of(records[i], cols));
      std::string line;
      for (size_t c = 0; c < records[i].size(); ++c) {
        (line += c ? "," : "") += csv_escape(records[i][c]);
      }
      kept += line + "\n";
    }
    if (torn) write_file_atomic(csv_path, kept);
  }

  // This shard's jobs, minus those whose rows are all present.
  std::vector<size_t> queue;
  int rows_total = 0;
  for (size_t j = 0; j < all.size(); ++j) {
    if (static_cast<int>(j % options.shards) != options.shard - 1) continue;
    ++summary.jobs_total;
    const bool done = std::all_of(all[j].rows.begin(), all[j].rows.end(),
                                  [&](const RowId& id) { return present.count(id.key()) > 0; });
    if (done) {
      ++summary.jobs_resumed;
    } else {
      queue.push_back(j);
      rows_total += static_cast<int>(all[j].rows.size());
    }
  }

  // References are computed in the workers, under the watchdog (an instance whose reference
  // takes too long is a timeout row, not a harness that hangs), before their timed solves; each
  // worker sends what it computed back ('F' frames), so the instance's later jobs fork with it.
  // meta.json records what they cost.
  struct ReferenceCost {
    int instances = 0, certified = 0;
    double total_s = 0.0, max_s = 0.0;
  };
  std::map<std::string, ReferenceCost> reference_costs;
  std::set<const Instance*> costed;
  const auto count_reference = [&](const Job& job, const Instance* instance, const Reference& r) {
    if (!costed.insert(instance).second) return;
    ReferenceCost& c = reference_costs[job.problem->name];
    ++c.instances;
    c.certified += r.certified ? 1 : 0;
    c.total_s += r.time_s;
    c.max_s = std::max(c.max_s, r.time_s);
  };
  // References known before any worker (an instance file's, checked when it was read).
  for (size_t j : queue) {
    for (const auto& instance : all[j].instances) {
      if (const Reference* r = instance->known_reference())
        count_reference(all[j], instance.get(), *r);
    }
  }
  const auto references_json = [&] {
    nlohmann::json references = nlohmann::json::object();
    for (const auto& [problem, c] : reference_costs) {
      references[problem] = {{"instances", c.instances},
                             {"certified", c.certified},
                             {"total_time_s", c.total_s},
                             {"max_time_s", c.max_s},
                             {"mean_time_s", c.total_s / std::max(1, c.instances)}};
    }
    return references;
  };

  const int fd = ::open(csv_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) throw SuiteError(csv_path + ": cannot write the file: " + std::strerror(errno));
  if (fs::file_size(csv_path, ec) == 0) {
    try {
      write_all(fd, header + "\n", csv_path);
    } catch (const IoError&) {
      ::close(fd);
      throw;
    }
  }

  nlohmann::json meta = build_and_machine_info();
  // A resumed run keeps what the earlier runs into this CSV recorded (they may have been on
  // another machine or build).
  if (options.resume && fs::exists(meta_path)) {
    try {
      nlohmann::json old = nlohmann::json::parse(read_all(meta_path));
      nlohmann::json history = old.value("earlier_runs", nlohmann::json::array());
      old.erase("earlier_runs");
      history.push_back(old);
      meta["earlier_runs"] = history;
    } catch (const nlohmann::json::exception&) {
      meta["earlier_runs"] = "unreadable";
    }
  }
  meta["suite"] = {
      {"name", utf8_escaped(suite.name)}, {"file", utf8_escaped(suite.path)}, {"hash", suite.hash}};
  meta["inputs"] = inputs;
  meta["command_line"] = utf8_escaped(options.command_line);
  meta["started"] = utc_now();
  meta["shard"] = {{"k", options.shard}, {"n", options.shards}};
  meta["jobs"] = {{"workers", options.jobs},
                  {"total", summary.jobs_total},
                  {"already_present", summary.jobs_resumed}};
  meta["repeats"] = suite.repeats;
  meta["time_limit_s"] = suite.time_limit_s;
  meta["target_gap"] = suite.target_gap;
  meta["references"] = references_json();  // filled in as the workers compute them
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
  meta["timing"] =
      "one warm-up solve, then `repeats` timed solves (steady clock); solve_time_s is their "
      "median, solve_time_min_s the minimum; docs/benchmarking.md";
  meta["status"] = "running";
  try {
    write_file_atomic(meta_path, meta.dump(2) + "\n");
  } catch (const IoError&) {
    ::close(fd);
    throw;
  }

  const bool tty = options.progress && isatty(STDERR_FILENO);
  int rows_done = 0;
  auto last_report = Clock::now();
  auto report = [&](bool final) {
    if (!options.progress) return;
    const double elapsed = std::chrono::duration<double>(Clock::now() - started).count();
    const double eta =
        rows_done > 0 ? elapsed * (rows_total - rows_done) / rows_done : std::nan("");
    if (tty) {
      const int width = 30;
      const int filled = rows_total > 0 ? width * rows_done / rows_total : width;
      std::fprintf(stderr, "\r[%s%s] %d/%d rows  %s elapsed  ETA %s   ",
                   std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                   rows_done, rows_total, duration_text(elapsed).c_str(),
                   duration_text(eta).c_str());
      if (final) std::fputc('\n', stderr);
    } else if (final || Clock::now() - last_report > std::chrono::seconds(5)) {
      std::fprintf(stderr, "kinbench: %d/%d rows, %s elapsed, ETA %s\n", rows_done, rows_total,
                   duration_text(elapsed).c_str(), duration_text(eta).c_str());
      last_report = Clock::now();
    }
  };

  // A row that cannot be written stops the run (write_failed): the CSV keeps every whole row
  // before it, and --resume cuts a torn last one.
  std::string write_failed;
  auto write_row = [&](const RowId& id, const std::string& row) {
    if (!write_failed.empty()) return;
    if (present.insert(id.key()).second) {
      try {
        write_all(fd, row + "\n", csv_path);
      } catch (const IoError& e) {
        write_failed = e.what();
        return;
      }
      ++summary.rows_written;
    }
    ++rows_done;
  };

  std::vector<Worker> running;
  size_t next = 0;
  // Solvers run single-threaded unless the user says otherwise.
  setenv("OMP_NUM_THREADS", "1", 0);

  // A worker's budget for its next row (or for the references before its first), from now.
  const auto renew_deadline = [&](Worker& w) {
    w.deadline = Clock::now() +
                 std::chrono::duration_cast<Clock::duration>(
                     std::chrono::duration<double>(job_budget_s(all[w.job]) + options.grace_s));
  };
  auto launch = [&](size_t j) {
    int pipe_fds[2];
    if (pipe2(pipe_fds, O_CLOEXEC) != 0)
      throw SuiteError(std::string("pipe: ") + std::strerror(errno));
    std::fflush(nullptr);
    const pid_t parent = ::getpid();
    const pid_t pid = fork();
    if (pid < 0) throw SuiteError(std::string("fork: ") + std::strerror(errno));
    if (pid == 0) {
      // The worker: interrupts are the parent's to handle (it kills the workers with SIGKILL).
      // Ignoring them here matters when they reach the whole process group (Ctrl-C in a
      // terminal, a batch system's SIGTERM at its time limit): a worker that died of them
      // would otherwise look like a crash of its solver.
      for (int sig : InterruptHandlers::kSignals) signal(sig, SIG_IGN);
      // A worker dies with its parent: a killed harness (kill -9, an out-of-memory kill)
      // leaves no solver running on. The check after the call covers a parent that died
      // before it.
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) _exit(5);
      ::close(pipe_fds[0]);
      const int out = pipe_fds[1];
      try {
        // The references first (outside the timed solves, inside the watchdog's budget).
        for (size_t k = 0; k < all[j].instances.size(); ++k) {
          const Instance& instance = *all[j].instances[k];
          if (instance.known_reference() != nullptr) continue;  // inherited from the parent
          send_frame(out, 'F', std::to_string(k) + " " + instance.reference().to_json().dump());
        }
        execute_job(all[j], suite.name, metrics,
                    [&](const std::string& row) { send_frame(out, 'R', row); });
      } catch (const std::exception& e) {
        send_frame(out, 'E', e.what());
        _exit(3);
      } catch (...) {
        send_frame(out, 'E', "an exception that is not a std::exception");
        _exit(3);
      }
      _exit(0);
    }
    ::close(pipe_fds[1]);
    Worker w;
    w.pid = pid;
    w.fd = pipe_fds[0];
    w.job = j;
    for (const auto& instance : all[j].instances) {
      w.references_pending += instance->known_reference() == nullptr ? 1 : 0;
    }
    renew_deadline(w);
    running.push_back(std::move(w));
  };

  // A finished worker: its rows are in; the first missing one says why, the rest were not run.
  auto finish = [&](Worker& w, int wait_status) {
    const Job& job = all[w.job];
    std::string why;
    Status status = Status::kError;
    if (w.killed_for_time && w.references_pending > 0) {
      status = Status::kTimeout;
      why = "the instance's reference optimum was not found within the watchdog's " +
            shortest_text(job_budget_s(job) + options.grace_s) +
            " s (warm-up and repeats at the time limit, plus grace); the worker was killed";
    } else if (w.killed_for_time) {
      status = Status::kTimeout;
      why = "the worker outran the watchdog (" +
            shortest_text(job_budget_s(job) + options.grace_s) +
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
    for (size_t k = w.rows; k < job.rows.size(); ++k) {
      if (k == w.rows) {
        write_row(job.rows[k], failure_row(job, k, suite.name, status, why, metrics));
      } else {
        write_row(job.rows[k],
                  failure_row(job, k, suite.name, Status::kSkipped,
                              "not run: an earlier step of this trajectory ended with " +
                                  std::string(to_string(status)),
                              metrics));
      }
    }
  };

  while ((next < queue.size() || !running.empty()) && !g_interrupted && write_failed.empty()) {
    while (running.size() < static_cast<size_t>(options.jobs) && next < queue.size()) {
      launch(queue[next++]);
    }
    std::vector<pollfd> fds;
    for (const auto& w : running) fds.push_back({w.fd, POLLIN, 0});
    const int ready = poll(fds.data(), fds.size(), 100);
    if (ready < 0 && errno != EINTR) throw SuiteError(std::string("poll: ") + std::strerror(errno));
    for (size_t i = 0; i < running.size(); ++i) {
      Worker& w = running[i];
      bool eof = false;
      if (ready > 0 && (fds[i].revents & (POLLIN | POLLHUP | POLLERR))) {
        char buf[65536];
        const ssize_t n = ::read(w.fd, buf, sizeof buf);
        if (n > 0) {
          w.buffer.append(buf, static_cast<size_t>(n));
        } else if (n == 0 || errno != EINTR) {
          eof = true;
        }
        char type;
        std::string payload;
        while (next_frame(w.buffer, &type, &payload)) {
          const Job& job = all[w.job];
          if (type == 'R' && w.rows < job.rows.size()) {
            write_row(job.rows[w.rows], payload);
            ++w.rows;
            renew_deadline(w);
          } else if (type == 'F') {
            // A reference the worker computed: the parent keeps it for the instance's later
            // jobs, its failure rows and meta.json.
            const size_t space = payload.find(' ');
            const size_t k = std::strtoul(payload.substr(0, space).c_str(), nullptr, 10);
            if (space != std::string::npos && k < job.instances.size()) {
              const Instance* instance = job.instances[k].get();
              try {
                instance->adopt_reference(
                    Reference::from_json(nlohmann::json::parse(payload.substr(space + 1))));
                count_reference(job, instance, *instance->known_reference());
              } catch (const nlohmann::json::exception&) {
                // Not expected (the worker wrote it with to_json); the next job recomputes it.
              }
              --w.references_pending;
            }
            renew_deadline(w);
          } else if (type == 'E') {
            w.error = payload;
          }
        }
      }
      if (!eof && Clock::now() > w.deadline && !w.killed_for_time) {
        kill(w.pid, SIGKILL);
        w.killed_for_time = true;
      }
      if (eof) {
        int status = 0;
        waitpid(w.pid, &status, 0);
        ::close(w.fd);
        // Interrupted meanwhile: what the worker did not finish is for --resume, not a row.
        if (!g_interrupted) finish(w, status);
        w.pid = -1;
      }
    }
    running.erase(
        std::remove_if(running.begin(), running.end(), [](const Worker& w) { return w.pid < 0; }),
        running.end());
    report(false);
  }
  if (g_interrupted || !write_failed.empty()) {
    for (auto& w : running) {
      kill(w.pid, SIGKILL);
      int status = 0;
      waitpid(w.pid, &status, 0);
      ::close(w.fd);
    }
    running.clear();
    summary.interrupted = g_interrupted;
  }
  report(true);
  if (::close(fd) != 0 && write_failed.empty())
    write_failed = csv_path + ": " + std::strerror(errno);

  summary.wall_s = std::chrono::duration<double>(Clock::now() - started).count();
  meta["finished"] = utc_now();
  meta["wall_time_s"] = summary.wall_s;
  meta["status"] = !write_failed.empty() ? "write_failed"
                   : summary.interrupted ? "interrupted"
                                         : "complete";
  meta["rows_written"] = summary.rows_written;
  meta["references"] = references_json();
  meta["jobs"] = {{"workers", options.jobs},
                  {"total", summary.jobs_total},
                  {"already_present", summary.jobs_resumed}};
  if (!write_failed.empty()) {
    meta["write_error"] = utf8_escaped(write_failed);
    try {
      write_file_atomic(meta_path, meta.dump(2) + "\n");
    } catch (const IoError&) {
      // The disk that refused a row may refuse this too; the row's error is the one to report.
    }
    throw IoError(write_failed);
  }
  write_file_atomic(meta_path, meta.dump(2) + "\n");
  return summary;
}

std::string merge_csv(const std::vector<std::string>& paths, int* duplicates) {
  std::string out, header_line;
  std::vector<std::string> header;
  std::set<std::string> seen;
  int dropped = 0;
  for (const auto& path : paths) {
    std::string text;
    try {
      text = read_all(path);
    } catch (const IoError& e) {
      throw SuiteError(e.what());  // no such file, a directory, ...
    }
    size_t complete = 0;
    const auto records = csv_parse(text, &complete);
    if (records.empty()) throw SuiteError(path + ": empty (no header)");
    if (complete < text.size()) throw SuiteError(path + ": its last row is cut off");
    if (header.empty()) {
      header = records.front();
      for (size_t i = 0; i < header.size(); ++i) (header_line += i ? "," : "") += header[i];
      out = header_line + "\n";
    } else if (records.front() != header) {
      throw SuiteError(path + ": its header differs from " + paths.front() + "'s");
    }
    const IdColumns cols = id_columns(header, path);
    for (size_t i = 1; i < records.size(); ++i) {
      if (records[i].size() != header.size()) {
        throw SuiteError(path + ": row " + std::to_string(i + 1) + " has " +
                         std::to_string(records[i].size()) + " fields, the header " +
                         std::to_string(header.size()));
      }
      // Within one suite a row id is unique; rows of different suites are kept apart.
      if (!seen.insert(records[i][0] + '\x1f' + key_of(records[i], cols)).second) {
        ++dropped;
        continue;
      }
      std::string line;
      for (size_t c = 0; c < records[i].size(); ++c) {
        (line += c ? "," : "") += csv_escape(records[i][c]);
      }
      out += line + "\n";
    }
  }
  if (duplicates) *duplicates = dropped;
  return out;
}

void require_complete_shards(const std::vector<std::string>& paths) {
  struct Seen {
    std::string path, suite_hash, commit;
    int n = 0;
  };
  std::optional<Seen> first;
  std::map<int, std::string> shards;  // k -> the CSV that holds it
  for (const auto& path : paths) {
    const fs::path csv(path);
    std::string name = csv.filename().string();
    if (name.rfind("results", 0) != 0 || csv.extension() != ".csv") {
      throw SuiteError(path +
                       ": not a results[.shard-K-of-N].csv file, so it has no meta file "
                       "to check (--require-complete)");
    }
    name.replace(0, 7, "meta");
    name.replace(name.size() - 4, 4, ".json");
    const std::string meta_path = (csv.parent_path() / name).string();
    nlohmann::json meta;
    try {
      meta = nlohmann::json::parse(read_all(meta_path));
    } catch (const IoError& e) {
      throw SuiteError(std::string(e.what()) + " (the meta file of " + path + ")");
    } catch (const nlohmann::json::exception&) {
      throw SuiteError(meta_path + ": not valid JSON");
    }
    if (!meta.is_object()) throw SuiteError(meta_path + ": not a kinbench meta file");
    auto text_at = [&](const char* pointer) {
      const nlohmann::json::json_pointer at(pointer);
      const auto v = meta.contains(at) ? meta.at(at) : nlohmann::json();
      return v.is_string() ? v.get<std::string>() : std::string();
    };
    const std::string status = text_at("/status");
    if (status != "complete") {
      throw SuiteError(meta_path + ": the run is \"" + (status.empty() ? "?" : status) +
                       "\", not complete (resume it with the same command plus --resume)");
    }
    Seen s{path, text_at("/suite/hash"), text_at("/git/commit"), 1};
    int k = 1;
    if (const auto sh = meta.find("shard"); sh != meta.end() && sh->is_object()) {
      const auto number = [&](const char* key) {
        const auto v = sh->find(key);
        return v != sh->end() && v->is_number_integer() ? v->get<int>() : 0;
      };
      k = number("k");
      s.n = number("n");
    }
    if (!first) {
      first = s;
    } else if (s.suite_hash != first->suite_hash) {
      throw SuiteError(meta_path + ": suite " + s.suite_hash + ", but " + first->path + "'s is " +
                       first->suite_hash + ": shards of different suites");
    } else if (s.n != first->n) {
      throw SuiteError(meta_path + ": shard " + std::to_string(k) + " of " + std::to_string(s.n) +
                       ", but " + first->path + " is one of " + std::to_string(first->n));
    } else if (s.commit != first->commit) {
      throw SuiteError(meta_path + ": built from commit " + s.commit + ", " + first->path +
                       " from " + first->commit + ": shards of different builds");
    }
    if (k < 1 || k > s.n) throw SuiteError(meta_path + ": no valid shard k/n");
    if (const auto [it, fresh] = shards.emplace(k, path); !fresh) {
      throw SuiteError(path + ": shard " + std::to_string(k) + " again (also " + it->second + ")");
    }
  }
  if (first && static_cast<int>(shards.size()) != first->n) {
    std::string missing;
    for (int k = 1; k <= first->n && missing.size() < 60; ++k) {
      if (!shards.count(k)) missing += (missing.empty() ? "" : ", ") + std::to_string(k);
    }
    throw SuiteError("shards missing from the merge: " + missing + " (of " +
                     std::to_string(first->n) + ")");
  }
}

}  // namespace kinbench
