// rigid_correction metrics (names as in docs/design.md and the CSV's metric_<name> columns).
#pragma once

#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "problems/rigid_correction/kabsch.h"

namespace kinbench::rigid {

inline constexpr int kAllPairs = 2000;
inline constexpr int kPartners = 256;

struct Metrics {
  double sum_delta = 0.0;  // Σ |X − Y| over both poses (Choo 1983, Eq. 11)
  double f0 = 0.0;         // Σ |X − Y|² over both poses (Eq. 3)
  // max over pairs i < j of | |Y1i − Y1j| − |Y2i − Y2j| |: all pairs up to kAllPairs points,
  // beyond that the pairs of every point with kPartners evenly spaced points.
  double max_distance_mismatch = 0.0;
  // Against the generator's truth (NaN without one): estimation accuracy, not the verdict.
  double point_error = std::numeric_limits<double>::quiet_NaN();         // RMS |Y1_i − body_i|
  double rotation_error_deg = std::numeric_limits<double>::quiet_NaN();  // angle of Rᵀ R_true
};
// How far F0 is above the optimum is the verdict's objective_gap (core/verdict.h).

Metrics compute_metrics(const Data& data, const Correction& c);
// F0 alone (O(n)).
double correction_f0(const Data& data, const Correction& c);

std::vector<std::pair<std::string, double>> as_list(const Metrics& m);
const std::vector<std::string>& metric_names();

}  // namespace kinbench::rigid
