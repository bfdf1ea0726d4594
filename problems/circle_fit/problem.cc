// circle_fit as a registered problem: formulations, direct solvers, decoding into a circle,
// the arc path, metrics and validation.
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>

#include "problems/circle_fit/circle.h"
#include "problems/circle_fit/direct.h"
#include "problems/circle_fit/model.h"
#include "problems/circle_fit/paper.h"
#include "problems/instance.h"
#include "problems/registry.h"
#include "solvers/timer.h"

namespace kinbench::circle {
namespace {

nlohmann::json path_json(const std::vector<Eigen::Vector3d>& path) {
  auto list = nlohmann::json::array();
  for (const auto& p : path) list.push_back(vector_json(p));
  return list;
}

std::array<double, 3> arr(const Eigen::Vector3d& v) { return {v(0), v(1), v(2)}; }

// A circle that must pass through start and end (direct and the geometric fits) may miss them
// by this fraction of the data's size before it is rejected as `wrong_solution`.
constexpr double kEndpointTolerance = 1e-9;

class CircleInstance final : public Instance {
 public:
  explicit CircleInstance(Data data)
      : data_(std::move(data)), direct_(direct_fit(data_)), scale_(data_scale(data_)) {}

  const std::string& name() const override { return data_.name; }

  std::unique_ptr<AnyProblem> formulation(std::string_view name) const override {
    if (name != "reduced" && name != "constrained") {
      throw InputError("circle_fit has no formulation '" + std::string(name) +
                       "' (reduced, constrained)");
    }
    // Normalised about the chord's midpoint (model.h); the start is the direct fit when it
    // exists, else the half circle in the plane through the chord and the first point between.
    const ChordFrame& f = frame();
    const double L = scale_;
    std::vector<std::array<double, 3>> between;
    for (int i = 1; i + 1 < data_.num_points(); ++i) {
      between.push_back(arr((data_.points.col(i) - f.mid) / L));
    }
    const double s0 = direct_.ok ? direct_.s : 0.0;
    if (name == "reduced") {
      return make_problem("reduced", ReducedFormulation{between, arr(f.e1), arr(f.e2),
                                                        f.half_chord / L, 0.0, s0 / L});
    }
    ConstrainedFormulation m;
    m.between = between;
    m.start = arr((data_.start() - f.mid) / L);
    m.end = arr((data_.end() - f.mid) / L);
    const Eigen::Vector3d c = s0 * f.e2 / L;
    m.x0 = {c(0),
            c(1),
            c(2),
            f.e1(0),
            f.e1(1),
            f.e1(2),
            std::sqrt(f.half_chord * f.half_chord + s0 * s0) / L};
    return make_problem("constrained", m);
  }

  Outcome solve(std::string_view solver, std::string_view formulation,
                const SolveOptions& options) const override {
    Outcome out;
    out.solver = solver;
    std::optional<Circle> circle;
    Metrics metrics;
    if (solver == "paper" || solver == "paper:raw" || solver == "paper:projection" ||
        solver == "direct") {
      out.formulation = kClosedForm;
      Stopwatch timer;
      if (solver == "paper" || solver == "paper:raw") {
        const PaperCircle p =
            paper_circle(data_, solver == "paper" ? Frame::kNormalized : Frame::kRaw);
        out.result.solve_time_s = timer.seconds();
        metrics.condition = p.sphere.condition;
        if (!p.ok) return failed(std::move(out), p.reason, metrics);
        circle = p.circle;
        out.solution["sphere_center"] = vector_json(p.sphere.center);
        out.solution["sphere_radius"] = p.sphere.radius;
      } else if (solver == "paper:projection") {
        const PaperProjection p = paper_projection(data_);
        out.result.solve_time_s = timer.seconds();
        metrics.condition = p.sphere.condition;
        if (!p.ok) return failed(std::move(out), p.reason, metrics);
        return projection_outcome(std::move(out), p);
      } else {
        // Timed here; the instance's cached copy (the backends' start) is the same fit.
        const DirectFit fit = direct_fit(data_);
        out.result.solve_time_s = timer.seconds();
        if (!fit.ok) return failed(std::move(out), fit.reason, metrics);
        circle = fit.circle;
      }
      out.result.status = Status::kOk;
      out.result.raw_status = "closed form";
    } else {
      out.formulation = formulation;
      if (!direct_.ok) {
        // Without the direct fit there is no start point to give the backends.
        return failed(std::move(out), "no initial guess: " + direct_.reason, metrics);
      }
      const auto problem = this->formulation(formulation);
      out.result = run_backend(solver, *problem, options);
      if (out.result.x.empty() || out.result.status == Status::kSkipped) return out;
      circle = decode(formulation, out.result.x);
    }

    const Arc arc = arc_for(*circle, data_);
    const double condition = metrics.condition;
    metrics = circle_metrics(data_, arc.circle);
    metrics.condition = condition;
    out.solution["center"] = vector_json(arc.circle.center);
    out.solution["normal"] = vector_json(arc.circle.normal);
    out.solution["radius"] = arc.circle.radius;
    out.solution["sweep_deg"] = arc.sweep * 180.0 / M_PI;
    const Path path = sample_path(arc, data_, data_.step);
    out.solution["path"] = path_json(path.points);
    out.solution["path_step"] = path.step;
    finish(solver, metrics, &out);
    return out;
  }

