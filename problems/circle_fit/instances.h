// circle_fit instances: taught points (first = start and last = end, both exact; the points
// between approximate), their JSON form (docs/instances.md) and a seeded generator with truth.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace kinbench::circle {

struct Truth {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // the arc runs counterclockwise about it
  double radius = 1.0;
};

struct Data {
  std::string name;
  std::string source;
  Eigen::Matrix3Xd points;     // one column per point
  std::optional<double> step;  // arc length between path points
  std::optional<Truth> truth;

  int num_points() const { return static_cast<int>(points.cols()); }
  Eigen::Vector3d start() const { return points.col(0); }
  Eigen::Vector3d end() const { return points.col(points.cols() - 1); }
};

// RMS distance of the points from their centroid: the length every threshold of this problem
// is relative to.
double data_scale(const Data& data);

// Reads and validates an instance; throws InputError naming the fault.
Data from_json(const nlohmann::json& doc);
nlohmann::json to_json(const Data& data);

struct GeneratorParams {
  int num_points = 9;
  double radius = 1.0;
  double sweep_deg = 120.0;  // from start to end, 5 to 355
  double noise = 0.0;        // Gaussian σ on every coordinate of the points between
  std::uint64_t seed = 1;
};

// Random centre (in a cube of edge 2·radius about the origin), random plane and start angle,
// points evenly spaced in angle; noise on the points between only.
Data generate(const GeneratorParams& params);

}  // namespace kinbench::circle
