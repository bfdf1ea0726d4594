// circle_fit as a registered problem: formulations, direct solvers, decoding into a circle,
// the arc path, the judgement of an answer (Σ dist², through start and end?) and the
// reference (the global minimum of the reduced objective by a grid and local refinements).
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>

#include "core/timer.h"
#include "problems/circle_fit/circle.h"
#include "problems/circle_fit/direct.h"
#include "problems/circle_fit/model.h"
#include "problems/circle_fit/paper.h"
#include "problems/instance.h"
#include "problems/registry.h"

namespace kinbench::circle {
namespace {

nlohmann::json path_json(const std::vector<Eigen::Vector3d>& path) {
  auto list = nlohmann::json::array();
  for (const auto& p : path) list.push_back(vector_json(p));
  return list;
}

std::array<double, 3> arr(const Eigen::Vector3d& v) { return {v(0), v(1), v(2)}; }

// A circle must pass through start and end to this fraction of the data's size (plus
// rounding, endpoint_tolerance()) to be feasible.
constexpr double kEndpointTolerance = 1e-9;
// The reference's grid over (φ, ψ), s = h tan ψ: φ in [0, π) (φ + π with −s is the same
// circle), ψ in (−π/2, π/2) (the edges meet at the straight-line limit, ψ = ±π/2).
constexpr int kGridPhi = 48;
constexpr int kGridPsi = 49;
// Local refinements of the reference: from the grid's local minima, lowest first, at most this
// many (measured: 1 to 6 on the default suite's arcs), the direct fit and the line.
constexpr int kGridMinima = 64;
// An LM end with |cos ψ| below this is the straight line (a radius 1e10 times the half chord).
constexpr double kLineCosine = 1e-10;
// The grid evaluates at most about this many points between (an evenly strided subset).
constexpr int kGridPoints = 2048;

// An answer: a circle, or (Algorithm I) the points between projected on the paper's sphere.
struct CircleAnswer {
  std::optional<Circle> circle;
  std::optional<PaperProjection> projection;
};

class CircleInstance final : public ProblemInstance<CircleAnswer> {
 public:
  explicit CircleInstance(Data data)
      : data_(std::move(data)), direct_(direct_fit(data_)), scale_(data_scale(data_)) {}

  const std::string& name() const override { return data_.name; }

  std::unique_ptr<AnyProblem> formulation(std::string_view name) const override {
    return make_formulation(formulations(), *this, "circle_fit", name);
  }

  // The formulations, declared once (the first is the problem's default; has_equalities is
  // each model's).
  static const std::vector<Formulation<CircleInstance>>& formulations() {
    static const std::vector<Formulation<CircleInstance>> table = {
        formulation_row("reduced",
                        "plane angle about the chord and centre offset (2); through start and end "
                        "by construction",
                        &CircleInstance::reduced_from_direct, &CircleInstance::decode_reduced),
        formulation_row("constrained",
                        "centre, normal, radius (7) with 5 equalities: start and end on the circle",
                        &CircleInstance::constrained, &CircleInstance::decode_constrained),
    };
    return table;
  }

 private:
  // Without the direct fit there is no start point to give the backends.
  void require_start() const {
    if (!direct_.ok) throw FormulationUnavailable("no initial guess: " + direct_.reason);
  }
  // Normalised about the chord's midpoint (model.h); the start is the direct fit.
  ReducedFormulation reduced_from_direct() const {
    require_start();
    return reduced(0.0, direct_.s / scale_);
  }
  ConstrainedFormulation constrained() const {
    require_start();
    const ChordFrame& f = frame();
    const double L = scale_;
    const double s0 = direct_.s;
    ConstrainedFormulation m;
    m.between = between();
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
    return m;
  }

  std::optional<CircleAnswer> decode_reduced(const std::vector<double>& x) const {
    return CircleAnswer{circle_of(x[0], x[1]), std::nullopt};
  }
  std::optional<CircleAnswer> decode_constrained(const std::vector<double>& x) const {
    const double L = scale_;
    const Eigen::Vector3d n(x[3], x[4], x[5]);
    if (!(n.norm() > 0.0)) return std::nullopt;
    const ChordFrame& f = frame();
    return CircleAnswer{
        Circle{f.mid + L * Eigen::Vector3d(x[0], x[1], x[2]), n.normalized(), L * std::abs(x[6])},
        std::nullopt};
  }

 protected:
  std::optional<Direct> run_direct(std::string_view solver,
                                   const SolveOptions& options) const override {
    return run_method(direct_methods(), *this, solver, options);
  }

