// rigid_correction as a registered problem: formulations, direct solvers, decoding of the
// backends' parameters into corrected points, metrics and validation.
#include <Eigen/Geometry>

#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/metrics.h"
#include "problems/rigid_correction/model.h"
#include "problems/rigid_correction/paper.h"
#include "solvers/timer.h"

namespace kinbench::rigid {

Normalization Normalization::of(const Data& data) {
  return {data.pose1.rowwise().mean(), data.pose2.rowwise().mean(), body_scale(data)};
}

std::vector<double> Normalization::flatten(const Eigen::Matrix3Xd& points,
                                           const Eigen::Vector3d& center) const {
  std::vector<double> x(3 * points.cols());
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    for (int c = 0; c < 3; ++c) x[3 * i + c] = (points(c, i) - center(c)) / scale;
  }
  return x;
}

Eigen::Matrix3Xd Normalization::unflatten(const double* x, int n,
                                          const Eigen::Vector3d& center) const {
  Eigen::Matrix3Xd points(3, n);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) points(c, i) = center(c) + scale * x[3 * i + c];
  }
  return points;
}

std::vector<std::array<int, 2>> rigid_pairs(const Eigen::Matrix3Xd& p) {
  const int n = static_cast<int>(p.cols());
  const Eigen::Vector3d centroid = p.rowwise().mean();
  int a = 0, b = 0, c = 0;
  (p.colwise() - centroid).colwise().squaredNorm().maxCoeff(&a);
  (p.colwise() - p.col(a)).colwise().squaredNorm().maxCoeff(&b);
  const Eigen::Vector3d u = (p.col(b) - p.col(a)).normalized();
  double best = -1.0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d v = p.col(i) - p.col(a);
    const double off_line = (v - v.dot(u) * u).squaredNorm();
    if (i != a && i != b && off_line > best) best = off_line, c = i;
  }
  std::vector<std::array<int, 2>> pairs = {{a, b}, {a, c}, {b, c}};
  for (int i = 0; i < n; ++i) {
    if (i == a || i == b || i == c) continue;
    pairs.push_back({i, a});
    pairs.push_back({i, b});
    pairs.push_back({i, c});
  }
  return pairs;
}

namespace {

nlohmann::json solution_json(const Correction& c) {
  const auto& R = c.motion.R;
  return {{"pose1", points_json(c.pose1)},
          {"pose2", points_json(c.pose2)},
          {"R",
           {{R(0, 0), R(0, 1), R(0, 2)}, {R(1, 0), R(1, 1), R(1, 2)}, {R(2, 0), R(2, 1), R(2, 2)}}},
          {"t", {c.motion.t(0), c.motion.t(1), c.motion.t(2)}}};
}

// An answer must be rigid to this fraction of the body's size to be accepted as `ok`; the
// backends' constraint tolerance (1e-11 on normalised squared distances) is far tighter.
constexpr double kRigidityTolerance = 1e-8;
// An iterative solver claiming convergence with F0 this much above the exact optimum stopped
// somewhere else (a saddle, a stall): `wrong_solution`.
constexpr double kOptimalityTolerance = 1e-6;

class RigidInstance final : public Instance {
 public:
  explicit RigidInstance(Data data)
      : data_(std::move(data)),
        norm_(Normalization::of(data_)),
        exact_(kabsch_correction(data_)),
        f0_exact_(compute_metrics(data_, exact_, 0.0).f0) {}

  const std::string& name() const override { return data_.name; }

  std::unique_ptr<AnyProblem> formulation(std::string_view name) const override {
    const int n = data_.num_points();
    if (name == "constrained") {
      return make_problem("constrained",
                          ConstrainedFormulation{n, norm_.flatten(data_.pose1, norm_.center1),
                                                 norm_.flatten(data_.pose2, norm_.center2),
                                                 rigid_pairs(data_.pose1)});
    }
    if (name == "reduced") {
      return make_problem("reduced",
                          ReducedFormulation{n, norm_.flatten(data_.pose1, norm_.center1),
                                             norm_.flatten(data_.pose2, norm_.center2)});
    }
    throw InputError("rigid_correction has no formulation '" + std::string(name) +
                     "' (constrained, reduced)");
  }

