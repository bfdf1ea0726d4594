// A circle in space, distances to it, the arc from start to end and its path, and the
// circle_fit metrics.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "problems/circle_fit/instances.h"

namespace kinbench::circle {

struct Circle {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit
  double radius = 1.0;
};

// Orthogonal distance from p to the circle: sqrt(z² + (ρ − R)²), z the height over the
// circle's plane and ρ the distance from the axis.
double distance_to_circle(const Circle& c, const Eigen::Vector3d& p);

// The arc from start to end that holds the points between: the circle's normal is oriented so
// that the arc runs counterclockwise about it, `sweep` (radians, in (0, 2π)) is its angle, and
// `e_start` the unit direction from the centre to the start's projection on the plane.
struct Arc {
  Circle circle;
  double sweep = 0.0;
  Eigen::Vector3d e_start = Eigen::Vector3d::UnitX();
};

// Minor or major arc as the data say: the side where most of the points between lie.
Arc arc_for(const Circle& c, const Data& data);

struct Path {
  std::vector<Eigen::Vector3d> points;
  double step = 0.0;  // the arc length between consecutive points actually used
};

// At most this many segments: a step far below the arc's length is coarsened to it (and
// Path::step says so) rather than exhausting memory.
inline constexpr int kMaxPathSegments = 100000;

// Points along the arc spaced by at most `step` of arc length (default: the sweep in degrees,
// rounded, segments of about 1°, at least 8); the first is the data's start and the last its
// end, exactly.
Path sample_path(const Arc& arc, const Data& data, std::optional<double> step);

struct Metrics {
  double sum_squared_distance = 0.0;  // the objective (not a metric column)
  double rms_distance = 0.0;          // points between start and end to the fitted curve
  double max_distance = 0.0;
  double endpoint_error = 0.0;  // the larger distance of start and end from the curve
  double center_error = std::numeric_limits<double>::quiet_NaN();  // |c − c_true| (with truth)
  double radius_error = std::numeric_limits<double>::quiet_NaN();  // |R − R_true|
  double normal_error_deg = std::numeric_limits<double>::quiet_NaN();  // oriented normals
};

Metrics circle_metrics(const Data& data, const Circle& c);
// The metrics of an answer; the paper's solvers add `condition` (their sphere system's).
std::vector<std::pair<std::string, double>> as_list(const Metrics& m);
const std::vector<std::string>& metric_names();

}  // namespace kinbench::circle
