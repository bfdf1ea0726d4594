// The anytime record of one solve (docs/benchmarking.md, "Traces"): the iterates a backend's own
// hook sees (Ceres' IterationCallback, Ipopt's intermediate_callback, NLopt's objective, the GSL
// and TinySolver loops), each with its counts and its time since the solve began. The harness
// hands a Trace to a separate, untimed replay of a row (SolveOptions::trace), never to the timed
// repeats; what recording costs is kept off the trace's clock (benchopt's rule), so a point's
// time_s is the solver's own time to reach it. The harness then judges each recorded iterate
// with kinbench's objective (bench/trace_rows.h), outside every clock.
//
// Example (compiled by tests/header_examples.cmake):
//
//   #include "core/trace.h"
//
//   // A backend's loop: begin() where its solve clock starts, record() at each iterate.
//   void my_loop(kinbench::Trace* trace, std::vector<double>& x) {
//     if (trace) trace->begin();
//     for (int it = 1; it <= 3; ++it) {
//       x[0] *= 0.5;  // one step of the method
//       if (trace) trace->record({.iteration = it, .evaluations = it}, x.data(), x.size());
//     }
//   }
#pragma once

#include <chrono>
#include <cstddef>
#include <limits>
#include <vector>

namespace kinbench {

// What a backend knows at one iterate. Norms are the library's own, NaN where it gives none
// (docs/adding-a-backend.md, "Tracing", says which each backend reports).
struct TraceCounts {
  int iteration = 0;             // the backend's iteration count at this iterate (0: the start)
  int evaluations = 0;           // SolveResult::evaluations so far
  int jacobian_evaluations = 0;  // SolveResult::jacobian_evaluations so far
  double gradient_norm = std::numeric_limits<double>::quiet_NaN();
  double step_norm = std::numeric_limits<double>::quiet_NaN();
};

// One recorded iterate: its counts, its time on the trace's clock and its parameters.
struct TracePoint {
  TraceCounts counts;
  double time_s = 0.0;  // since begin(), the recording's own time excluded
  std::vector<double> x;
};

class Trace {
 public:
  // Points kept in full before the trace thins (kTraceDensePoints), and the growth of the call
  // count between kept points after that: a solve of 10⁶ evaluations keeps about 165 points, so
  // a trace's memory and rows stay bounded whatever the backend's cap (measured: with 200 and
  // 1.05, NLopt COBYLA's per-evaluation traces were 49 098 of the 64 932 lines of a 2892-row
  // run, 11 MB).
  static constexpr std::size_t kTraceDensePoints = 64;
  static constexpr double kTraceGrowth = 1.1;

  // Starts the clock: a backend calls it where its own solve clock starts (after its setup).
  // A record() before begin() begins the clock there.
  void begin();
  // Records the iterate `x` (`n` parameters of the formulation) with its counts. The time spent
  // here (the copy, the clock reads) is excluded from every later time_s. Calls beyond the dense
  // prefix are kept at geometrically spaced call counts; the last call is always kept
  // (finish() restores it).
  void record(const TraceCounts& counts, const double* x, std::size_t n);
  // Ends recording: keeps the last recorded call if thinning had dropped it.
  void finish();
  // The clock now: seconds since begin(), recording excluded (0 before begin()).
  double now() const;
  // Seconds the recording itself took (excluded from time_s).
  double excluded_s() const { return excluded_s_; }
  bool started() const { return started_; }
  std::size_t calls() const { return calls_; }
  const std::vector<TracePoint>& points() const { return points_; }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_{};
  bool started_ = false;
  double excluded_s_ = 0.0;
  std::size_t calls_ = 0;
  double next_kept_ = 0.0;  // the call count from which the next call is kept (after the prefix)
  std::vector<TracePoint> points_;
  TracePoint last_;  // the last call, when thinning dropped it
  bool last_dropped_ = false;
};

}  // namespace kinbench