  Outcome solve(std::string_view solver, std::string_view formulation,
                const SolveOptions& options) const override {
    Outcome out;
    out.solver = solver;
    std::optional<Correction> correction;
    if (solver == "paper" || solver == "kabsch") {
      out.formulation = kClosedForm;
      Stopwatch timer;
      if (solver == "paper") {
        PaperOutcome paper = paper_correction(data_);
        out.result.solve_time_s = timer.seconds();
        if (paper.ok) {
          correction = paper.correction;
          out.solution = solution_json(paper.correction);
          out.solution["theta"] = paper.theta;
          out.solution["dx"] = paper.dx;
          out.solution["dy"] = paper.dy;
        } else {
          out.result.status = data_.num_points() == 3 ? Status::kFailed : Status::kSkipped;
          out.result.reason = paper.reason;
        }
      } else {
        correction = kabsch_correction(data_);
        out.result.solve_time_s = timer.seconds();
        out.solution = solution_json(*correction);
        out.solution["cross_covariance_rank"] = correction->motion.rank;
        out.solution["rotation_unique"] = correction->motion.rank >= 2;
      }
      if (correction) {
        out.result.status = Status::kOk;
        out.result.raw_status = "closed form";
      }
    } else {
      out.formulation = formulation;
      const auto problem = this->formulation(formulation);
      out.result = run_backend(solver, *problem, options);
      if (!out.result.x.empty() && out.result.status != Status::kSkipped) {
        correction = decode(formulation, out.result.x);
        out.solution = solution_json(*correction);
      }
    }
    if (!correction) return out;

    const Metrics m = compute_metrics(data_, *correction, f0_exact_);
    out.metrics = as_list(m);
    out.result.objective = m.f0;
    if (out.result.status == Status::kOk) validate(solver, m, &out.result);
    return out;
  }

 private:
  Correction decode(std::string_view formulation, const std::vector<double>& x) const {
    const int n = data_.num_points();
    Correction c;
    if (formulation == "constrained") {
      c.pose1 = norm_.unflatten(x.data(), n, norm_.center1);
      c.pose2 = norm_.unflatten(x.data() + 3 * n, n, norm_.center2);
      c.motion = fit_rigid_transform(c.pose1, c.pose2);
    } else {
      const Eigen::Vector3d w(x[0], x[1], x[2]);
      const Eigen::Vector3d t(x[3], x[4], x[5]);
      const Eigen::Matrix3d R = w.norm() > 0.0
                                    ? Eigen::AngleAxisd(w.norm(), w / w.norm()).toRotationMatrix()
                                    : Eigen::Matrix3d::Identity();
      c.pose1 = norm_.unflatten(x.data() + 6, n, norm_.center1);
      // Y2 = c2 + L (R y1 + t')  and  Y1 = c1 + L y1  give  Y2 = R Y1 + (c2 + L t' − R c1).
      c.motion.R = R;
      c.motion.t = norm_.center2 + norm_.scale * t - R * norm_.center1;
      c.pose2 = (R * c.pose1).colwise() + c.motion.t;
    }
    return c;
  }

  void validate(std::string_view solver, const Metrics& m, SolveResult* result) const {
    const double scale = body_scale(data_);
    if (!(m.max_distance_mismatch <= kRigidityTolerance * scale)) {
      result->status = Status::kWrongSolution;
      result->reason = "corrected body is not rigid: distance mismatch " +
                       std::to_string(m.max_distance_mismatch / scale) + " of the body size";
      return;
    }
    const bool approximate_by_design = solver == "paper";
    if (!approximate_by_design && std::isfinite(m.f0_excess) &&
        m.f0_excess > kOptimalityTolerance) {
      result->status = Status::kWrongSolution;
      result->reason = "F0 exceeds the exact optimum by a relative " + std::to_string(m.f0_excess);
    }
  }

  Data data_;
  Normalization norm_;
  Correction exact_;
  double f0_exact_;
};

}  // namespace
}  // namespace kinbench::rigid

namespace kinbench {

ProblemEntry rigid_correction_entry() {
  return {
      "rigid_correction",
      "Choo 1983: correct markers measured in two poses so the body is rigid (least squares)",
      {{"reduced",
        "rotation vector, translation, corrected pose-1 points (6 + 3n); rigid by construction",
        false},
       {"constrained", "all corrected points (6n) with 3n - 6 equal-distance equalities", true}},
      {{"paper", "Choo's linearised closed form for 3 points (Eq. 4-10, Steps 1-6)"},
       {"kabsch", "exact optimum for any n: SVD Procrustes fit with reflection guard, midpoints"}},
      rigid::metric_names(),
      [](const nlohmann::json& doc) -> std::unique_ptr<Instance> {
        return std::make_unique<rigid::RigidInstance>(rigid::from_json(doc));
      },
      {"points", "size", "rotation_deg", "translation", "noise", "seed"},
      [](const nlohmann::json& params) {
        rigid::GeneratorParams p;
        auto get = [&](const char* key, double fallback) {
          return params.contains(key) ? read_finite(params[key], key) : fallback;
        };
        p.num_points = static_cast<int>(get("points", p.num_points));
        p.size = get("size", p.size);
        p.rotation_deg = get("rotation_deg", p.rotation_deg);
        p.translation = get("translation", p.translation);
        p.noise = get("noise", p.noise);
        p.seed = static_cast<std::uint64_t>(get("seed", 1));
        if (p.num_points < 3 || p.num_points > 1'000'000) {
          throw InputError("points must be between 3 and 1000000");
        }
        if (!(p.size > 0.0)) throw InputError("size must be positive");
        if (!(p.noise >= 0.0)) throw InputError("noise must not be negative");
        return rigid::to_json(rigid::generate(p));
      },
      {},  // no trajectories
  };
}

}  // namespace kinbench
