// rigid_correction metrics (names as in docs/design.md and the CSV's metric_<name> columns).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "problems/rigid_correction/kabsch.h"

namespace kinbench::rigid {

struct Metrics {
  double sum_delta = 0.0;              // Σ |X − Y| over both poses (Choo 1983, Eq. 11)
  double f0 = 0.0;                     // Σ |X − Y|² over both poses (Eq. 3)
  double max_distance_mismatch = 0.0;  // max over pairs i < j of | |Y1i − Y1j| − |Y2i − Y2j| |
  // (F0 − F0*) / F0* with F0* the exact optimum (kabsch); NaN when F0* is zero to rounding
  // (noise-free data), where a relative excess means nothing.
  double f0_excess = 0.0;
};

// `f0_exact` is kabsch's F0 for the same data.
Metrics compute_metrics(const Data& data, const Correction& c, double f0_exact);

std::vector<std::pair<std::string, double>> as_list(const Metrics& m);
const std::vector<std::string>& metric_names();

}  // namespace kinbench::rigid
