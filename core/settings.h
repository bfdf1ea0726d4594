// The settings that decide a row (docs/design.md, "Row settings"), and every default of them,
// each named here once. A row's settings are resolved once, for its job, from the command line
// over the suite's group over the suite over these defaults (RowSettingsLayer::over), and
// written into the row (the CSV's repeats, target_gap, time_limit_s, max_iterations columns),
// so that every verdict and gap can be recomputed from its row alone.
#pragma once

#include <optional>

namespace kinbench {

// The verdict target: an answer is `ok` when its objective gap to the instance's reference is
// at most this (core/verdict.h; suite key target_gap, `--target-gap`).
inline constexpr double kDefaultTargetGap = 1e-6;
// The iteration cap of a solve (suite key max_iterations, `--max-iterations`).
inline constexpr int kDefaultMaxIterations = 1000;
// The time limit of one `kinbench solve` (and of a SolveOptions nobody set).
inline constexpr double kSolveTimeLimit = 60.0;
// The time limit of each solve of a suite that sets none (suite key time_limit_s).
inline constexpr double kSuiteTimeLimit = 10.0;
// The timed solves of a suite's row that sets none (suite key repeats), after one warm-up.
inline constexpr int kSuiteRepeats = 5;
// The time limit of each solve of `kinbench check-backend`.
inline constexpr double kCheckBackendTimeLimit = 20.0;

// What one row ran under.
struct RowSettings {
  int repeats = kSuiteRepeats;  // timed solves after the warm-up (0: the one solve of `solve`)
  double time_limit_s = kSuiteTimeLimit;
  int max_iterations = kDefaultMaxIterations;
  double target_gap = kDefaultTargetGap;
};

// One layer of settings (the command line, a suite, one of its groups): what it sets.
struct RowSettingsLayer {
  std::optional<int> repeats;
  std::optional<double> time_limit_s;
  std::optional<int> max_iterations;
  std::optional<double> target_gap;

  bool empty() const { return !repeats && !time_limit_s && !max_iterations && !target_gap; }
  // What this layer sets, over `below` for the rest.
  RowSettings over(const RowSettings& below) const {
    return {repeats.value_or(below.repeats), time_limit_s.value_or(below.time_limit_s),
            max_iterations.value_or(below.max_iterations), target_gap.value_or(below.target_gap)};
  }
  // This layer over `below`, a layer again: what either sets, this one first.
  RowSettingsLayer over(const RowSettingsLayer& below) const {
    return {repeats ? repeats : below.repeats, time_limit_s ? time_limit_s : below.time_limit_s,
            max_iterations ? max_iterations : below.max_iterations,
            target_gap ? target_gap : below.target_gap};
  }
};

}  // namespace kinbench
