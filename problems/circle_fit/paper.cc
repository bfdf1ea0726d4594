#include "problems/circle_fit/paper.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <sstream>

namespace kinbench::circle {
namespace {

std::string format(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

}  // namespace

SphereFit paper_sphere(const Data& data, Frame frame) {
  // (In kRaw, nothing is rescaled: the published system in the data's own units.)
  SphereFit fit;
  const int n = data.num_points();
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double unit = 1.0;
  if (frame == Frame::kNormalized) {
    origin = data.points.rowwise().mean();
    unit = data_scale(data);
  }
  const Eigen::Matrix3Xd p = (data.points.colwise() - origin) / unit;

  // Eq. 10 and 12.
  Eigen::Matrix<double, 6, 4> A = Eigen::Matrix<double, 6, 4>::Zero();
  Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
  auto endpoint_row = [&](int row, const Eigen::Vector3d& q) {
    A.row(row) << q(0), q(1), q(2), 1.0;
    b(row) = -q.squaredNorm();
  };
  endpoint_row(0, p.col(0));
  endpoint_row(5, p.col(n - 1));
  for (int i = 1; i + 1 < n; ++i) {
    const Eigen::Vector4d h(p(0, i), p(1, i), p(2, i), 1.0);
    A.block<4, 4>(1, 0) += h * h.transpose();       // Σ [x y z 1]ᵀ [x y z 1]
    b.segment<4>(1) -= p.col(i).squaredNorm() * h;  // −Σ (x² + y² + z²) [x y z 1]ᵀ
  }

  // Eq. 22–23 through the SVD, which also gives the condition number.
  const Eigen::JacobiSVD<Eigen::Matrix<double, 6, 4>> svd(
      A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& s = svd.singularValues();
  fit.condition = s(3) > 0.0 ? s(0) / s(3) : std::numeric_limits<double>::infinity();
  if (!(fit.condition <= kSingularCondition)) {
    fit.reason = "the sphere system of Eq. 9 is numerically singular (condition " +
                 format(fit.condition) +
                 "): the points are (nearly) coplanar and lie on many spheres";
    return fit;
  }
  fit.coefficients = svd.solve(b);
  const Eigen::Vector3d abc = fit.coefficients.head<3>();
  const double r2 = abc.squaredNorm() / 4.0 - fit.coefficients(3);  // Eq. 27
  if (!(r2 > 0.0)) {
    fit.reason = "the fitted quadric of Eq. 25 is not a real sphere (radius² = " + format(r2) + ")";
    return fit;
  }
  fit.center = origin + unit * (-abc / 2.0);  // Eq. 26
  fit.radius = unit * std::sqrt(r2);
  fit.ok = true;
  return fit;
}

PaperCircle paper_circle(const Data& data, Frame frame) {
  PaperCircle out;
  out.sphere = paper_sphere(data, frame);
  if (!out.sphere.ok) {
    out.reason = out.sphere.reason;
    return out;
  }
  // Eq. 56–62: the plane through start, end and the centre, from unit vectors so that neither
  // huge nor tiny units overflow or underflow.
  const Eigen::Vector3d c = out.sphere.center;
  const Eigen::Vector3d to_start = (data.start() - c).stableNormalized();
  const Eigen::Vector3d to_end = (data.end() - c).stableNormalized();
  const Eigen::Vector3d normal = to_start.cross(to_end);
  if (!(normal.norm() > 1e-12)) {
    out.reason =
        "the sphere's centre lies on the line through start and end: the plane of Eq. 56-58 is "
        "not determined";
    return out;
  }
  out.circle = {c, normal.normalized(), out.sphere.radius};
  out.ok = true;
  return out;
}

PaperProjection paper_projection(const Data& data) {
  PaperProjection out;
  out.sphere = paper_sphere(data);
  if (!out.sphere.ok) {
    out.reason = out.sphere.reason;
    return out;
  }
  // Eq. 48–55 in the normalised frame of the fit (coefficients a, b, c, d of Eq. 28).
  const Eigen::Vector3d origin = data.points.rowwise().mean();
  const double unit = data_scale(data);
  const double a = out.sphere.coefficients(0), b = out.sphere.coefficients(1);
  const double c = out.sphere.coefficients(2), d = out.sphere.coefficients(3);
  const int between = data.num_points() - 2;
  out.projected.resize(3, between);
  for (int k = 0; k < between; ++k) {
    const Eigen::Vector3d p = (data.points.col(k + 1) - origin) / unit;
    const double xi = p(0), yi = p(1), zi = p(2);
    const double gx = 2 * xi + a;  // Eq. 30: the gradient; Eq. 50 divides by its x part
    const Eigen::Vector3d grad(gx, 2 * yi + b, 2 * zi + c);
    if (!(std::abs(gx) > 1e-12 * grad.norm())) {
      out.reason = "Eq. 50 divides by 2x + a, which vanishes for point " + std::to_string(k + 1) +
                   " (it lies in the plane x = x_c of the sphere's centre)";
      return out;
    }
    const double l = (2 * yi + b) / gx, m = (b * xi - a * yi) / gx;  // Eq. 50
    const double pp = (2 * zi + c) / gx, q = (c * xi - a * zi) / gx;
    const double A = 1 + l * l + pp * pp;                          // Eq. 53
    const double B = a + b * l + c * pp - 2 * l * m - 2 * pp * q;  // Eq. 54
    const double C = m * m + q * q - b * m - c * q + d;            // Eq. 55
    const double disc = std::sqrt(std::max(0.0, B * B - 4 * A * C));
    const double x01 = (-B + disc) / (2 * A), x02 = (-B - disc) / (2 * A);
    const double x0 = std::abs(xi - x01) < std::abs(xi - x02) ? x01 : x02;
    const Eigen::Vector3d on_sphere(x0, l * x0 - m, pp * x0 - q);  // Eq. 48–49
    // Eq. 50 loses precision as 2x + a → 0 (it divides by it): compare with the same point
    // found without that division, C + R (P − C)/|P − C| (the sphere's normal through P), and
    // fail rather than return a point the formula no longer resolves.
    const Eigen::Vector3d centre(-a / 2, -b / 2, -c / 2);
    const double r = std::sqrt(centre.squaredNorm() - d);
    const Eigen::Vector3d radial = centre + r * (p - centre).normalized();
    if (!((on_sphere - radial).norm() <= 1e-9 * r)) {
      out.reason = "Eq. 50 divides by 2x + a, which nearly vanishes for point " +
                   std::to_string(k + 1) + ": the projection it gives is off by " +
                   format((on_sphere - radial).norm() / r) + " of the radius";
      return out;
    }
    out.projected.col(k) = origin + unit * on_sphere;
  }
  out.ok = true;
  return out;
}

}  // namespace kinbench::circle
