#include "problems/rigid_correction/metrics.h"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

namespace kinbench::rigid {

Metrics compute_metrics(const Data& data, const Correction& c) {
  Metrics m;
  const int n = data.num_points();
  for (int i = 0; i < n; ++i) {
    const double e1 = (data.pose1.col(i) - c.pose1.col(i)).norm();
    const double e2 = (data.pose2.col(i) - c.pose2.col(i)).norm();
    m.sum_delta += e1 + e2;
    m.f0 += e1 * e1 + e2 * e2;
  }
  // Every pair up to kAllPairs points; beyond, every point against kPartners evenly spaced
  // ones (O(n), a lower bound of the all-pairs maximum: the verdict's rigidity test is O(n)
  // and exact, this is the metric).
  auto mismatch = [&](int i, int j) {
    const double d1 = (c.pose1.col(i) - c.pose1.col(j)).norm();
    const double d2 = (c.pose2.col(i) - c.pose2.col(j)).norm();
    m.max_distance_mismatch = std::max(m.max_distance_mismatch, std::abs(d1 - d2));
  };
  if (n <= kAllPairs) {
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) mismatch(i, j);
    }
  } else {
    for (int k = 0; k < kPartners; ++k) {
      const int j = static_cast<int>(static_cast<long long>(k) * n / kPartners);
      for (int i = 0; i < n; ++i) {
        if (i != j) mismatch(i, j);
      }
    }
  }
  if (data.truth && data.truth->body.cols() == n) {
    m.point_error = std::sqrt((c.pose1 - data.truth->body).colwise().squaredNorm().mean());
    const Eigen::AngleAxisd d(c.motion.R.transpose() * data.truth->R);
    m.rotation_error_deg = d.angle() * 180.0 / M_PI;
  }
  return m;
}

double correction_f0(const Data& data, const Correction& c) {
  return (data.pose1 - c.pose1).squaredNorm() + (data.pose2 - c.pose2).squaredNorm();
}

const std::vector<std::string>& metric_names() {
  static const std::vector<std::string> names = {"sum_delta", "f0", "max_distance_mismatch",
                                                 "point_error", "rotation_error_deg"};
  return names;
}

std::vector<std::pair<std::string, double>> as_list(const Metrics& m) {
  return {{"sum_delta", m.sum_delta},
          {"f0", m.f0},
          {"max_distance_mismatch", m.max_distance_mismatch},
          {"point_error", m.point_error},
          {"rotation_error_deg", m.rotation_error_deg}};
}

}  // namespace kinbench::rigid