  Direct paper_in(Frame frame) const {
    Direct d = closed_form_direct();
    Stopwatch timer;
    const PaperCircle p = paper_circle(data_, frame);
    d.result.solve_time_s = timer.seconds();
    // The condition number is the evidence of a failure: kept even when infinite.
    d.metrics = {{"condition", p.sphere.condition}};
    if (!p.ok) {
      fail(&d, Status::kFailed, p.reason);
      return d;
    }
    d.answer = CircleAnswer{p.circle, std::nullopt};
    d.solution = {{"sphere_center", vector_json(p.sphere.center)},
                  {"sphere_radius", p.sphere.radius}};
    return d;
  }
  Direct paper(const SolveOptions&) const { return paper_in(Frame::kNormalized); }
  Direct paper_raw(const SolveOptions&) const { return paper_in(Frame::kRaw); }

  Direct projection(const SolveOptions&) const {
    Direct d = closed_form_direct();
    Stopwatch timer;
    PaperProjection p = paper_projection(data_);
    d.result.solve_time_s = timer.seconds();
    d.metrics = {{"condition", p.sphere.condition}};
    if (!p.ok) {
      fail(&d, Status::kFailed, p.reason);
      return d;
    }
    d.answer = CircleAnswer{std::nullopt, std::move(p)};
    return d;
  }

  Direct direct(const SolveOptions&) const {
    Direct d = closed_form_direct();
    Stopwatch timer;
    // Timed here; the instance's cached copy (the backends' start) is the same fit.
    const DirectFit fit = direct_fit(data_);
    d.result.solve_time_s = timer.seconds();
    if (!fit.ok) {
      fail(&d, Status::kFailed, fit.reason);
      return d;
    }
    d.answer = CircleAnswer{fit.circle, std::nullopt};
    return d;
  }

 public:
  // The direct methods, declared once (the first is the problem's default solver).
  static const std::vector<DirectMethod<CircleInstance>>& direct_methods() {
    static const std::vector<DirectMethod<CircleInstance>> methods = {
        {{"paper",
          "Kim et al. sphere fit (Eq. 9-27) and Algorithm II: plane through start, end, "
          "centre (Eq. 56-69)"},
         &CircleInstance::paper},
        {{"paper:raw",
          "the same, with the sphere system in the data's own units as printed "
          "(its result depends on the units)"},
         &CircleInstance::paper_raw},
        {{"paper:projection",
          "Kim et al. Algorithm I: points between projected on the sphere "
          "(Eq. 28-55); not a circle"},
         &CircleInstance::projection},
        {{"direct",
          "closed form through start and end: best plane through the chord, centre by "
          "linear least squares"},
         &CircleInstance::direct},
    };
    return methods;
  }

 protected:
  std::optional<CircleAnswer> decode(std::string_view formulation,
                                     const std::vector<double>& x) const override {
    return decode_formulation(formulations(), *this, formulation, x);
  }

  Judgement judge(const CircleAnswer& answer) const override {
    if (answer.projection) return judge_projection(*answer.projection);
    Judgement j;
    const Arc arc = arc_for(*answer.circle, data_);
    const Metrics m = circle_metrics(data_, arc.circle);
    j.metrics = as_list(m);
    j.objective = m.sum_squared_distance;
    if (!(m.endpoint_error <= endpoint_tolerance())) {
      j.infeasible = "the circle misses start or end by " +
                     short_number(m.endpoint_error / scale_) +
                     " of the data's size (it must pass through both)";
    }
    return j;
  }

  std::vector<double> polish_parameters(const CircleAnswer& answer) const override {
    if (!answer.circle) return {};  // the paper's projection is judged without a polish
    const std::vector<double> x = reduced_parameters(arc_for(*answer.circle, data_).circle);
    return {x[0], std::atan2(x[1], frame().half_chord / scale_)};  // ψ = atan(s/h)
  }

  // The circle, and the arc path for circular interpolation (at least 8 segments, one a
  // degree, or the instance's step).
  void solution_fields(const CircleAnswer& answer, nlohmann::json* solution) const override {
    if (!answer.circle) return;
    const Arc arc = arc_for(*answer.circle, data_);
    (*solution)["center"] = vector_json(arc.circle.center);
    (*solution)["normal"] = vector_json(arc.circle.normal);
    (*solution)["radius"] = arc.circle.radius;
    (*solution)["sweep_deg"] = arc.sweep * 180.0 / M_PI;
    const Path path = sample_path(arc, data_, data_.step);
    (*solution)["path"] = path_json(path.points);
    (*solution)["path_step"] = path.step;
  }

