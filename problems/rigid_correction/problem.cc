// rigid_correction as a registered problem: formulations, direct solvers, decoding of the
// backends' parameters into corrected points, the judgement of an answer (F0, rigidity,
// metrics) and the reference (kabsch, certified).
#include <Eigen/Geometry>

#include "core/timer.h"
#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/metrics.h"
#include "problems/rigid_correction/model.h"
#include "problems/rigid_correction/paper.h"
#include "problems/rotation.h"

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

Anchors choose_anchors(const Eigen::Matrix3Xd& p) {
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
  return {{a, b, c}, std::sqrt(std::max(best, 0.0))};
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

// An answer is rigid (feasible) when one proper motion carries its pose 1 onto its pose 2 to
// this fraction of the body's size; the backends' constraint tolerance is far tighter.
constexpr double kRigidityTolerance = 1e-8;
// The anchor frame of `constrained` needs a triangle: c at least this fraction of the body's
// size off the line ab.
constexpr double kAnchorHeight = 1e-6;

// The best corrected points for a motion: the midpoints (kabsch.h).
Correction correction_for(const Data& data, const RigidTransform& motion) {
  Correction c;
  c.motion = motion;
  c.pose2 = 0.5 * (((motion.R * data.pose1).colwise() + motion.t) + data.pose2);
  c.pose1 = motion.R.transpose() * (c.pose2.colwise() - motion.t);
  return c;
}

class RigidInstance final : public ProblemInstance<Correction> {
 public:
  explicit RigidInstance(Data data)
      : data_(std::move(data)),
        norm_(Normalization::of(data_)),
        anchors_(choose_anchors(data_.pose1)) {}

  const std::string& name() const override { return data_.name; }

  std::unique_ptr<AnyProblem> formulation(std::string_view name) const override {
    return make_formulation(formulations(), *this, "rigid_correction", name);
  }

  // The formulations, declared once (the first is the problem's default; has_equalities is
  // each model's).
  static const std::vector<Formulation<RigidInstance>>& formulations() {
    static const std::vector<Formulation<RigidInstance>> table = {
        formulation_row(
            "reduced",
            "rotation vector, translation, corrected pose-1 points (6 + 3n); rigid by construction",
            &RigidInstance::reduced, &RigidInstance::decode_reduced),
        formulation_row(
            "constrained",
            "all corrected points (6n) with 3n - 6 equalities: the body's shape (anchor distances, "
            "coordinates in the anchor frame) equal in both poses",
            &RigidInstance::constrained, &RigidInstance::decode_constrained),
    };
    return table;
  }

 protected:
  std::optional<Direct> run_direct(std::string_view solver,
                                   const SolveOptions& options) const override {
    return run_method(direct_methods(), *this, solver, options);
  }

  Direct paper(const SolveOptions&) const {
    Direct d = closed_form_direct();
    Stopwatch timer;
    PaperOutcome paper = paper_correction(data_);
    d.result.solve_time_s = timer.seconds();
    if (!paper.ok) {
      fail(&d, data_.num_points() == 3 ? Status::kFailed : Status::kSkipped, paper.reason);
      return d;
    }
    d.answer = paper.correction;
    d.solution = {{"theta", paper.theta}, {"dx", paper.dx}, {"dy", paper.dy}};
    return d;
  }

  Direct kabsch(const SolveOptions&) const {
    Direct d = closed_form_direct();
    Correction c;  // the answer's storage, sized before the clock starts
    c.pose1.resize(3, data_.num_points());
    c.pose2.resize(3, data_.num_points());
    Stopwatch timer;
    kabsch_correction(data_, &c);
    d.result.solve_time_s = timer.seconds();
    d.solution = {{"cross_covariance_rank", c.motion.rank},
                  {"rotation_unique", c.motion.rank >= 2}};
    d.answer = std::move(c);
    return d;
  }

 public:
  // The direct methods, declared once (the first is the problem's default solver).
  static const std::vector<DirectMethod<RigidInstance>>& direct_methods() {
    static const std::vector<DirectMethod<RigidInstance>> methods = {
        {{"paper", "Choo's linearised closed form for 3 points (Eq. 4-10, Steps 1-6)"},
         &RigidInstance::paper},
        {{"kabsch", "exact optimum for any n: SVD Procrustes fit with reflection guard, midpoints"},
         &RigidInstance::kabsch},
    };
    return methods;
  }

 protected:
  std::optional<Correction> decode(std::string_view formulation,
                                   const std::vector<double>& x) const override {
    return decode_formulation(formulations(), *this, formulation, x);
  }

  void solution_fields(const Correction& c, nlohmann::json* solution) const override {
    *solution = solution_json(c);
  }

  Judgement judge(const Correction& c) const override {
    const Metrics m = compute_metrics(data_, c);
    Judgement j;
    j.objective = m.f0;
    j.metrics = as_list(m);
    // Rigid: the best proper motion from its pose 1 to its pose 2 leaves nothing (O(n); the
    // pairwise distance mismatch is a metric).
    const RigidTransform fit = fit_rigid_transform(c.pose1, c.pose2);
    const double miss = ((fit.R * c.pose1).colwise() + fit.t - c.pose2).colwise().norm().maxCoeff();
    // The tolerance, plus the rounding of coordinates of this size (a body far from the
    // origin keeps its verdict, as circle_fit's endpoints do).
    const double reach =
        std::max(data_.pose1.cwiseAbs().maxCoeff(), data_.pose2.cwiseAbs().maxCoeff());
    const double tolerance =
        kRigidityTolerance * norm_.scale + 16.0 * std::numeric_limits<double>::epsilon() * reach;
    if (!(miss <= tolerance)) {
      j.infeasible = "the corrected body is not rigid: the best rigid motion of pose 1 misses " +
                     std::string("pose 2 by ") + short_number(miss / norm_.scale) +
                     " of the body's size";
    }
    j.polish_x = motion_parameters(c.motion);
    return j;
  }

  Reference compute_reference() const override {
    const Correction c = kabsch_correction(data_);
    Reference r;
    r.objective = correction_f0(data_, c);
    r.x = reference_x(c.motion);
    r.method = "kabsch";
    r.certified = true;
    return r;
  }

  std::optional<Correction> from_reference_x(const std::vector<double>& x) const override {
    RigidTransform motion;
    motion.R = rotation_matrix(Eigen::Vector3d(x[0], x[1], x[2]));
    motion.t = Eigen::Vector3d(x[3], x[4], x[5]);
    return correction_for(data_, motion);
  }

  std::unique_ptr<AnyProblem> polish_formulation() const override {
    return make_problem(
        "motion", MotionFormulation{data_.num_points(), norm_.flatten(data_.pose1, norm_.center1),
                                    norm_.flatten(data_.pose2, norm_.center2)});
  }

  double scale() const override { return norm_.scale; }
  double objective_floor() const override {
    const double reach =
        std::max(data_.pose1.cwiseAbs().maxCoeff(), data_.pose2.cwiseAbs().maxCoeff());
    return std::max(kObjectiveFloor * norm_.scale * norm_.scale,
                    rounding_floor(6 * data_.num_points(), reach));
  }

 private:
  // Reference parameters (docs/instances.md): rotation vector w and translation t, user units,
  // pose2 = R(w) pose1 + t; the corrected points are then the midpoints.
  static std::vector<double> reference_x(const RigidTransform& m) {
    const Eigen::Vector3d w = rotation_vector(m.R);
    return {w(0), w(1), w(2), m.t(0), m.t(1), m.t(2)};
  }
  // MotionFormulation's parameters: t' = (t + R c1 − c2) / L between the centred poses.
  std::vector<double> motion_parameters(const RigidTransform& m) const {
    const Eigen::Vector3d w = rotation_vector(m.R);
    const Eigen::Vector3d t = (m.t + m.R * norm_.center1 - norm_.center2) / norm_.scale;
    return {w(0), w(1), w(2), t(0), t(1), t(2)};
  }

  ReducedFormulation reduced() const {
    return {data_.num_points(), norm_.flatten(data_.pose1, norm_.center1),
            norm_.flatten(data_.pose2, norm_.center2)};
  }
  ConstrainedFormulation constrained() const {
    if (!(anchors_.height > kAnchorHeight * norm_.scale)) {
      throw FormulationUnavailable(
          "the points are collinear: the anchor frame of the constrained formulation is "
          "undefined (use reduced)");
    }
    return {data_.num_points(), norm_.flatten(data_.pose1, norm_.center1),
            norm_.flatten(data_.pose2, norm_.center2), anchors_.index};
  }

  std::optional<Correction> decode_reduced(const std::vector<double>& x) const {
    const int n = data_.num_points();
    Correction c;
    const double s = ReducedFormulation{n, {}, {}}.motion_scale();
    const Eigen::Matrix3d R = rotation_matrix(Eigen::Vector3d(x[0], x[1], x[2]) / s);
    const Eigen::Vector3d t = Eigen::Vector3d(x[3], x[4], x[5]) / s;
    c.pose1 = norm_.unflatten(x.data() + 6, n, norm_.center1);
    // Y2 = c2 + L (R y1 + t')  and  Y1 = c1 + L y1  give  Y2 = R Y1 + (c2 + L t' − R c1).
    c.motion.R = R;
    c.motion.t = norm_.center2 + norm_.scale * t - R * norm_.center1;
    c.pose2 = (R * c.pose1).colwise() + c.motion.t;
    return c;
  }
  std::optional<Correction> decode_constrained(const std::vector<double>& x) const {
    const int n = data_.num_points();
    Correction c;
    c.pose1 = norm_.unflatten(x.data(), n, norm_.center1);
    c.pose2 = norm_.unflatten(x.data() + 3 * n, n, norm_.center2);
    c.motion = fit_rigid_transform(c.pose1, c.pose2);
    return c;
  }

  Data data_;
  Normalization norm_;
  Anchors anchors_;
};

}  // namespace
}  // namespace kinbench::rigid

