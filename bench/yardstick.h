// The machine yardstick (issue 29; docs/benchmarking.md, "The machine yardstick"): a fixed
// calibration kernel, timed at the start and at the end of every run and shard, beside what the
// machine says of its state (load, governor, frequencies, turbo, throttling). A run's times
// divided by its yardstick's unit_s are in yardstick units, comparable across machines and
// moments as far as the kernel's speed moves with the solves' (DIMACS's normalisation by a
// reference code timed on every participant's machine).
//
// The kernel is written here, on its own fixed data, and uses none of kinbench's problems or
// backends: a change of a model never moves the yardstick. A change of the kernel itself is a
// new kYardstickKernel name, so that times in two kernels are never compared.
//
//   const nlohmann::json start = measure_yardstick();       // {"at", "kernel_s", ...}
//   ... the run ...
//   meta["yardstick"] = yardstick_json(start, measure_yardstick());  // unit_s: the smaller
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

namespace kinbench {

// The kernel's name and version (meta.json "yardstick.kernel").
inline constexpr const char* kYardstickKernel =
    "kinbench-yardstick-1: 160 Ceres TinySolver AutoDiff exponential-decay fits (40 points, 3 "
    "parameters; 40 data sets x 4 starts) + 16 ceres::Problem AutoDiff sphere fits (32 points, "
    "4 parameters, DENSE_QR) + Eigen LLT and column-pivoting QR of fixed 120x120 and 160x60 "
    "systems + 4000 closed-form two-link inverse kinematics; single-threaded";

// Timed passes of one measurement (after one warm-up pass): its median is kernel_s.
inline constexpr int kYardstickSamples = 15;

// What one pass of the kernel computed: a checksum of every result (consumed, so that no part
// of the work can be optimised away), and why an answer is not the known one (empty: all are).
struct YardstickAnswer {
  double checksum = 0.0;
  std::string error;
};

// One pass of the kernel. Every part's answer is checked against the one its fixed data was
// made from (the exact minimisers of zero-residual fits, the solution a right-hand side was
// built from, the joint angles a target was built from).
YardstickAnswer yardstick_kernel();

// What the machine exposes of its state, read under `root` (empty: this machine; a test gives
// a fake tree): "loadavg" [1, 5, 15 min] (/proc/loadavg), "governor" (cpu0's
// cpufreq/scaling_governor), "frequency_mhz" (each CPU's cpufreq/scaling_cur_freq, null for a
// CPU without it; /proc/cpuinfo "cpu MHz" when no CPU has it), "max_frequency_mhz" (the largest
// cpufreq/cpuinfo_max_freq, else scaling_max_freq), "turbo" (intel_pstate/no_turbo inverted,
// else cpufreq/boost), "throttle_events" (every CPU's thermal_throttle/*_throttle_count,
// summed). Each is null where it cannot be read: never an error.
nlohmann::json machine_state(const std::string& root = "");

// One measurement: one warm-up pass of `kernel`, then `samples` timed passes (steady clock),
// then the machine's state. {"at" (UTC, when it began), "kernel_s" (the median), "samples_s"
// (in the order they ran), the machine_state fields}. When a pass's answer is wrong: "kernel_s"
// null, "samples_s" empty and "error" saying why, never a time of a wrong computation.
nlohmann::json measure_yardstick(int samples = kYardstickSamples, const std::string& root = "",
                                 const std::function<YardstickAnswer()>& kernel = yardstick_kernel);

// meta.json "yardstick": {"kernel", "unit_s", "start", "end"}. unit_s is the smaller of the
// start's and the end's kernel_s, the less disturbed of the two (the start's when `end` is null:
// a run that did not get to its end), null when either measurement has no kernel_s (a wrong
// answer). Not their mean: measured (issue 29), a run whose end measurement was 54 % slower than
// its start (every one of its 15 passes; a transient of this shared machine) while its solves
// were not, made every configuration 1.27x slower in yardstick units against a run of the same
// build.
nlohmann::json yardstick_json(const nlohmann::json& start, const nlohmann::json& end);

// A yardstick read back from a meta file (a resumed run's earlier sessions): its known fields,
// each of its type, and nothing else; null when it is not a yardstick object.
nlohmann::json checked_yardstick(const nlohmann::json& yardstick);

}  // namespace kinbench