  // The global minimum over circles through start and end, in the line-safe parameters (φ, ψ)
  // (model.h, LineSafeFormulation), where the straight line is the finite point ψ = ±π/2:
  //   1. a kGridPhi × kGridPsi grid, φ ∈ [0, π) and ψ ∈ (−π/2, π/2) without the line itself,
  //      its neighbours wrapped as the circles are: ψ has period π (the two edges meet through
  //      the line) and (φ + π, ψ) is (φ, −ψ);
  //   2. a descent on the grid from every grid point (each to its lowest neighbour, until none
  //      is lower) finds the grid's local minima and how many grid points lead to each (their
  //      basins);
  //   3. LM (the verdict's polish) from every grid minimum, lowest first (at most kGridMinima),
  //      from the direct fit and from the line;
  //   4. the line's own value (Σ squared distances from the chord's line) where it is the best.
  // The grid only locates basins: beyond kGridPoints points between it evaluates an evenly
  // strided subset, so that its cost stops growing with the data; LM uses every point. Each
  // grid point counts as a start whose descent reached the minimum its grid minimum's LM found
  // (record_minima): best_hits is the best basin's size on the grid.
  Reference compute_reference() const override {
    const double floor = objective_floor(), L = scale_;
    const auto problem = line_safe();
    const int stride = (data_.num_points() - 2 + kGridPoints - 1) / kGridPoints;
    const auto coarse = stride > 1 ? line_safe(stride) : nullptr;
    const AnyProblem& grid_problem = coarse ? *coarse : *problem;
    constexpr int P = kGridPhi, Q = kGridPsi;
    auto point = [](int cell) {
      return std::vector<double>{M_PI * (cell / Q) / P,
                                 -M_PI / 2 + M_PI * (cell % Q + 1) / (Q + 1)};
    };
    std::vector<double> grid(P * Q);
    std::vector<double> r(grid_problem.num_residuals());
    for (int c = 0; c < P * Q; ++c) {
      const auto x = point(c);
      grid[c] = grid_problem.evaluate(x.data(), r.data(), nullptr)
                    ? Eigen::Map<Eigen::VectorXd>(r.data(), r.size()).squaredNorm()
                    : std::numeric_limits<double>::infinity();
    }
    // The cell of (i, k) with the wraps: ψ's period, and φ + π with −ψ (index Q − 1 − k).
    auto cell = [](int i, int k) {
      k = (k + Q) % Q;
      if (i < 0 || i >= P) i = (i + P) % P, k = Q - 1 - k;
      return i * Q + k;
    };
    std::vector<int> next(P * Q);
    for (int c = 0; c < P * Q; ++c) {
      int best = c;
      for (int di = -1; di <= 1; ++di) {
        for (int dk = -1; dk <= 1; ++dk) {
          const int n = cell(c / Q + di, c % Q + dk);
          if (grid[n] < grid[best] || (grid[n] == grid[best] && n < best)) best = n;
        }
      }
      next[c] = best;
    }
    std::vector<int> basin(P * Q, 0), root(P * Q);
    for (int c = 0; c < P * Q; ++c) {
      int m = c;
      for (int steps = 0; next[m] != m && steps < P * Q; ++steps) m = next[m];
      root[c] = m;
      ++basin[m];
    }
    std::vector<int> minima;
    for (int c = 0; c < P * Q; ++c) {
      if (root[c] == c) minima.push_back(c);
    }
    std::sort(minima.begin(), minima.end(), [&](int a, int b) { return grid[a] < grid[b]; });
    if (static_cast<int>(minima.size()) > kGridMinima) minima.resize(kGridMinima);

    Reference ref;
    std::vector<double> ends;
    std::vector<bool> converged;
    auto refine = [&](const std::vector<double>& start, int weight) {
      const LocalMinimum m = local_minimum(*problem, start, 100);
      const double objective = L * L * m.squared_norm;
      ends.insert(ends.end(), weight, objective);
      converged.insert(converged.end(), weight, m.converged);
      if (std::isfinite(objective) && !(objective >= ref.objective)) {
        ref.objective = objective;
        ref.x = m.x;
      }
    };
    const double eta = frame().half_chord / L;
    for (int m : minima) {
      if (ref.objective <= kZeroObjective * floor) break;  // zero to rounding: nothing lower
      refine(point(m), basin[m]);
    }
    if (direct_.ok && !(ref.objective <= kZeroObjective * floor)) {
      refine({0.0, std::atan2(direct_.s / L, eta)}, 1);
    }
    if (!(ref.objective <= kZeroObjective * floor)) refine({0.0, M_PI / 2}, 1);
    ref.starts = static_cast<int>(ends.size());
    record_minima(ends, converged, floor, &ref);
    ref.method = "grid " + std::to_string(P) + "x" + std::to_string(Q) +
                 " over (phi, psi) + LM from " + std::to_string(minima.size()) +
                 " grid minima, the direct fit and the line";
    // The straight line (infinite radius) is ψ = ±π/2: its value, Σ of squared distances from
    // the chord's line, computed apart (the LM end there is a circle of huge radius whose
    // objective, computed from its centre and radius, would lose the digits of the line's).
    double line = 0.0;
    const Eigen::Vector3d u = frame().u;
    for (int i = 1; i + 1 < data_.num_points(); ++i) {
      const Eigen::Vector3d d = data_.points.col(i) - frame().mid;
      line += (d - d.dot(u) * u).squaredNorm();
    }
    const bool at_line = !ref.x.empty() && std::abs(std::cos(ref.x[1])) <= kLineCosine;
    if (std::isfinite(line) && (ref.x.empty() || at_line || line < ref.objective)) {
      ref.objective = at_line ? std::min(line, ref.objective) : line;
      ref.x.clear();
      ref.method = "the straight-line limit (infinite radius): " + ref.method;
    } else if (!ref.x.empty()) {
      const Circle c = circle_of(ref.x[0], eta * std::tan(ref.x[1]));
      ref.x = {c.center(0), c.center(1), c.center(2), c.normal(0),
               c.normal(1), c.normal(2), c.radius};
    }
    // Every objective is >= 0: a reference at zero to rounding is the global minimum.
    ref.certified = ref.objective <= kZeroObjective * floor;
    return ref;
  }

