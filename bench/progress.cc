#include "bench/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <string>

namespace kinbench {
namespace {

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

}  // namespace

Progress::Progress(bool enabled, int rows_total, Clock::time_point started)
    : enabled_(enabled),
      tty_(enabled && isatty(STDERR_FILENO)),
      rows_total_(rows_total),
      started_(started),
      last_report_(Clock::now()) {}

void Progress::report(bool final) {
  if (!enabled_) return;
  const double elapsed = std::chrono::duration<double>(Clock::now() - started_).count();
  const double eta =
      rows_done_ > 0 ? elapsed * (rows_total_ - rows_done_) / rows_done_ : std::nan("");
  if (tty_) {
    const int width = 30;
    const int filled = rows_total_ > 0 ? width * rows_done_ / rows_total_ : width;
    std::fprintf(stderr, "\r[%s%s] %d/%d rows  %s elapsed  ETA %s   ",
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                 rows_done_, rows_total_, duration_text(elapsed).c_str(),
                 duration_text(eta).c_str());
    if (final) std::fputc('\n', stderr);
  } else if (final || Clock::now() - last_report_ > std::chrono::seconds(5)) {
    std::fprintf(stderr, "kinbench: %d/%d rows, %s elapsed, ETA %s\n", rows_done_, rows_total_,
                 duration_text(elapsed).c_str(), duration_text(eta).c_str());
    last_report_ = Clock::now();
  }
}

}  // namespace kinbench
