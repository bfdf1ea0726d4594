#include "bench/submit.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <vector>

#include "bench/io.h"
#include "core/outcome.h"  // shortest_text

extern char** environ;

namespace kinbench {
namespace {

// The array script: one shard per task. docs/cluster.md shows it rendered with its example
// values (tests/cli_test.cc checks the two agree), so change both together.
//
// The signal handling: SLURM sends the early SIGTERM (--signal=B:...) to this script alone; the
// trap passes it to kinbench's main process, which kills its workers, keeps every finished row
// and exits 130. scancel, a requeue and the time limit itself signal every process of the job
// at once, so kinbench may get two SIGTERMs (it exits 130 however many arrive). `wait` returns
// early (>128) when the trap runs, so it is repeated until kinbench's own exit status is known;
// 127 from a repeated wait means the status was already collected.
constexpr const char* kShardsTemplate = R"sbatch(#!/bin/bash
# One shard of a kinbench suite per array task, then `--resume` after a requeue.
#SBATCH --job-name=kinbench
#SBATCH --array=1-@SHARDS@
#SBATCH --cpus-per-task=@JOBS@
#SBATCH --time=@TIME@
@EXTRA@# A requeued task (node failure, preemption, scontrol requeue) reruns and resumes; its log
# is appended to, in a directory that must exist before sbatch.
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=@OUT@/slurm-%A_%a.log
# @LEAD@ s before the time limit, SIGTERM to this script alone: the trap passes it to kinbench.
#SBATCH --signal=B:TERM@@LEAD@
set -u
KB=@KB@
N=${SHARDS:-$SLURM_ARRAY_TASK_COUNT}  # set SHARDS when resubmitting some of the tasks
K=$SLURM_ARRAY_TASK_ID
echo "shard $K/$N on $(hostname) at $(date -u +%FT%TZ), restart ${SLURM_RESTART_COUNT:-0}"
"$KB" run --suite @SUITE@ --out @OUT@ --shard "$K/$N" --jobs "$SLURM_CPUS_PER_TASK" \
  --resume --no-progress@SETTINGS@ &
pid=$!
forwarded=0
trap 'forwarded=1; kill -TERM "$pid" 2>/dev/null' TERM  # to kinbench's main process only
wait "$pid"; rc=$?
while [ "$forwarded" -eq 1 ]; do  # the trap cut wait short: wait for kinbench's own exit
  forwarded=0; wait "$pid"; s=$?
  [ "$s" -eq 127 ] || rc=$s
done
echo "shard $K/$N: kinbench exited $rc at $(date -u +%FT%TZ)"
exit "$rc"
)sbatch";

constexpr const char* kMergeTemplate = R"sbatch(#!/bin/bash
# Merges the shards of a kinbench array job once every task has succeeded: refuses (exit 2)
# unless every shard's meta file says complete and shards 1..@SHARDS@ are all there.
#SBATCH --job-name=kinbench-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
@EXTRA@#SBATCH --output=@OUT@/merge.log
set -u
exec @KB@ merge --require-complete @OUT@/results.shard-{1..@SHARDS@}-of-@SHARDS@.csv \
  --out @OUT@/merged.csv
)sbatch";

std::string extra_lines(const SubmitSpec& spec) {
  std::string lines;
  if (!spec.partition.empty()) lines += "#SBATCH --partition=" + spec.partition + "\n";
  for (const auto& a : spec.sbatch_args) lines += "#SBATCH " + a + "\n";
  return lines;
}

// Replaces every @NAME@ in one pass (a value that holds '@' is never read as a token).
// The run flags of the overrides (" --repeats 1 --time-limit 2.5"), numbers in shortest text.
std::string settings_flags(const RowSettingsLayer& s) {
  std::string out;
  if (s.repeats) out += " --repeats " + std::to_string(*s.repeats);
  if (s.time_limit_s) out += " --time-limit " + shortest_text(*s.time_limit_s);
  if (s.max_iterations) out += " --max-iterations " + std::to_string(*s.max_iterations);
  if (s.target_gap) out += " --target-gap " + shortest_text(*s.target_gap);
  return out;
}

std::string render(const std::string& text, const SubmitSpec& spec) {
  const std::map<std::string, std::string> values = {
      {"EXTRA", extra_lines(spec)},
      {"SHARDS", std::to_string(spec.shards)},
      {"JOBS", std::to_string(spec.jobs)},
      {"TIME", spec.time},
      {"LEAD", std::to_string(signal_lead_seconds(slurm_time_seconds(spec.time)))},
      {"KB", shell_word(spec.kinbench)},
      {"SUITE", shell_word(spec.suite)},
      {"OUT", spec.out_dir},
      {"SETTINGS", settings_flags(spec.settings)}};
  std::string out;
  for (size_t i = 0; i < text.size();) {
    if (text[i] == '@') {
      const size_t end = text.find('@', i + 1);
      if (end != std::string::npos) {
        const auto v = values.find(text.substr(i + 1, end - i - 1));
        if (v != values.end()) {
          out += v->second;
          i = end + 1;
          continue;
        }
      }
    }
    out += text[i++];
  }
  return out;
}