  std::optional<CircleAnswer> from_reference_x(const std::vector<double>& x) const override {
    const Eigen::Vector3d n(x[3], x[4], x[5]);
    if (!(n.norm() > 0.0) || !(x[6] > 0.0)) return std::nullopt;
    return CircleAnswer{Circle{Eigen::Vector3d(x[0], x[1], x[2]), n.normalized(), x[6]},
                        std::nullopt};
  }

  // The line-safe parameters (φ, ψ): answers that approach the straight line are polished to it,
  // a finite point there, instead of running out of iterations along s → ∞ (issue 27, item 10).
  std::unique_ptr<AnyProblem> polish_formulation() const override { return line_safe(); }

  double scale() const override { return scale_; }
  double objective_floor() const override {
    const double reach =
        std::max(data_.points.cwiseAbs().maxCoeff(),
                 direct_.ok ? direct_.circle.center.norm() + direct_.circle.radius : 0.0);
    return std::max(kObjectiveFloor * scale_ * scale_,
                    rounding_floor(2 * (data_.num_points() - 2), reach));
  }

 private:
  const ChordFrame& frame() const { return direct_.ok ? direct_.frame : fallback_frame_; }

  // The points between, normalised; every `stride`-th of them.
  std::vector<std::array<double, 3>> between(int stride = 1) const {
    const ChordFrame& f = frame();
    std::vector<std::array<double, 3>> out;
    for (int i = 1; i + 1 < data_.num_points(); i += stride) {
      out.push_back(arr((data_.points.col(i) - f.mid) / scale_));
    }
    return out;
  }

  std::unique_ptr<AnyProblem> line_safe(int stride = 1) const {
    const ChordFrame& f = frame();
    return make_problem("line_safe", LineSafeFormulation{between(stride), arr(f.e1), arr(f.e2),
                                                         arr(f.u), f.half_chord / scale_});
  }

  ReducedFormulation reduced(double phi0, double sigma0, int stride = 1) const {
    const ChordFrame& f = frame();
    return ReducedFormulation{between(stride),       arr(f.e1), arr(f.e2),
                              f.half_chord / scale_, phi0,      sigma0};
  }

  // The circle of the reduced parameters: plane angle φ about the chord, centre offset σ = s/L.
  Circle circle_of(double phi, double sigma) const {
    const ChordFrame& f = frame();
    const Eigen::Vector3d n = std::cos(phi) * f.e1 + std::sin(phi) * f.e2;
    const Eigen::Vector3d v = f.u.cross(n);
    const double s = sigma * scale_;
    return {f.mid + s * v, n, std::sqrt(f.half_chord * f.half_chord + s * s)};
  }

