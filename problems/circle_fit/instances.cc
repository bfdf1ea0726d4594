#include "problems/circle_fit/instances.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <random>

#include "problems/instance.h"

namespace kinbench::circle {
namespace {

// Relative size below which two points, or a spread, count as zero (verdicts are the same for
// the data scaled by 1e-6 or 1e6).
constexpr double kDegenerate = 1e-9;
// The supported range of lengths: squares and cubes of lengths stay normal doubles.
constexpr double kMaxCoordinate = 1e100;
constexpr double kMinScale = 1e-100;

Eigen::Matrix3Xd to_matrix(const std::vector<std::array<double, 3>>& points) {
  Eigen::Matrix3Xd m(3, points.size());
  for (size_t i = 0; i < points.size(); ++i) m.col(i) << points[i][0], points[i][1], points[i][2];
  return m;
}

void validate(const Data& d) {
  const int n = d.num_points();
  if (n < 3) throw InputError("a circle needs at least 3 points, found " + std::to_string(n));
  const double magnitude = d.points.cwiseAbs().maxCoeff();
  if (magnitude > kMaxCoordinate) {
    throw InputError("coordinates beyond 1e100 are not supported (products of them overflow)");
  }
  const double scale = data_scale(d);
  if (scale == 0.0 || !(scale > 1e-12 * magnitude)) throw InputError("all points coincide");
  if (scale < kMinScale) {
    throw InputError("the points span less than 1e-100: below the supported range");
  }
  if ((d.end() - d.start()).norm() <= kDegenerate * scale) {
    throw InputError("start and end coincide: the circle through them is not determined");
  }
  for (int i = 0; i + 1 < n; ++i) {
    if ((d.points.col(i + 1) - d.points.col(i)).norm() <= kDegenerate * scale) {
      throw InputError("points " + std::to_string(i) + " and " + std::to_string(i + 1) +
                       " coincide");
    }
  }
  const Eigen::Vector3d c = d.points.rowwise().mean();
  const Eigen::JacobiSVD<Eigen::Matrix3Xd> svd(d.points.colwise() - c);
  if (svd.singularValues()(1) <= kDegenerate * svd.singularValues()(0)) {
    throw InputError("all points are collinear: no circle passes through them");
  }
}

}  // namespace

double data_scale(const Data& data) {
  const Eigen::Vector3d c = data.points.rowwise().mean();
  // stableNorm: no overflow or underflow of the squares at extreme units. On a matrix, not an
  // expression: Eigen 3.4.0's stableNorm walks a 3×n expression (colwise() - c) as if it were
  // a vector, giving a wrong value in release builds (1.054 for 0.943 on three points) and an
  // assertion in debug ones.
  const Eigen::Matrix3Xd centred = data.points.colwise() - c;
  return centred.stableNorm() / std::sqrt(static_cast<double>(data.points.cols()));
}

Data from_json(const nlohmann::json& doc) {
  const InstanceHeader header = read_header(doc, "circle_fit");
  Data d;
  d.name = header.name;
  d.source = header.source;
  d.points = to_matrix(read_points(doc, "points"));
  if (doc.contains("step")) {
    d.step = read_finite(doc.at("step"), "\"step\"");
    if (!(*d.step > 0.0)) throw InputError("\"step\" must be positive");
  }
  validate(d);
  if (doc.contains("truth")) {
    const auto& t = doc.at("truth");
    if (!t.is_object()) throw InputError("\"truth\" is not an object");
    Truth truth;
    truth.center = read_vector3(t, "center", "\"truth\"");
    truth.normal = read_vector3(t, "normal", "\"truth\"");
    if (!(truth.normal.norm() > 0.0)) throw InputError("\"truth\".\"normal\" is zero");
    truth.normal.normalize();
    if (!t.contains("radius")) throw InputError("missing key \"truth\".\"radius\"");
    truth.radius = read_finite(t.at("radius"), "\"truth\".\"radius\"");
    d.truth = truth;
  }
  return d;
}

nlohmann::json to_json(const Data& d) {
  nlohmann::json doc = header_json("circle_fit", d.name, d.source);
  doc["points"] = points_json(d.points);
  if (d.step) doc["step"] = *d.step;
  if (d.truth) {
    doc["truth"] = {{"center", vector_json(d.truth->center)},
                    {"normal", vector_json(d.truth->normal)},
                    {"radius", d.truth->radius}};
  }
  return doc;
}

Data generate(const GeneratorParams& p) {
  std::mt19937_64 rng(p.seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  Truth t;
  t.radius = p.radius;
  t.center << p.radius * uniform(rng), p.radius * uniform(rng), p.radius * uniform(rng);
  Eigen::Vector3d axis;
  do {
    axis << normal(rng), normal(rng), normal(rng);
  } while (axis.norm() < 1e-3);
  t.normal = axis.normalized();
  // An orthonormal basis (e1, e2) of the plane, e1 × e2 = normal.
  const Eigen::Vector3d e1 = t.normal.unitOrthogonal();
  const Eigen::Vector3d e2 = t.normal.cross(e1);
  const double start = M_PI * uniform(rng), sweep = p.sweep_deg * M_PI / 180.0;

  Data d;
  d.name = "arc_n" + std::to_string(p.num_points) + "_sweep" +
           std::to_string(static_cast<int>(std::lround(p.sweep_deg))) + "_seed" +
           std::to_string(p.seed);
  d.source = "kinbench circle_fit generator";
  d.points.resize(3, p.num_points);
  for (int i = 0; i < p.num_points; ++i) {
    const double a = start + sweep * i / (p.num_points - 1);
    d.points.col(i) = t.center + p.radius * (std::cos(a) * e1 + std::sin(a) * e2);
    if (i > 0 && i + 1 < p.num_points) {
      for (int k = 0; k < 3; ++k) d.points(k, i) += p.noise * normal(rng);
    }
  }
  d.truth = t;
  return d;
}

}  // namespace kinbench::circle
