// rigid_correction instances: the measured points of a body in two poses, their JSON form
// (docs/instances.md) and a seeded generator with ground truth.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace kinbench::rigid {

struct Truth {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // pose2 = R * body + t
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Matrix3Xd body;  // noise-free points in pose 1
};

struct Data {
  std::string name;
  std::string source;
  Eigen::Matrix3Xd pose1;  // one column per point
  Eigen::Matrix3Xd pose2;  // the same points, same order
  std::optional<Truth> truth;

  int num_points() const { return static_cast<int>(pose1.cols()); }
};

// RMS distance of the points from their centroid, averaged over both poses: the length every
// threshold and tolerance of this problem is relative to.
double body_scale(const Data& data);

// Reads and validates an instance; throws InputError naming the fault.
Data from_json(const nlohmann::json& doc);
nlohmann::json to_json(const Data& data);

struct GeneratorParams {
  int num_points = 6;
  double size = 1.0;           // points uniform in a cube of this edge length
  double rotation_deg = 30.0;  // rotation angle about a random axis
  double translation = 1.0;    // length of the translation, random direction
  double noise = 0.01;         // standard deviation of the Gaussian noise on every coordinate
  std::uint64_t seed = 1;
};

// A synthetic instance with ground truth: random body, rotation and translation, independent
// noise on both poses. Deterministic for a given seed (std::mt19937_64 and libstdc++'s
// normal_distribution).
Data generate(const GeneratorParams& params);

}  // namespace kinbench::rigid
