#pragma once
// `kinbench submit`: a suite as a SLURM job array (one shard per task) plus a merge that runs
// after every task succeeded. The array script is the one docs/cluster.md shows (a test renders
// it with the doc's values and compares the two line for line), so what users read is what
// runs.
#include <stdexcept>
#include <string>
#include <vector>

#include "core/settings.h"

namespace kinbench {

struct SubmitSpec {
  std::string kinbench;           // the binary the tasks run (absolute)
  std::string suite;              // a shipped suite's name, or a suite file (absolute)
  int shards = 1;                 // array tasks 1..shards, task K runs --shard K/shards
  std::string out_dir;            // results, meta files, logs, the scripts and merged.csv
  int jobs = 1;                   // workers per task, and the cores it asks for (--cpus-per-task)
  std::string time = "01:00:00";  // per task, in sbatch's --time formats
  std::string partition;          // empty: the cluster's default
  std::vector<std::string> sbatch_args;  // more #SBATCH options, for both jobs (--account=...)
  // The rows' settings every task's `run` overrides (--repeats, --time-limit, ...; the suite's
  // hash includes them, so that the shards and their merge agree).
  RowSettingsLayer settings;
};

// sbatch's --time formats: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S. Throws std::invalid_argument
// naming what is wrong; "0", "infinite" and "unlimited" are refused (a limit is what the
// signal lead is computed from).
long slurm_time_seconds(const std::string& text);

// Seconds before the limit at which SLURM sends the early SIGTERM: 120, or a fifth of a limit
// under 10 minutes (at least 1 s). SLURM checks time limits periodically, so the signal comes a
// few seconds late (docs/cluster.md, "Timing of signals").
long signal_lead_seconds(long limit_s);

// Throws std::invalid_argument for a spec sbatch would misread: a path with whitespace, quotes
// or '%' (an #SBATCH line is not a shell line), an option that does not start with '-'.
void check_submit_spec(const SubmitSpec& spec);

// The array script (submit.sbatch) and the merge script (merge.sbatch).
std::string shards_script(const SubmitSpec& spec);
std::string merge_script(const SubmitSpec& spec);

// `word` as one shell word: itself when it is made of safe characters, else single-quoted.
std::string shell_word(const std::string& word);

struct SubmittedJobs {
  std::string array_job, merge_job;
};

// Writes out_dir/{submit,merge}.sbatch (each whole or not at all) and submits them with
// sbatch: the merge with --dependency=afterok:<array> and --kill-on-invalid-dep=yes, so a
// failed or interrupted task cancels it rather than leaving it pending for ever. Throws
// SubmitError when sbatch is missing, does not answer in `timeout_s`, or refuses; the message
// says what was already submitted.
class SubmitError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
SubmittedJobs submit_to_slurm(const SubmitSpec& spec, double timeout_s = 120.0);

}  // namespace kinbench