namespace kinbench {

// problems/rigid_correction/reproduction.cc
std::vector<Figure> rigid_correction_figures(const std::string& problems_dir);

ProblemEntry rigid_correction_entry() {
  return {
      .name = "rigid_correction",
      .description =
          "Choo 1983: correct markers measured in two poses so the body is rigid (least squares)",
      .formulations = formulation_entries(rigid::RigidInstance::formulations()),
      .direct_solvers = direct_solver_entries(rigid::RigidInstance::direct_methods()),
      .metrics = rigid::metric_names(),
      .from_json = [](const nlohmann::json& doc) -> std::unique_ptr<Instance> {
        auto instance = std::make_unique<rigid::RigidInstance>(rigid::from_json(doc));
        if (doc.contains("reference")) {
          instance->adopt_file_reference(read_reference(doc.at("reference"), 6));
        }
        return instance;
      },
      .generator_params =
          {
              {.name = "points",
               .fallback = 6,
               .min = 3,
               .max = 1e6,
               .integer = true,
               .meaning = "number of markers"},
              {.name = "size",
               .fallback = 1,
               .min = 0,
               .max = 1e50,
               .min_open = true,
               .meaning = "edge of the cube the markers lie in"},
              {.name = "rotation_deg",
               .fallback = 30,
               .min = 0,
               .max = 180,
               .meaning = "rotation angle between the poses, about a random axis"},
              {.name = "translation",
               .fallback = 1,
               .min = 0,
               .max = 1e50,
               .meaning = "length of the translation"},
              {.name = "noise",
               .fallback = 0.01,
               .min = 0,
               .max = 10,
               .relative_to = "size",
               .meaning = "Gaussian sigma on every coordinate of both poses"},
              {.name = "seed",
               .fallback = 1,
               .min = 0,
               .max = 9007199254740992.0,
               .integer = true,
               .meaning = "generator seed"},
          },
      .generate =
          [](const nlohmann::json& params) {  // checked by checked_generator_params
            rigid::GeneratorParams p;
            p.num_points = static_cast<int>(params.at("points").get<double>());
            p.size = params.at("size").get<double>();
            p.rotation_deg = params.at("rotation_deg").get<double>();
            p.translation = params.at("translation").get<double>();
            p.noise = params.at("noise").get<double>();
            p.seed = static_cast<std::uint64_t>(params.at("seed").get<double>());
            return rigid::to_json(rigid::generate(p));
          },
      .generate_trajectory = {},  // no trajectories
      // Noisy, so the optimum is not zero: on a zero-residual body NLopt's L-BFGS stops at its
      // own absolute gradient tolerance (backends_test,
      // NloptLbfgsStopsAtItsFixedGradientTolerance).
      .probe = {.params = {{"points", 5}, {"noise", 0.001}, {"seed", 3}},
                .error_metric = "max_distance_mismatch",
                .tolerance = 1e-9},
      .figures = rigid_correction_figures,
  };
}

}  // namespace kinbench