 private:
  const ChordFrame& frame() const { return direct_.ok ? direct_.frame : fallback_frame_; }

  // kEndpointTolerance of the data's size, plus the rounding of distances computed from
  // absolute coordinates (a few ulps of |centre| + R): data far from the origin keep their
  // verdict.
  double endpoint_tolerance() const {
    const double reach = direct_.ok ? direct_.circle.center.norm() + direct_.circle.radius
                                    : data_.points.cwiseAbs().maxCoeff();
    return kEndpointTolerance * scale_ + 16.0 * std::numeric_limits<double>::epsilon() * reach;
  }

  Circle decode(std::string_view formulation, const std::vector<double>& x) const {
    const ChordFrame& f = frame();
    const double L = scale_;
    if (formulation == "reduced") {
      const Eigen::Vector3d n = std::cos(x[0]) * f.e1 + std::sin(x[0]) * f.e2;
      const Eigen::Vector3d v = f.u.cross(n);
      const double s = x[1] * L;
      return {f.mid + s * v, n, std::hypot(f.half_chord, s)};
    }
    const Eigen::Vector3d n(x[3], x[4], x[5]);
    return {f.mid + L * Eigen::Vector3d(x[0], x[1], x[2]), n.normalized(), L * std::abs(x[6])};
  }

  Outcome failed(Outcome out, const std::string& reason, const Metrics& m) const {
    out.result.status = Status::kFailed;
    out.result.reason = reason;
    out.result.raw_status = "closed form";
    // The condition number is the reason's evidence: kept even when infinite (JSON null).
    if (!std::isnan(m.condition)) out.metrics = {{"condition", m.condition}};
    return out;
  }

  // Algorithm I: no circle. The distances are those from the points between to their
  // projections (the sphere), the endpoint error that of start and end from the sphere.
  Outcome projection_outcome(Outcome out, const PaperProjection& p) const {
    Metrics m;
    m.condition = p.sphere.condition;
    double sum = 0.0;
    Path path;
    path.points = {data_.start()};
    for (int k = 0; k < p.projected.cols(); ++k) {
      const double d = (p.projected.col(k) - data_.points.col(k + 1)).norm();
      sum += d * d;
      m.max_distance = std::max(m.max_distance, d);
      path.points.push_back(p.projected.col(k));
    }
    path.points.push_back(data_.end());
    m.rms_distance = std::sqrt(sum / p.projected.cols());
    auto off_sphere = [&](const Eigen::Vector3d& q) {
      return std::abs((q - p.sphere.center).norm() - p.sphere.radius);
    };
    m.endpoint_error = std::max(off_sphere(data_.start()), off_sphere(data_.end()));
    out.solution = {{"sphere_center", vector_json(p.sphere.center)},
                    {"sphere_radius", p.sphere.radius},
                    {"path", path_json(path.points)}};
    out.result.status = Status::kOk;
    out.result.raw_status = "closed form";
    out.metrics = as_list(m);
    out.result.objective = sum;
    return out;
  }