// Characters an #SBATCH line and an unquoted shell word both take as they are.
bool plain(const std::string& s) {
  if (s.empty()) return false;
  for (unsigned char c : s) {
    if (!std::isalnum(c) && !std::strchr("/._-+:=,@", c)) return false;
  }
  return true;
}

struct Captured {
  int spawn_errno = 0;  // posix_spawnp failed (ENOENT: not on PATH)
  bool timed_out = false;
  int status = 0;  // waitpid status
  std::string out, err;
};

// Runs argv[0] from PATH with stdin closed, capturing stdout and stderr; killed after
// `timeout_s`.
Captured capture(const std::vector<std::string>& argv, double timeout_s) {
  Captured c;
  int out[2], err[2];
  if (pipe2(out, O_CLOEXEC) != 0) throw SubmitError(std::string("pipe: ") + std::strerror(errno));
  if (pipe2(err, O_CLOEXEC) != 0) {
    close(out[0]);
    close(out[1]);
    throw SubmitError(std::string("pipe: ") + std::strerror(errno));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, out[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err[1], 2);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  // sbatch gets the default disposition of the signals kinbench ignores (SIGPIPE, SIGXFSZ):
  // an ignored signal survives exec.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t defaults;
  sigemptyset(&defaults);
  sigaddset(&defaults, SIGPIPE);
  sigaddset(&defaults, SIGXFSZ);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGDEF);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, args[0], &actions, &attr, args.data(), environ);
  posix_spawnattr_destroy(&attr);
  posix_spawn_file_actions_destroy(&actions);
  close(out[1]);
  close(err[1]);
  if (rc != 0) {
    close(out[0]);
    close(err[0]);
    c.spawn_errno = rc;
    return c;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  pollfd fds[2] = {{out[0], POLLIN, 0}, {err[0], POLLIN, 0}};
  std::string* sinks[2] = {&c.out, &c.err};
  int open_fds = 2;
  while (open_fds > 0) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                          deadline - std::chrono::steady_clock::now())
                          .count();
    if (left <= 0) {
      c.timed_out = true;
      kill(pid, SIGKILL);
      break;
    }
    if (poll(fds, 2, static_cast<int>(std::min<long long>(left, 1000))) < 0 && errno != EINTR) {
      break;
    }
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      char buf[4096];
      const ssize_t n = read(fds[i].fd, buf, sizeof buf);
      if (n > 0 && sinks[i]->size() < (1 << 20)) {
        sinks[i]->append(buf, static_cast<size_t>(n));
      } else if (n == 0 || (n < 0 && errno != EINTR && errno != EAGAIN)) {
        close(fds[i].fd);
        fds[i].fd = -1;
        --open_fds;
      }
    }
  }
  for (auto& f : fds) {
    if (f.fd >= 0) close(f.fd);
  }
  while (waitpid(pid, &c.status, 0) < 0 && errno == EINTR) {
  }
  return c;
}

std::string first_line(std::string text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  const size_t nl = text.find('\n');
  return nl == std::string::npos ? text : text.substr(0, nl) + " ...";
}

// sbatch --parsable prints "jobid" or "jobid;cluster".
std::string sbatch(const std::vector<std::string>& args, const std::string& script,
                   double timeout_s, const std::string& already) {
  std::vector<std::string> argv = {"sbatch", "--parsable"};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.push_back(script);
  const Captured c = capture(argv, timeout_s);
  if (c.spawn_errno == ENOENT) {
    throw SubmitError(
        "sbatch is not on PATH: submit runs on a SLURM login node (Debian: "
        "apt-get install slurm-client; scripts/slurm-local starts a cluster here)" +
        already);
  }
  if (c.spawn_errno != 0) {
    throw SubmitError("cannot run sbatch: " + std::string(std::strerror(c.spawn_errno)) + already);
  }
  if (c.timed_out) {
    char secs[32];
    std::snprintf(secs, sizeof secs, "%g", timeout_s);
    throw SubmitError("sbatch did not answer in " + std::string(secs) +
                      " s (is slurmctld reachable? SLURM_CONF)" + already);
  }
  std::string id = c.out.substr(0, c.out.find_first_of(";\n"));
  const bool numeric = !id.empty() && std::all_of(id.begin(), id.end(), [](unsigned char ch) {
    return std::isdigit(ch);
  });
  if (!WIFEXITED(c.status) || WEXITSTATUS(c.status) != 0 || !numeric) {
    std::string why = first_line(c.err.empty() ? c.out : c.err);
    if (why.empty()) {
      why = WIFEXITED(c.status) ? "exit " + std::to_string(WEXITSTATUS(c.status))
                                : "killed by signal " + std::to_string(WTERMSIG(c.status));
    }
    throw SubmitError("sbatch refused " + script + ": " + why + already);
  }
  return id;
}

}  // namespace

