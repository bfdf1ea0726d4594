#include "core/trace.h"

#include <cmath>

namespace kinbench {

void Trace::begin() {
  start_ = Clock::now();
  started_ = true;
  excluded_s_ = 0.0;
}

double Trace::now() const {
  if (!started_) return 0.0;
  return std::chrono::duration<double>(Clock::now() - start_).count() - excluded_s_;
}

void Trace::record(const TraceCounts& counts, const double* x, std::size_t n) {
  const Clock::time_point entered = Clock::now();
  if (!started_) {
    start_ = entered;
    started_ = true;
  }
  TracePoint p;
  p.counts = counts;
  p.time_s = std::chrono::duration<double>(entered - start_).count() - excluded_s_;
  p.x.assign(x, x + n);
  ++calls_;
  bool keep = points_.size() < kTraceDensePoints;
  if (!keep && static_cast<double>(calls_) >= next_kept_) {
    keep = true;
    next_kept_ = std::ceil(static_cast<double>(calls_) * kTraceGrowth);
  } else if (keep) {
    next_kept_ = static_cast<double>(calls_ + 1);
  }
  if (keep) {
    points_.push_back(std::move(p));
    last_dropped_ = false;
  } else {
    last_ = std::move(p);
    last_dropped_ = true;
  }
  excluded_s_ += std::chrono::duration<double>(Clock::now() - entered).count();
}

void Trace::finish() {
  if (last_dropped_) points_.push_back(std::move(last_));
  last_dropped_ = false;
}

}  // namespace kinbench