  // The inverse for a circle through start and end: its normal is ⊥ the chord and its centre
  // on the bisector plane (up to the feasibility tolerance).
  std::vector<double> reduced_parameters(const Circle& c) const {
    const ChordFrame& f = frame();
    const double phi = std::atan2(c.normal.dot(f.e2), c.normal.dot(f.e1));
    const Eigen::Vector3d v = f.u.cross(std::cos(phi) * f.e1 + std::sin(phi) * f.e2);
    return {phi, (c.center - f.mid).dot(v) / scale_};
  }

  // kEndpointTolerance of the data's size, plus the rounding of distances computed from
  // absolute coordinates (a few ulps of |centre| + R): data far from the origin keep their
  // verdict.
  double endpoint_tolerance() const {
    const double reach = direct_.ok ? direct_.circle.center.norm() + direct_.circle.radius
                                    : data_.points.cwiseAbs().maxCoeff();
    return kEndpointTolerance * scale_ + 16.0 * std::numeric_limits<double>::epsilon() * reach;
  }

  // Algorithm I: no circle. The distances are those from the points between to their
  // projections (the sphere), the endpoint error that of start and end from the sphere.
  Judgement judge_projection(const PaperProjection& p) const {
    Metrics m;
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
    Judgement j;
    j.metrics = as_list(m);
    j.solution = {{"sphere_center", vector_json(p.sphere.center)},
                  {"sphere_radius", p.sphere.radius},
                  {"path", path_json(path.points)}};
    j.infeasible =
        "Algorithm I projects the points between onto the sphere: it gives no circle through "
        "start and end";
    return j;
  }

  Data data_;
  DirectFit direct_;
  double scale_;
  ChordFrame fallback_frame_ = chord_frame(data_);
};

}  // namespace
}  // namespace kinbench::circle

namespace kinbench {

// problems/circle_fit/reproduction.cc
std::vector<Figure> circle_fit_figures(const std::string& problems_dir);

ProblemEntry circle_fit_entry() {
  return {
      .name = "circle_fit",
      .description =
          "Kim et al.: circle through exact start and end points fitting the taught points between",
      .formulations = formulation_entries(circle::CircleInstance::formulations()),
      .direct_solvers = direct_solver_entries(circle::CircleInstance::direct_methods()),
      .metrics = circle::metric_names(),
      .from_json = [](const nlohmann::json& doc) -> std::unique_ptr<Instance> {
        auto instance = std::make_unique<circle::CircleInstance>(circle::from_json(doc));
        if (doc.contains("reference")) {
          instance->adopt_file_reference(read_reference(doc.at("reference"), 7));
        }
        return instance;
      },
      .generator_params =
          {
              {.name = "points",
               .fallback = 9,
               .min = 3,
               .max = 1e6,
               .integer = true,
               .meaning = "taught points, start and end included"},
              {.name = "radius",
               .fallback = 1,
               .min = 0,
               .max = 1e50,
               .min_open = true,
               .meaning = "circle radius"},
              {.name = "sweep_deg",
               .fallback = 120,
               .min = 5,
               .max = 355,
               .meaning = "arc from start to end"},
              {.name = "noise",
               .fallback = 0,
               .min = 0,
               .max = 10,
               .relative_to = "radius",
               .meaning = "Gaussian sigma on every coordinate of the points between"},
              {.name = "seed",
               .fallback = 1,
               .min = 0,
               .max = 9007199254740992.0,
               .integer = true,
               .meaning = "generator seed"},
          },
      .generate =
          [](const nlohmann::json& params) {  // checked by checked_generator_params
            circle::GeneratorParams p;
            p.num_points = static_cast<int>(params.at("points").get<double>());
            p.radius = params.at("radius").get<double>();
            p.sweep_deg = params.at("sweep_deg").get<double>();
            p.noise = params.at("noise").get<double>();
            p.seed = static_cast<std::uint64_t>(params.at("seed").get<double>());
            return circle::to_json(circle::generate(p));
          },
      .generate_trajectory = {},  // no trajectories
      .probe = {.params = {{"points", 9}, {"sweep_deg", 150}, {"noise", 0.0}, {"seed", 3}},
                .error_metric = "rms_distance",
                .tolerance = 1e-6},
      .instance_options = {{.name = "step",
                            .meaning = "arc length between path points (default: the instance's "
                                       "\"step\", else about 1 degree of arc)"}},
      .figures = circle_fit_figures,
  };
}

}  // namespace kinbench
