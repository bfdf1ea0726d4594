// The machine yardstick (issue 29, item 5; bench/yardstick.h): the kernel's answers, its timing,
// the machine-state reader on a fake tree, meta.json "yardstick" of a run (complete, resumed,
// interrupted), and --pin (bench/worker_pool.h).
#include "bench/yardstick.h"

#include <gtest/gtest.h>
#include <sched.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "bench/runner.h"
#include "bench/suite.h"
#include "bench/worker_pool.h"
#include "testing/faulty_solvers.h"
#include "testing/scratch.h"

namespace kinbench {
namespace {

namespace fs = std::filesystem;
using testing::slurp;

// The kernel's checksum is the sum of every answer; each part's answers are the values its data
// were made from, so the sum follows from the kernel's definition alone:
//   decay fits: 4 starts x sum_k (2 + 0.05k) + (0.8 + 0.03k) + (0.4 - 0.01k), k < 40
//               = 4 (40 * 3.2 + 0.07 * 780)                                     = 730.4
//   spheres:    sum_k (0.3 + 0.1k) + (-1.2 + 0.05k) + (0.8 - 0.07k) + (1.7 + 0.1k), k < 16
//               = 16 * 1.6 + 0.18 * 120                                          = 47.2
//   LLT:        sum_i (i mod 7) - 3 + 0.25, i < 120: 17 whole cycles sum to 0, i = 119 gives
//               -3, and 120 * 0.25 = 30                                          = 27
//   QR:         sum_i 1 - 0.03 i, i < 60 = 60 - 0.03 * 1770                      = 6.9
//   kinematics: sum_k q1 = sum_k -2 + 4k/3999 = 0, k < 4000; sum_k q2 = sum_k 0.2 + 2.5 (k mod
//               17) / 16 = 800 + 2.5 (235 * 136 + 10) / 16                       = 5795.3125
constexpr double kKernelChecksum = 730.4 + 47.2 + 27.0 + 6.9 + 5795.3125;

TEST(Yardstick, TheKernelsAnswersAreTheOnesItsDataWereMadeFrom) {
  const YardstickAnswer answer = yardstick_kernel();
  EXPECT_EQ(answer.error, "");
  // Each of its ~4400 answers is within ~1e-12 of the exact one (zero-residual fits, well
  // conditioned solves); 1e-6 bounds their sum's error with room.
  EXPECT_NEAR(answer.checksum, kKernelChecksum, 1e-6);
  EXPECT_NE(std::string(kYardstickKernel).find("kinbench-yardstick-1: "), std::string::npos);
}

TEST(Yardstick, AMeasurementIsTheMedianOfItsTimedSamplesAfterAWarmUp) {
  int passes = 0;
  const auto counted = [&] {
    ++passes;
    return yardstick_kernel();
  };
  const nlohmann::json m = measure_yardstick(5, "/nonexistent-root", counted);
  EXPECT_EQ(passes, 6);  // one warm-up, five timed
  ASSERT_TRUE(m["kernel_s"].is_number()) << m.dump();
  const double kernel_s = m["kernel_s"];
  EXPECT_GT(kernel_s, 0.0);
  EXPECT_TRUE(std::isfinite(kernel_s));
  ASSERT_EQ(m["samples_s"].size(), 5u);
  std::vector<double> samples = m["samples_s"];
  std::sort(samples.begin(), samples.end());
  EXPECT_EQ(kernel_s, samples[2]);
  EXPECT_TRUE(m["at"].is_string());
  EXPECT_FALSE(m.contains("error"));
}

// A kernel whose answer is wrong gives no time at all: kernel_s null, no samples, the error,
// and a yardstick without a unit.
TEST(Yardstick, AWrongAnswerIsAnErrorNeverATime) {
  const nlohmann::json m = measure_yardstick(3, "/nonexistent-root", [] {
    return YardstickAnswer{1.0, "the sphere fit ended elsewhere"};
  });
  EXPECT_TRUE(m["kernel_s"].is_null());
  EXPECT_EQ(m["samples_s"], nlohmann::json::array());
  EXPECT_EQ(m["error"], "wrong answer: the sphere fit ended elsewhere");
  const nlohmann::json good = measure_yardstick(1, "/nonexistent-root");
  EXPECT_TRUE(yardstick_json(m, nullptr)["unit_s"].is_null());
  EXPECT_TRUE(yardstick_json(good, m)["unit_s"].is_null());
  EXPECT_TRUE(yardstick_json(m, good)["unit_s"].is_null());
}

TEST(Yardstick, TheUnitIsTheSmallerOfStartAndEndOrTheStartAlone) {
  const nlohmann::json start = {{"kernel_s", 0.002}}, end = {{"kernel_s", 0.004}};
  const nlohmann::json both = yardstick_json(start, end);
  EXPECT_EQ(both["kernel"], kYardstickKernel);
  EXPECT_DOUBLE_EQ(both["unit_s"].get<double>(), 0.002);
  EXPECT_DOUBLE_EQ(yardstick_json(end, start)["unit_s"].get<double>(), 0.002);
  EXPECT_EQ(both["start"], start);
  EXPECT_EQ(both["end"], end);
  const nlohmann::json alone = yardstick_json(start, nullptr);
  EXPECT_EQ(alone["unit_s"], 0.002);
  EXPECT_TRUE(alone["end"].is_null());
}

class MachineState : public testing::ScratchDirTest {
 protected:
  void file(const std::string& path, const std::string& text) {
    fs::create_directories((dir_ / path).parent_path());
    write(path, text);
  }
};

TEST_F(MachineState, EveryFieldIsNullWhereNothingCanBeRead) {
  for (const std::string& root : {dir_.string(), (dir_ / "missing").string()}) {
    const nlohmann::json s = machine_state(root);
    for (const char* key : {"loadavg", "governor", "frequency_mhz", "max_frequency_mhz", "turbo",
                            "throttle_events"}) {
      ASSERT_TRUE(s.contains(key)) << key;
      EXPECT_TRUE(s[key].is_null()) << key << ": " << s[key];
    }
  }
  // A CPU directory with none of the files, and a loadavg that is no numbers.
  fs::create_directories(dir_ / "sys/devices/system/cpu/cpu0");
  file("proc/loadavg", "garbage\n");
  const nlohmann::json s = machine_state(dir_.string());
  EXPECT_TRUE(s["loadavg"].is_null());
  EXPECT_TRUE(s["frequency_mhz"].is_null());
  EXPECT_TRUE(s["throttle_events"].is_null());
}

TEST_F(MachineState, ReadsWhatTheTreeExposes) {
  const std::string cpu = "sys/devices/system/cpu/";
  file("proc/loadavg", "0.50 1.25 2.00 1/100 123\n");
  file(cpu + "cpu0/cpufreq/scaling_governor", "performance\n");
  file(cpu + "cpu0/cpufreq/scaling_cur_freq", "2400000\n");  // kHz
  file(cpu + "cpu0/cpufreq/cpuinfo_max_freq", "3500000\n");
  file(cpu + "cpu10/cpufreq/scaling_cur_freq", "1000000\n");
  file(cpu + "cpu10/cpufreq/scaling_max_freq", "3600000\n");  // no cpuinfo_max_freq here
  fs::create_directories(dir_ / cpu / "cpu1");                // no cpufreq
  file(cpu + "intel_pstate/no_turbo", "1\n");
  file(cpu + "cpufreq/boost", "1\n");  // intel_pstate's says it first
  file(cpu + "cpu0/thermal_throttle/core_throttle_count", "3\n");
  file(cpu + "cpu0/thermal_throttle/package_throttle_count", "4\n");
  file(cpu + "cpu1/thermal_throttle/core_throttle_count", "2\n");
  file(cpu + "cpu1/thermal_throttle/core_throttle_max_time_ms", "99\n");  // not a count
  file("proc/cpuinfo", "cpu MHz\t\t: 1.5\n");  // not read: sysfs has frequencies
  const nlohmann::json s = machine_state(dir_.string());
  EXPECT_EQ(s["loadavg"], nlohmann::json({0.5, 1.25, 2.0}));
  EXPECT_EQ(s["governor"], "performance");
  // cpu0, cpu1, cpu10 in numeric order; cpu1 exposes none.
  EXPECT_EQ(s["frequency_mhz"], nlohmann::json({2400.0, nullptr, 1000.0}));
  EXPECT_EQ(s["max_frequency_mhz"], 3600.0);
  EXPECT_EQ(s["turbo"], false);
  EXPECT_EQ(s["throttle_events"], 9);
}

TEST_F(MachineState, FallsBackToCpuinfoAndBoost) {
  file("proc/cpuinfo",
       "processor\t: 0\ncpu MHz\t\t: 2096.011\nprocessor\t: 1\ncpu MHz\t\t: 1800\n");
  file("sys/devices/system/cpu/cpufreq/boost", "1\n");
  const nlohmann::json s = machine_state(dir_.string());
  EXPECT_EQ(s["frequency_mhz"], nlohmann::json({2096.011, 1800.0}));
  EXPECT_EQ(s["turbo"], true);
  EXPECT_TRUE(s["governor"].is_null());
}

// A meta file's yardstick read back keeps its fields of the right type, and nothing else.
TEST(Yardstick, ReadBackKeepsOnlyItsFieldsOfTheirTypes) {
  const nlohmann::json tampered = {{"kernel", "k"},
                                   {"unit_s", "fast"},
                                   {"extra", {{"deep", 1}}},
                                   {"start",
                                    {{"at", "t"},
                                     {"kernel_s", 0.002},
                                     {"samples_s", {0.002, "x"}},
                                     {"turbo", 1},
                                     {"throttle_events", 4},
                                     {"frequency_mhz", {1000.0, nullptr}},
                                     {"bogus", true}}},
                                   {"end", 5}};
  const nlohmann::json y = checked_yardstick(tampered);
  EXPECT_EQ(y["kernel"], "k");
  EXPECT_TRUE(y["unit_s"].is_null());
  EXPECT_FALSE(y.contains("extra"));
  EXPECT_EQ(y["start"]["kernel_s"], 0.002);
  EXPECT_EQ(y["start"]["samples_s"], nlohmann::json({0.002}));
  EXPECT_TRUE(y["start"]["turbo"].is_null());
  EXPECT_EQ(y["start"]["throttle_events"], 4);
  EXPECT_EQ(y["start"]["frequency_mhz"], nlohmann::json({1000.0, nullptr}));
  EXPECT_FALSE(y["start"].contains("bogus"));
  EXPECT_TRUE(y["end"].is_null());
  EXPECT_TRUE(checked_yardstick("text").is_null());
}

class RunYardstick : public testing::ScratchDirTest {
 protected:
  nlohmann::json meta(const std::string& out) {
    return nlohmann::json::parse(slurp(dir_ / out / "meta.json"));
  }
  static void expect_measurement(const nlohmann::json& m) {
    ASSERT_TRUE(m.is_object()) << m;
    EXPECT_TRUE(m["at"].is_string());
    ASSERT_TRUE(m["kernel_s"].is_number()) << m;
    EXPECT_GT(m["kernel_s"].get<double>(), 0.0);
    EXPECT_EQ(m["samples_s"].size(), static_cast<size_t>(kYardstickSamples));
    for (const char* key : {"loadavg", "governor", "frequency_mhz", "max_frequency_mhz", "turbo",
                            "throttle_events"}) {
      EXPECT_TRUE(m.contains(key)) << key;
    }
  }
  // One row: the paper suite's Kabsch on one instance.
  std::string tiny(const std::string& out) {
    return "run --suite paper --problem rigid_correction --solver kabsch --instance "
           "choo1983_case1 --no-progress --out " +
           (dir_ / out).string();
  }
};

TEST_F(RunYardstick, ACompleteRunTimesItAtItsStartAndItsEnd) {
  const auto first = run(tiny("out"));
  ASSERT_EQ(first.code, 0) << first.err;
  const nlohmann::json m = meta("out");
  const nlohmann::json& y = m["yardstick"];
  EXPECT_EQ(y["kernel"], kYardstickKernel);
  expect_measurement(y["start"]);
  expect_measurement(y["end"]);
  EXPECT_DOUBLE_EQ(y["unit_s"].get<double>(), std::min(y["start"]["kernel_s"].get<double>(),
                                                       y["end"]["kernel_s"].get<double>()));
  EXPECT_EQ(m["jobs"]["pin"], false);
  ASSERT_EQ(m["sessions"].size(), 1u);
  EXPECT_EQ(m["sessions"][0]["yardstick"], y);

  // A resumed run is a session with its own yardstick; the first one's stays in its entry.
  const auto again = run(tiny("out") + " --resume");
  ASSERT_EQ(again.code, 0) << again.err;
  const nlohmann::json r = meta("out");
  ASSERT_EQ(r["sessions"].size(), 2u);
  EXPECT_EQ(r["sessions"][0]["yardstick"], y);
  EXPECT_EQ(r["sessions"][1]["yardstick"], r["yardstick"]);
  expect_measurement(r["yardstick"]["end"]);
  EXPECT_NE(r["yardstick"]["start"]["samples_s"], y["start"]["samples_s"]);
}

// A shard is a run: its meta file has its own.
TEST_F(RunYardstick, AShardHasItsOwn) {
  const auto shard = run(tiny("out") + " --shard 1/2");
  ASSERT_EQ(shard.code, 0) << shard.err;
  const nlohmann::json m = nlohmann::json::parse(slurp(dir_ / "out" / "meta.shard-1-of-2.json"));
  expect_measurement(m["yardstick"]["start"]);
  expect_measurement(m["yardstick"]["end"]);
}

// An interrupted run has no end measurement, and its unit is the start's.
TEST_F(RunYardstick, AnInterruptedRunHasNoEnd) {
  testing::register_faulty_solvers();
  const fs::path suite_file = write("hang.toml", std::string(R"(repeats = 1
time_limit_s = 30
[[group]]
problem = "rigid_correction"
formulations = ["reduced"]
solvers = ["test:hang"]
files = [")") + KINBENCH_SOURCE_DIR +
                                                     "/problems/rigid_correction/instances/"
                                                     "choo1983_case1.json\"]\n");
  const Suite suite = read_suite(suite_file.string(), dir_.string());
  RunOptions options;
  options.out_dir = (dir_ / "out").string();
  options.progress = false;
  // The interrupt once the run has started (meta.json written: its handlers are in place) and
  // its worker hangs.
  std::atomic<bool> done = false;
  std::thread interrupter([&] {
    for (int i = 0; i < 600 && !done; ++i) {
      if (fs::exists(dir_ / "out" / "meta.json")) {
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        kill(getpid(), SIGINT);
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  const RunSummary summary = run_suite(suite, options);
  done = true;
  interrupter.join();
  EXPECT_TRUE(summary.interrupted);
  const nlohmann::json m = meta("out");
  EXPECT_EQ(m["status"], "interrupted");
  expect_measurement(m["yardstick"]["start"]);
  EXPECT_TRUE(m["yardstick"]["end"].is_null());
  EXPECT_EQ(m["yardstick"]["unit_s"], m["yardstick"]["start"]["kernel_s"]);
  EXPECT_TRUE(m["sessions"][0]["yardstick"]["end"].is_null());
}

// --pin: recorded in meta.json; more workers than allowed CPUs refused in one line, exit 2.
TEST_F(RunYardstick, PinIsRecordedAndBoundedByTheAllowedCpus) {
  const auto pinned = run(tiny("out") + " --pin");
  ASSERT_EQ(pinned.code, 0) << pinned.err;
  EXPECT_EQ(meta("out")["jobs"]["pin"], true);
  const auto refused = run(tiny("many") + " --pin --jobs 100000");
  EXPECT_EQ(refused.code, 2);
  EXPECT_EQ(std::count(refused.err.begin(), refused.err.end(), '\n'), 1) << refused.err;
  EXPECT_NE(refused.err.find("--pin: 100000 workers"), std::string::npos) << refused.err;
  EXPECT_FALSE(fs::exists(dir_ / "many"));
}

// The CPUs this process may run on, in order.
std::vector<int> allowed() {
  cpu_set_t set;
  CPU_ZERO(&set);
  std::vector<int> cpus;
  if (sched_getaffinity(0, sizeof set, &set) != 0) return cpus;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &set)) cpus.push_back(c);
  }
  return cpus;
}

// What each worker's affinity was, as "<CPUs in its set> <the first of them>" per job.
std::vector<std::pair<int, int>> worker_affinities(bool pin, int workers) {
  const std::string kCase1 =
      KINBENCH_SOURCE_DIR "/problems/rigid_correction/instances/choo1983_case1.json";
  const nlohmann::json group = {{"problem", "rigid_correction"},
                                {"formulations", nlohmann::json::array({"reduced"})},
                                {"solvers", nlohmann::json::array({"kabsch", "ceres", "tiny"})},
                                {"files", nlohmann::json::array({kCase1})}};
  const Suite s = suite_from_json({{"name", "pin"}, {"group", nlohmann::json::array({group})}},
                                  "the test", ".");
  const std::vector<Job> jobs = expand(s);
  WorkerSettings settings{s.name, {suite_params(s), suite_metrics(s)}};
  settings.workers = workers;
  settings.jobs_per_worker = 1;  // a fresh worker for every job: replacements are pinned too
  settings.pin = pin;
  settings.execute = [](const Job& job, const std::function<void(const std::string&)>& emit) {
    cpu_set_t set;
    CPU_ZERO(&set);
    sched_getaffinity(0, sizeof set, &set);
    int first = -1;
    for (int c = 0; c < CPU_SETSIZE && first < 0; ++c) first = CPU_ISSET(c, &set) ? c : -1;
    for (size_t k = 0; k < job.rows.size(); ++k) {
      emit(std::to_string(CPU_COUNT(&set)) + " " + std::to_string(first));
    }
  };
  settings.failure_text = [](const Job&, size_t, Status, const std::string& reason) {
    return "failed " + reason;
  };
  std::vector<std::pair<int, int>> out;
  WorkerEvents events;
  events.row = [&](const Job&, size_t, const std::string& row) {
    int count = -1, first = -1;
    EXPECT_EQ(std::sscanf(row.c_str(), "%d %d", &count, &first), 2) << row;
    out.emplace_back(count, first);
  };
  events.reference = [](const Job&, const Instance&) {};
  events.stop = [] { return false; };
  events.tick = [] {};
  std::vector<size_t> queue(jobs.size());
  for (size_t j = 0; j < jobs.size(); ++j) queue[j] = j;
  run_workers(jobs, queue, settings, events);
  EXPECT_EQ(out.size(), jobs.size());
  return out;
}

TEST(Pin, APinnedWorkerRunsOnOneCpuOfThoseAllowed) {
  const std::vector<int> cpus = allowed();
  ASSERT_FALSE(cpus.empty());
  const int workers = std::min<int>(2, static_cast<int>(cpus.size()));
  for (const auto& [count, first] : worker_affinities(true, workers)) {
    EXPECT_EQ(count, 1);
    // Worker slots 0 .. workers - 1 on the first `workers` allowed CPUs.
    EXPECT_NE(std::find(cpus.begin(), cpus.begin() + workers, first), cpus.begin() + workers)
        << first;
  }
  // One worker: always slot 0, the first allowed CPU, every replacement included.
  for (const auto& [count, first] : worker_affinities(true, 1)) {
    EXPECT_EQ(count, 1);
    EXPECT_EQ(first, cpus.front());
  }
  // Unpinned, a worker may run on every CPU its parent may.
  for (const auto& [count, first] : worker_affinities(false, workers)) {
    EXPECT_EQ(count, static_cast<int>(cpus.size()));
  }
}

}  // namespace
}  // namespace kinbench