long slurm_time_seconds(const std::string& text) {
  auto bad = [&](const std::string& why) {
    return std::invalid_argument("--time: '" + text + "' " + why +
                                 " (sbatch's formats: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S)");
  };
  if (text.empty() || text.size() > 32) throw bad("is not a time limit");
  long days = 0;
  std::string rest = text;
  const size_t dash = text.find('-');
  std::vector<long> parts;
  auto number = [&](const std::string& s) {
    if (s.empty() || s.size() > 9 ||
        !std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c); })) {
      throw bad("is not a time limit");
    }
    return std::stol(s);
  };
  if (dash != std::string::npos) {
    days = number(text.substr(0, dash));
    rest = text.substr(dash + 1);
  }
  for (size_t start = 0;;) {
    const size_t colon = rest.find(':', start);
    parts.push_back(number(rest.substr(start, colon - start)));
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  long s = 0;
  if (dash != std::string::npos) {
    if (parts.size() > 3) throw bad("has too many fields");
    const long mult[3] = {3600, 60, 1};
    for (size_t i = 0; i < parts.size(); ++i) s += parts[i] * mult[i];
    s += days * 86400;
  } else if (parts.size() == 1) {
    s = parts[0] * 60;
  } else if (parts.size() == 2) {
    s = parts[0] * 60 + parts[1];
  } else if (parts.size() == 3) {
    s = parts[0] * 3600 + parts[1] * 60 + parts[2];
  } else {
    throw bad("has too many fields");
  }
  if (s <= 0) throw bad("is no time");
  return s;
}

long signal_lead_seconds(long limit_s) {
  if (limit_s >= 600) return 120;
  return std::max(1L, limit_s / 5);
}

std::string shell_word(const std::string& word) {
  if (plain(word)) return word;
  std::string quoted = "'";
  for (char c : word) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

void check_submit_spec(const SubmitSpec& spec) {
  if (spec.shards < 1 || spec.shards > 1000000) {
    throw std::invalid_argument("--shards: " + std::to_string(spec.shards) +
                                " is not in 1..1000000");
  }
  if (spec.jobs < 1) throw std::invalid_argument("--jobs: must be at least 1");
  slurm_time_seconds(spec.time);
  // An #SBATCH line is read by sbatch, not by a shell: no quoting, and '%' is a pattern there.
  if (!plain(spec.out_dir)) {
    throw std::invalid_argument("--out: '" + spec.out_dir +
                                "' holds a character an #SBATCH --output line cannot take "
                                "(use letters, digits and / . _ - + : = , @)");
  }
  if (!spec.partition.empty() && !plain(spec.partition)) {
    throw std::invalid_argument("--partition: '" + spec.partition + "' is not a partition name");
  }
  for (const auto& a : spec.sbatch_args) {
    if (a.size() < 2 || a[0] != '-' || a.find_first_of("\r\n") != std::string::npos) {
      throw std::invalid_argument("--sbatch-arg: '" + a +
                                  "' is not one sbatch option (e.g. --account=NAME)");
    }
  }
}

std::string shards_script(const SubmitSpec& spec) {
  check_submit_spec(spec);
  return render(kShardsTemplate, spec);
}

std::string merge_script(const SubmitSpec& spec) {
  check_submit_spec(spec);
  return render(kMergeTemplate, spec);
}

SubmittedJobs submit_to_slurm(const SubmitSpec& spec, double timeout_s) {
  const std::string shards = shards_script(spec), merge = merge_script(spec);
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(spec.out_dir, ec);
  if (ec || !fs::is_directory(spec.out_dir)) {
    throw IoError(spec.out_dir + ": cannot create the output directory: " + ec.message());
  }
  const std::string shards_path = spec.out_dir + "/submit.sbatch";
  const std::string merge_path = spec.out_dir + "/merge.sbatch";
  write_file_atomic(shards_path, shards);
  write_file_atomic(merge_path, merge);
  SubmittedJobs jobs;
  jobs.array_job = sbatch({}, shards_path, timeout_s, "");
  jobs.merge_job =
      sbatch({"--dependency=afterok:" + jobs.array_job, "--kill-on-invalid-dep=yes"}, merge_path,
             timeout_s,
             "; the array job " + jobs.array_job + " was submitted (scancel it, or submit " +
                 merge_path + " with --dependency=afterok:" + jobs.array_job + " yourself)");
  return jobs;
}

}  // namespace kinbench
