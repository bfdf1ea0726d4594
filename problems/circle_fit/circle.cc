#include "problems/circle_fit/circle.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace kinbench::circle {
namespace {

// Angle of p about the circle's normal, measured from e_start, in [0, 2π).
double angle_of(const Circle& c, const Eigen::Vector3d& e_start, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - c.center;
  const double a = std::atan2(c.normal.cross(e_start).dot(d), e_start.dot(d));
  return a < 0.0 ? a + 2.0 * M_PI : a;
}

Eigen::Vector3d in_plane_direction(const Circle& c, const Eigen::Vector3d& p) {
  Eigen::Vector3d d = p - c.center;
  d -= d.dot(c.normal) * c.normal;
  return d.normalized();
}

}  // namespace

double distance_to_circle(const Circle& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - c.center;
  const double z = d.dot(c.normal);
  const double rho = (d - z * c.normal).norm();
  // Not std::hypot (a tenth of circle_fit's judgement): its guard against overflow of the
  // squares buys nothing where every caller squares the distance next.
  const double w = rho - c.radius;
  return std::sqrt(z * z + w * w);
}

Arc arc_for(const Circle& c, const Data& data) {
  Arc arc;
  arc.circle = c;
  arc.e_start = in_plane_direction(c, data.start());
  const double end_angle = angle_of(c, arc.e_start, data.end());
  // A point's angle is below the end's when, in the plane's coordinates (x, y) along e_start
  // and normal × e_start, it lies in an earlier half-turn ([0, π) before [π, 2π)), or in the
  // same one with a positive cross product: angle_of's comparison without an atan2 per point.
  const Eigen::Vector3d e2 = c.normal.cross(arc.e_start);
  const Eigen::Vector3d de = data.end() - c.center;
  const double xe = arc.e_start.dot(de), ye = e2.dot(de);
  auto second_half = [](double x, double y) { return y < 0.0 || (y == 0.0 && x < 0.0); };
  const bool end_second = second_half(xe, ye);
  int inside = 0;
  const int between = data.num_points() - 2;
  for (int i = 1; i + 1 < data.num_points(); ++i) {
    const Eigen::Vector3d d = data.points.col(i) - c.center;
    const double x = arc.e_start.dot(d), y = e2.dot(d);
    const bool second = second_half(x, y);
    if (second != end_second ? !second : x * ye - y * xe > 0.0) ++inside;
  }
  // A tie (as many points on each arc) takes the minor arc.
  const bool minor_is_ccw = end_angle <= M_PI;
  if (2 * inside > between || (2 * inside == between && minor_is_ccw)) {
    arc.sweep = end_angle;
  } else {  // the points lie on the other arc: run clockwise, i.e. about −normal
    arc.circle.normal = -c.normal;
    arc.sweep = 2.0 * M_PI - end_angle;
  }
  return arc;
}

Path sample_path(const Arc& arc, const Data& data, std::optional<double> step) {
  const double length = arc.sweep * arc.circle.radius;
  const int default_segments = std::max(8, static_cast<int>(std::lround(arc.sweep * 180.0 / M_PI)));
  int segments = default_segments;
  if (step) {
    segments = static_cast<int>(
        std::min<double>(kMaxPathSegments, std::max(1.0, std::ceil(length / *step))));
  }
  const Eigen::Vector3d e2 = arc.circle.normal.cross(arc.e_start);
  Path path;
  path.step = length / segments;
  path.points.reserve(segments + 1);
  path.points.push_back(data.start());
  for (int k = 1; k < segments; ++k) {
    const double a = arc.sweep * k / segments;
    path.points.push_back(arc.circle.center +
                          arc.circle.radius * (std::cos(a) * arc.e_start + std::sin(a) * e2));
  }
  path.points.push_back(data.end());
  return path;
}

Metrics circle_metrics(const Data& data, const Circle& c) {
  Metrics m;
  const int between = data.num_points() - 2;
  double sum = 0.0;
  for (int i = 1; i + 1 < data.num_points(); ++i) {
    const double d = distance_to_circle(c, data.points.col(i));
    sum += d * d;
    m.max_distance = std::max(m.max_distance, d);
  }
  m.sum_squared_distance = sum;
  m.rms_distance = std::sqrt(sum / between);
  m.endpoint_error =
      std::max(distance_to_circle(c, data.start()), distance_to_circle(c, data.end()));
  if (data.truth) {
    m.center_error = (c.center - data.truth->center).norm();
    m.radius_error = std::abs(c.radius - data.truth->radius);
    // Oriented normals: a circle run the wrong way round is an error of the path. atan2 keeps
    // full precision near 0 (acos(1 − δ) resolves no angle below ~1e-8 rad).
    const Eigen::Vector3d& t = data.truth->normal;
    m.normal_error_deg = std::atan2(c.normal.cross(t).norm(), c.normal.dot(t)) * 180.0 / M_PI;
  }
  return m;
}

const std::vector<std::string>& metric_names() {
  static const std::vector<std::string> names = {
      "rms_distance", "max_distance", "endpoint_error",  "condition",
      "center_error", "radius_error", "normal_error_deg"};
  return names;
}

std::vector<std::pair<std::string, double>> as_list(const Metrics& m) {
  return {{"rms_distance", m.rms_distance},     {"max_distance", m.max_distance},
          {"endpoint_error", m.endpoint_error}, {"center_error", m.center_error},
          {"radius_error", m.radius_error},     {"normal_error_deg", m.normal_error_deg}};
}

}  // namespace kinbench::circle
