#include "problems/stewart_fk/instances.h"

#include <cmath>

#include "problems/instance.h"

namespace kinbench::stewart {
namespace {

// Joints off their plane by more than this fraction of the geometry's size are an error.
constexpr double kPlanarity = 1e-9;

Eigen::Matrix<double, 3, 7> joints(const nlohmann::json& doc, const char* key) {
  const auto points = read_points(doc, key);
  if (points.size() != 7) {
    throw InputError(std::string("\"") + key + "\" has " + std::to_string(points.size()) +
                     " joints, expected 7 (six legs and the extra sensor)");
  }
  Eigen::Matrix<double, 3, 7> m;
  for (int i = 0; i < 7; ++i) m.col(i) << points[i][0], points[i][1], points[i][2];
  return m;
}

void check_joints(const Eigen::Matrix<double, 3, 7>& m, const char* key) {
  const double size = (m.colwise() - m.rowwise().mean()).cwiseAbs().maxCoeff();
  if (!(size > 0.0)) throw InputError(std::string("all joints of \"") + key + "\" coincide");
  if (m.cwiseAbs().maxCoeff() > 1e100) {
    throw InputError(std::string("coordinates of \"") + key + "\" beyond 1e100 are not supported");
  }
  for (int i = 0; i < 7; ++i) {
    if (std::abs(m(2, i)) > kPlanarity * size) {
      throw InputError(std::string("joint ") + std::to_string(i + 1) + " of \"" + key +
                       "\" is off the plane z = 0 (z = " + shortest_text(m(2, i)) + ")");
    }
    for (int j = 0; j < i; ++j) {
      if ((m.col(i) - m.col(j)).norm() <= kPlanarity * size) {
        throw InputError(std::string("joints ") + std::to_string(j + 1) + " and " +
                         std::to_string(i + 1) + " of \"" + key + "\" coincide");
      }
    }
  }
}

}  // namespace

double length_scale(const Data& data) { return data.lengths.mean(); }

Eigen::Matrix3d cayley_rotation(const Eigen::Vector3d& c) {
  const double c1 = c(0), c2 = c(1), c3 = c(2);
  Eigen::Matrix3d R;
  R << 1 + c1 * c1 - c2 * c2 - c3 * c3, 2 * (c1 * c2 - c3), 2 * (c3 * c1 + c2),  //
      2 * (c2 * c1 + c3), 1 - c1 * c1 + c2 * c2 - c3 * c3, 2 * (c2 * c3 - c1),   //
      2 * (c3 * c1 - c2), 2 * (c3 * c2 + c1), 1 - c1 * c1 - c2 * c2 + c3 * c3;
  return R / (1 + c.squaredNorm());
}

Eigen::Matrix<double, 7, 1> leg_lengths(const Data& data, const Eigen::Vector3d& p,
                                        const Eigen::Matrix3d& R) {
  Eigen::Matrix<double, 7, 1> l;
  for (int i = 0; i < 7; ++i) l(i) = (p + R * data.platform.col(i) - data.base.col(i)).norm();
  return l;
}

Data from_json(const nlohmann::json& doc) {
  const InstanceHeader header = read_header(doc, "stewart_fk");
  Data d;
  d.name = header.name;
  d.source = header.source;
  d.base = joints(doc, "base");
  d.platform = joints(doc, "platform");
  check_joints(d.base, "base");
  check_joints(d.platform, "platform");
  if (!doc.contains("lengths")) throw InputError("missing key \"lengths\"");
  const auto& l = doc.at("lengths");
  if (!l.is_array() || l.size() != 7) {
    throw InputError("\"lengths\" must hold 7 numbers (six legs and the extra sensor)");
  }
  for (int i = 0; i < 7; ++i) {
    d.lengths(i) = read_finite(l[i], "\"lengths\"[" + std::to_string(i) + "]");
    if (!(d.lengths(i) > 0.0)) {
      throw InputError("\"lengths\"[" + std::to_string(i) + "] must be positive");
    }
  }
  if (doc.contains("truth")) {
    const auto& t = doc.at("truth");
    if (!t.is_object()) throw InputError("\"truth\" is not an object");
    d.truth = Truth{read_vector3(t, "p", "\"truth\""), read_vector3(t, "c", "\"truth\"")};
  }
  return d;
}

nlohmann::json to_json(const Data& d) {
  nlohmann::json doc = header_json("stewart_fk", d.name, d.source);
  doc["base"] = points_json(d.base);
  doc["platform"] = points_json(d.platform);
  doc["lengths"] = std::vector<double>(d.lengths.data(), d.lengths.data() + 7);
  if (d.truth) {
    doc["truth"] = {{"p", {d.truth->p(0), d.truth->p(1), d.truth->p(2)}},
                    {"c", {d.truth->c(0), d.truth->c(1), d.truth->c(2)}}};
  }
  return doc;
}

}  // namespace kinbench::stewart