  void finish(std::string_view solver, const Metrics& m, Outcome* out) const {
    out->metrics = as_list(m);
    const double between = data_.num_points() - 2;
    out->result.objective = m.rms_distance * m.rms_distance * between;  // Σ dist²
    if (out->result.status != Status::kOk || solver.starts_with("paper")) return;
    if (!(m.endpoint_error <= endpoint_tolerance())) {
      out->result.status = Status::kWrongSolution;
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.3g", m.endpoint_error / scale_);
      out->result.reason =
          std::string("the circle misses start or end by ") + buf + " of the data's size";
      return;
    }
    if (solver != "direct") {
      // A geometric fit starts at the direct fit and must not end worse than it.
      const double direct_rms = circle_metrics(data_, direct_.circle).rms_distance;
      // Below kEndpointTolerance of the data's size two RMS distances are the same answer.
      if (m.rms_distance > direct_rms * (1.0 + 1e-9) + endpoint_tolerance()) {
        out->result.status = Status::kWrongSolution;
        out->result.reason = "RMS distance above that of the direct fit it started from";
      }
    }
  }

  Data data_;
  DirectFit direct_;
  double scale_;
  ChordFrame fallback_frame_ = chord_frame(data_);
};

double get_integer(const nlohmann::json& params, const char* key, double fallback) {
  if (!params.contains(key)) return fallback;
  const double v = read_finite(params[key], key);
  if (v != std::floor(v) || v < 0 || v > 9007199254740992.0) {
    throw InputError(std::string(key) + " must be a non-negative integer (at most 2^53)");
  }
  return v;
}
double get_double(const nlohmann::json& params, const char* key, double fallback) {
  return params.contains(key) ? read_finite(params[key], key) : fallback;
}

}  // namespace
}  // namespace kinbench::circle

namespace kinbench {

ProblemEntry circle_fit_entry() {
  return {
      "circle_fit",
      "Kim et al.: circle through exact start and end points fitting the taught points between",
      {{"reduced",
        "plane angle about the chord and centre offset (2); through start and end by "
        "construction",
        false},
       {"constrained", "centre, normal, radius (7) with 5 equalities: start and end on the circle",
        true}},
      {{"paper",
        "Kim et al. sphere fit (Eq. 9-27) and Algorithm II: plane through start, end, "
        "centre (Eq. 56-69)"},
       {"paper:raw",
        "the same, with the sphere system in the data's own units as printed "
        "(its result depends on the units)"},
       {"paper:projection",
        "Kim et al. Algorithm I: points between projected on the sphere "
        "(Eq. 28-55); not a circle"},
       {"direct",
        "closed form through start and end: best plane through the chord, centre by "
        "linear least squares"}},
      circle::metric_names(),
      [](const nlohmann::json& doc) -> std::unique_ptr<Instance> {
        return std::make_unique<circle::CircleInstance>(circle::from_json(doc));
      },
      {"points", "radius", "sweep_deg", "noise", "seed"},
      [](const nlohmann::json& params) {
        circle::GeneratorParams p;
        p.num_points =
            static_cast<int>(std::min(1e7, circle::get_integer(params, "points", p.num_points)));
        p.radius = circle::get_double(params, "radius", p.radius);
        p.sweep_deg = circle::get_double(params, "sweep_deg", p.sweep_deg);
        p.noise = circle::get_double(params, "noise", p.noise);
        p.seed = static_cast<std::uint64_t>(circle::get_integer(params, "seed", 1));
        if (p.num_points < 3 || p.num_points > 1'000'000) {
          throw InputError("points must be between 3 and 1000000");
        }
        if (!(p.radius > 0.0 && p.radius <= 1e50)) {
          throw InputError("radius must be positive and at most 1e50");
        }
        if (!(p.sweep_deg >= 5.0 && p.sweep_deg <= 355.0)) {
          throw InputError("sweep_deg must be between 5 and 355");
        }
        if (!(p.noise >= 0.0)) throw InputError("noise must not be negative");
        return circle::to_json(circle::generate(p));
      },
      {},  // no trajectories
  };
}

}  // namespace kinbench
