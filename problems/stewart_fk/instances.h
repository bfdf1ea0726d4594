// stewart_fk instances: a 6-6 Stewart platform with planar base and platform, six legs and one
// extra linear sensor (the 7th pair), and the seven measured lengths (docs/instances.md).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace kinbench::stewart {

struct Truth {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();  // platform origin in base coordinates
  Eigen::Vector3d c = Eigen::Vector3d::Zero();  // Cayley vector (Lee & Shim, Eq. 3–5)
};

struct Data {
  std::string name;
  std::string source;
  Eigen::Matrix<double, 3, 7> base;      // a_i, z = 0 (one column per joint)
  Eigen::Matrix<double, 3, 7> platform;  // b_i, z = 0
  Eigen::Matrix<double, 7, 1> lengths;   // L_1..L_6 legs, L_7 the extra sensor
  std::optional<Truth> truth;
};

// Mean of the seven lengths: the length thresholds of this problem are relative to.
double length_scale(const Data& data);

// Reads and validates an instance; throws InputError naming the fault.
Data from_json(const nlohmann::json& doc);
nlohmann::json to_json(const Data& data);

// A random non-symmetric planar geometry and a pose above the base, lengths from the pose,
// Gaussian noise σ = `noise` on L7 (or on all lengths with noise_all = 1). Parameters (all
// optional): seed, noise, noise_all, rotation_deg (largest rotation), radius (base size).
Data generate(const nlohmann::json& params);

// A smooth trajectory of `steps` poses on the geometry of generate(params): the position moves
// on a closed loop of 0.1 the base radius about the first pose, the rotation turns steadily by
// up to 20° about a fixed axis; each step's lengths get their own noise. A suite solves the
// steps in order with the previous step's result as the initial guess (init `previous`).
std::vector<Data> generate_trajectory(const nlohmann::json& params, int steps);

// R = (I − C)⁻¹(I + C) of Eq. 3–5 for the Cayley vector c.
Eigen::Matrix3d cayley_rotation(const Eigen::Vector3d& c);
// The leg lengths |p + R b_i − a_i| of a pose.
Eigen::Matrix<double, 7, 1> leg_lengths(const Data& data, const Eigen::Vector3d& p,
                                        const Eigen::Matrix3d& R);

}  // namespace kinbench::stewart
