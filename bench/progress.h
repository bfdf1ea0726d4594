// The progress line of `kinbench run` on stderr: a bar with rows, elapsed time and ETA on a
// terminal, a line every 5 s otherwise.
#pragma once

#include <chrono>

namespace kinbench {

class Progress {
 public:
  using Clock = std::chrono::steady_clock;
  // `enabled` false: report() does nothing. `rows_total`: the rows this run will write;
  // `started`: when the run started (elapsed time counts from there).
  Progress(bool enabled, int rows_total, Clock::time_point started);
  void row_done() { ++rows_done_; }
  // `final`: the last report (a terminal's bar ends its line).
  void report(bool final);

 private:
  bool enabled_, tty_;
  int rows_total_, rows_done_ = 0;
  Clock::time_point started_, last_report_;
};

}  // namespace kinbench
