#include "problems/rigid_correction/instances.h"

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "problems/instance.h"

namespace kinbench::rigid {
namespace {

Eigen::Matrix3Xd to_matrix(const std::vector<std::array<double, 3>>& points) {
  Eigen::Matrix3Xd m(3, points.size());
  for (size_t i = 0; i < points.size(); ++i) m.col(i) << points[i][0], points[i][1], points[i][2];
  return m;
}

double rms_radius(const Eigen::Matrix3Xd& points) {
  const Eigen::Vector3d c = points.rowwise().mean();
  return std::sqrt((points.colwise() - c).squaredNorm() / static_cast<double>(points.cols()));
}

// Points that are all one point up to rounding: their spread is zero or lost in the digits of
// their coordinates.
void check_not_coincident(const Eigen::Matrix3Xd& points, const char* pose) {
  const double magnitude = points.cwiseAbs().maxCoeff();
  // Squares and products of lengths must stay normal doubles (as in circle_fit).
  if (magnitude > 1e100) {
    throw InputError(std::string("coordinates of ") + pose +
                     " beyond 1e100 are not supported (products of them overflow)");
  }
  const double spread = rms_radius(points);
  if (!(spread > 1e-12 * magnitude) || spread == 0.0) {
    throw InputError(std::string("all points of ") + pose + " coincide");
  }
}

// Two measurements of one rigid body have about the same size; a pose a billion times smaller
// than the other is a collapsed (coincident) measurement of it, whatever the units.
void check_same_body(const Eigen::Matrix3Xd& a, const char* name_a, const Eigen::Matrix3Xd& b,
                     const char* name_b) {
  if (rms_radius(a) < 1e-9 * rms_radius(b)) {
    throw InputError(std::string("all points of ") + name_a + " coincide (its spread is below " +
                     "1e-9 of " + name_b + "'s)");
  }
}

Truth truth_from_json(const nlohmann::json& t, int n) {
  Truth truth;
  const auto& R = t.at("R");
  if (!R.is_array() || R.size() != 3) throw InputError("\"truth\".\"R\" is not a 3x3 matrix");
  for (int i = 0; i < 3; ++i) {
    if (!R[i].is_array() || R[i].size() != 3)
      throw InputError("\"truth\".\"R\" is not a 3x3 matrix");
    for (int j = 0; j < 3; ++j) truth.R(i, j) = read_finite(R[i][j], "\"truth\".\"R\" entry");
  }
  const auto& tv = t.at("t");
  if (!tv.is_array() || tv.size() != 3) throw InputError("\"truth\".\"t\" is not a 3-vector");
  for (int i = 0; i < 3; ++i) truth.t(i) = read_finite(tv[i], "\"truth\".\"t\" entry");
  truth.body = to_matrix(read_points(t, "body"));
  if (truth.body.cols() != n) {
    throw InputError("\"truth\".\"body\" has " + std::to_string(truth.body.cols()) +
                     " points, the poses have " + std::to_string(n));
  }
  return truth;
}

}  // namespace

double body_scale(const Data& data) {
  return 0.5 * (rms_radius(data.pose1) + rms_radius(data.pose2));
}

Data from_json(const nlohmann::json& doc) {
  const InstanceHeader header = read_header(doc, "rigid_correction");
  Data data;
  data.name = header.name;
  data.source = header.source;
  data.pose1 = to_matrix(read_points(doc, "pose1"));
  data.pose2 = to_matrix(read_points(doc, "pose2"));
  if (data.pose1.cols() != data.pose2.cols()) {
    throw InputError("\"pose1\" has " + std::to_string(data.pose1.cols()) +
                     " points but \"pose2\" has " + std::to_string(data.pose2.cols()));
  }
  if (data.pose1.cols() < 3) {
    throw InputError("a rigid body needs at least 3 points, found " +
                     std::to_string(data.pose1.cols()));
  }
  check_not_coincident(data.pose1, "pose1");
  check_not_coincident(data.pose2, "pose2");
  check_same_body(data.pose1, "pose1", data.pose2, "pose2");
  check_same_body(data.pose2, "pose2", data.pose1, "pose1");
  if (doc.contains("truth")) {
    try {
      data.truth = truth_from_json(doc.at("truth"), data.num_points());
    } catch (const nlohmann::json::exception& e) {
      throw InputError(std::string("\"truth\" is malformed: ") + e.what());
    }
  }
  return data;
}

nlohmann::json to_json(const Data& data) {
  nlohmann::json doc = header_json("rigid_correction", data.name, data.source);
  doc["pose1"] = points_json(data.pose1);
  doc["pose2"] = points_json(data.pose2);
  if (data.truth) {
    const auto& t = *data.truth;
    doc["truth"] = {
        {"R",
         {{t.R(0, 0), t.R(0, 1), t.R(0, 2)},
          {t.R(1, 0), t.R(1, 1), t.R(1, 2)},
          {t.R(2, 0), t.R(2, 1), t.R(2, 2)}}},
        {"t", {t.t(0), t.t(1), t.t(2)}},
        {"body", points_json(t.body)},
    };
  }
  return doc;
}

Data generate(const GeneratorParams& params) {
  std::mt19937_64 rng(params.seed);
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  std::normal_distribution<double> normal(0.0, 1.0);
  auto random_direction = [&] {
    Eigen::Vector3d v;
    do {
      v << normal(rng), normal(rng), normal(rng);
    } while (v.norm() < 1e-3);
    return Eigen::Vector3d(v.normalized());
  };

  Truth truth;
  truth.body.resize(3, params.num_points);
  for (int i = 0; i < params.num_points; ++i) {
    for (int k = 0; k < 3; ++k) truth.body(k, i) = params.size * uniform(rng);
  }
  const double angle = params.rotation_deg * M_PI / 180.0;
  truth.R = Eigen::AngleAxisd(angle, random_direction()).toRotationMatrix();
  truth.t = params.translation * random_direction();

  Data data;
  data.name =
      "random_n" + std::to_string(params.num_points) + "_seed" + std::to_string(params.seed);
  data.source = "kinbench rigid_correction generator";
  data.pose1 = truth.body;
  data.pose2 = (truth.R * truth.body).colwise() + truth.t;
  for (int i = 0; i < params.num_points; ++i) {
    for (int k = 0; k < 3; ++k) {
      data.pose1(k, i) += params.noise * normal(rng);
      data.pose2(k, i) += params.noise * normal(rng);
    }
  }
  data.truth = truth;
  return data;
}

}  // namespace kinbench::rigid
