// stewart_fk as a registered problem: formulations, the paper's solver and its sensor
// correction, Newton-Raphson, initial guesses, decoding, the judgement of a pose (Σ leg
// residual², metrics) and the reference (the exact pose, or the best of a multi-start).
#include <ceres/jet.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>

#include "core/timer.h"
#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/rotation.h"
#include "problems/stewart_fk/instances.h"
#include "problems/stewart_fk/model.h"
#include "problems/stewart_fk/paper.h"
#include "problems/stewart_fk/search.h"

namespace kinbench::stewart {
namespace {

// The rotations of the reference's covering of SO(3) on measured lengths (search.h). Measured:
// on 240 seeded instances (rotations up to 180°, noise 3e-3 to 0.1 on the sensor or on every
// length) 128 and 512 rotations found the same best minimum as 4096; 1024 keeps a margin, at
// about 20 µs a descent (20 ms an instance).
constexpr int kCoveringStarts = 1024;

struct Pose {
  Eigen::Vector3d p;
  Eigen::Matrix3d R;
};

class StewartInstance final : public ProblemInstance<Pose> {
 public:
  explicit StewartInstance(Data data) : data_(std::move(data)), scale_(length_scale(data_)) {}

  const std::string& name() const override { return data_.name; }

  std::unique_ptr<AnyProblem> formulation(std::string_view name) const override {
    return make_formulation(formulations(), *this, "stewart_fk", name);
  }

  // The formulations, declared once (the first is the problem's default; has_equalities is
  // each model's).
  static const std::vector<Formulation<StewartInstance>>& formulations() {
    static const std::vector<Formulation<StewartInstance>> table = {
        formulation_row("cayley",
                        "position and Cayley vector (6), the paper's parameters; 7 length "
                        "residuals",
                        &StewartInstance::cayley, &StewartInstance::decode_cayley),
        formulation_row("rotvec", "position and rotation vector (6); 7 length residuals",
                        &StewartInstance::rotvec, &StewartInstance::decode_rotvec),
    };
    return table;
  }

  std::vector<double> initial_guess(std::string_view formulation,
                                    std::string_view init) const override {
    if (init.empty() || init == "default" || init == "home") return parameters(formulation, home());
    if (init.substr(0, 15) == "truth-perturbed") {
      if (!data_.truth) throw InputError("init 'truth-perturbed' needs an instance with \"truth\"");
      // Deterministic: 5 % of the mean length along (1, −1, 1)/√3 and 5° about (1, 2, 3)/√14,
      // both times f for "truth-perturbed:f" (0 < f <= 20).
      double f = 1.0;
      if (init.size() > 15) {
        // Strictly: the whole tail a number (no spaces, no hex), 0 < f <= 20.
        const std::string_view tail = init.substr(15);
        const auto [end, ec] = std::from_chars(tail.data() + 1, tail.data() + tail.size(), f);
        if (tail[0] != ':' || ec != std::errc() || end != tail.data() + tail.size() ||
            !(f > 0.0 && f <= 20.0)) {
          throw InputError("init '" + excerpt(init) +
                           "': expected truth-perturbed:f with 0 < f <= 20");
        }
      }
      const Eigen::Vector3d p =
          data_.truth->p + 0.05 * f * scale_ * Eigen::Vector3d(1, -1, 1).normalized();
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(5.0 * f * M_PI / 180.0, Eigen::Vector3d(1, 2, 3).normalized()) *
          cayley_rotation(data_.truth->c);
      return parameters(formulation, {p, R});
    }
    if (init == "previous") {
      throw InputError("init 'previous' needs a trajectory of poses (a suite), not one instance");
    }
    throw InputError("stewart_fk has no initial guess '" + excerpt(init) +
                     "' (home, truth-perturbed, truth-perturbed:f, previous)");
  }

 protected:
  std::optional<Direct> run_direct(std::string_view solver,
                                   const SolveOptions& options) const override {
    return run_method(direct_methods(), *this, solver, options);
  }

  Direct paper(const SolveOptions&) const {
    Direct d = closed_form_direct();
    Stopwatch timer;
    const PaperSolution s = paper_solve(data_);
    d.result.solve_time_s = timer.seconds();
    return paper_outcome(s, std::move(d));
  }

  Direct paper_with_correction(const SolveOptions&) const {
    Direct d = closed_form_direct();
    Stopwatch timer;
    const CorrectedSolution cs = paper_corrected(data_);
    d.result.iterations = cs.steps;
    d.solution["corrected_sensor_length"] = cs.corrected_sensor_length;
    d.solution["correction_steps"] = cs.steps;
    d.result.solve_time_s = timer.seconds();
    return paper_outcome(cs.solution, std::move(d));
  }

  // The elimination's answer, candidates and roots as a direct solver's outcome.
  static Direct paper_outcome(const PaperSolution& s, Direct d) {
    d.metrics = {{"num_real_candidates", static_cast<double>(s.candidates.size())}};
    auto candidates = nlohmann::json::array();
    for (const auto& c : s.candidates) {
      candidates.push_back({{"p", vector_json(c.p)},
                            {"c", vector_json(c.c)},
                            {"selection_residual", c.selection_residual},
                            {"triple_root", c.triple_root}});
    }
    d.solution["candidates"] = candidates;
    auto roots = nlohmann::json::array();
    for (const auto& r : s.roots) roots.push_back({r.real(), r.imag()});
    d.solution["c3_roots"] = roots;
    if (!s.ok) {
      fail(&d, Status::kFailed, s.reason);
      return d;
    }
    d.result.status = s.reason.empty() ? Status::kOk : Status::kMaxIterations;
    d.result.reason = s.reason;
    d.answer = Pose{s.p, s.R};
    if (s.pre_rotation != 0.0) d.solution["pre_rotation_rad"] = s.pre_rotation;
    d.solution["polish_steps"] = s.polish_steps;
    if (s.triple_root) d.solution["triple_root"] = true;
    if (s.six_leg_polish) d.solution["six_leg_polish"] = true;
    return d;
  }

 public:
  // The direct methods, declared once (the first is the problem's default solver).
  static const std::vector<DirectMethod<StewartInstance>>& direct_methods() {
    static const std::vector<DirectMethod<StewartInstance>> methods = {
        {{"paper",
          "Lee & Shim elimination to a degree-8 polynomial in c3, back-substitution, "
          "selection (Eq. 7-33)"},
         &StewartInstance::paper},
        {{"paper:corrected",
          "the same with the sensor reading corrected by secant steps (Eq. 34-36)"},
         &StewartInstance::paper_with_correction},
        {{"newton", "plain Newton-Raphson on the six legs from the initial guess (rotation vector)",
          "rotvec"},
         &StewartInstance::newton},
    };
    return methods;
  }

 protected:
  std::optional<Pose> decode(std::string_view formulation,
                             const std::vector<double>& x) const override {
    return decode_formulation(formulations(), *this, formulation, x);
  }

  void solution_fields(const Pose& pose, nlohmann::json* solution) const override {
    const Eigen::Matrix<double, 7, 1> legs = leg_lengths(data_, pose.p, pose.R) - data_.lengths;
    const Eigen::Vector3d c = cayley_vector(pose.R);
    const Eigen::Matrix3d& R = pose.R;
    (*solution)["p"] = vector_json(pose.p);
    (*solution)["c"] = c.allFinite() ? vector_json(c) : nlohmann::json(nullptr);
    (*solution)["R"] = {
        {R(0, 0), R(0, 1), R(0, 2)}, {R(1, 0), R(1, 1), R(1, 2)}, {R(2, 0), R(2, 1), R(2, 2)}};
    (*solution)["leg_residuals"] = std::vector<double>(legs.data(), legs.data() + 7);
  }

  Judgement judge(const Pose& pose) const override {
    Judgement j;
    const Eigen::Matrix<double, 7, 1> legs = leg_lengths(data_, pose.p, pose.R) - data_.lengths;
    const double leg_max = legs.cwiseAbs().maxCoeff();
    j.objective = legs.squaredNorm();
    j.metrics = {{"leg_rms", std::sqrt(legs.squaredNorm() / 7.0)}, {"leg_max", leg_max}};
    double position_error = NAN, rotation_error = NAN;
    if (data_.truth) {
      position_error = (pose.p - data_.truth->p).norm();
      const Eigen::AngleAxisd d(pose.R.transpose() * cayley_rotation(data_.truth->c));
      rotation_error = d.angle() * 180.0 / M_PI;
    }
    j.metrics.push_back({"position_error", position_error});
    j.metrics.push_back({"rotation_error_deg", rotation_error});
    // Said only when kinbench's own best pose leaves residuals: the reference is not zero.
    const Reference& ref = reference();
    if (!ref.certified && !ref.x.empty()) {
      const Pose best = *from_reference_x(ref.x);
      const double best_max =
          (leg_lengths(data_, best.p, best.R) - data_.lengths).cwiseAbs().maxCoeff();
      j.note =
          "the lengths fit no pose exactly: the best pose kinbench found (the reference, "
          "reached from " +
          std::to_string(ref.best_hits) + " of " + std::to_string(ref.starts) +
          " starts) leaves a largest leg residual of " + short_number(best_max) + ", " +
          short_number(best_max / scale_) + " of the mean length";
      j.solution["warning"] = j.note;
    }
    j.polish_x = parameters("rotvec", pose);
    return j;
  }

  // Consistent lengths: the exact pose (the paper's, polished), certified by its zero
  // objective. Measured lengths: the best of local minimisations from every real candidate of
  // `paper` and `paper:corrected`, the truth when known and home (Ceres' LM, as the verdict's
  // polish), then from kCoveringStarts rotations covering SO(3), each with its best-fit position
  // (search.h: an independent LM on the seven legs), whose best end the polish finishes. Every
  // end counts towards the minima and the best minimum's hits (record_minima).
  Reference compute_reference() const override {
    std::vector<Pose> poses;
    const PaperSolution paper = paper_solve(data_);
    const CorrectedSolution corrected = paper_corrected(data_);
    for (const PaperSolution* s : {&paper, &corrected.solution}) {
      if (s->ok) poses.push_back({s->p, s->R});
      for (const auto& c : s->candidates) poses.push_back({c.p, cayley_rotation(c.c)});
    }
    int from_paper = 0;  // the starts from the paper's poses (the first, when finite)
    for (const Pose& pose : poses) from_paper += pose.p.allFinite() && pose.R.allFinite();
    if (data_.truth) poses.push_back({data_.truth->p, cayley_rotation(data_.truth->c)});
    poses.push_back(home());
    const auto problem = formulation("rotvec");
    const double floor = objective_floor(), zero = kZeroObjective * floor;
    Reference ref;
    std::vector<double> ends;
    std::vector<bool> converged;
    auto consider = [&](const LocalMinimum& m) {
      const double objective = scale_ * scale_ * m.squared_norm;
      ends.push_back(objective);
      converged.push_back(m.converged);
      if (std::isfinite(objective) && !(objective >= ref.objective)) {
        ref.objective = objective;
        ref.x = m.x;
      }
    };
    for (const Pose& pose : poses) {
      if (ref.objective <= zero) break;  // zero to rounding: the global minimum
      if (!(pose.p.allFinite() && pose.R.allFinite())) continue;
      consider(local_minimum(*problem, parameters("rotvec", pose), 100));
    }
    const int local_starts = static_cast<int>(ends.size());
    bool covered = false;
    if (!(ref.objective <= zero)) {
      covered = true;
      std::optional<Descent> best;
      size_t best_end = 0;
      for (const Eigen::Quaterniond& q : rotation_covering(kCoveringStarts)) {
        const Eigen::Matrix3d R = q.toRotationMatrix();
        Descent d = descend(data_, position_for(data_, R), R);
        ends.push_back(d.objective);
        converged.push_back(d.converged);
        if (std::isfinite(d.objective) && (!best || d.objective < best->objective)) {
          best = std::move(d);
          best_end = ends.size() - 1;
          if (best->objective <= zero) break;
        }
      }
      // The polish from the covering's best end: the reference is what the verdict's own polish
      // reaches there (its end replaces that descent's, the same start, in the record).
      if (best) {
        consider(local_minimum(*problem, parameters("rotvec", {best->p, best->R}), 100));
        ends[best_end] = ends.back(), converged[best_end] = converged.back();
        ends.pop_back(), converged.pop_back();
      }
    }
    ref.starts = static_cast<int>(ends.size());
    record_minima(ends, converged, floor, &ref);
    if (ref.x.empty()) {
      ref.method = "none: no start gave a finite objective";
      return ref;
    }
    const Pose best = decode("rotvec", ref.x).value();
    const Eigen::Vector3d w = rotation_vector(best.R);
    ref.x = {best.p(0), best.p(1), best.p(2), w(0), w(1), w(2)};
    ref.certified = ref.objective <= zero;
    const std::string covering = std::to_string(kCoveringStarts) +
                                 " rotations covering SO(3) (super-Fibonacci) with their "
                                 "best-fit positions, LM on the seven legs";
    if (ref.certified) {
      ref.method = !covered && local_starts <= from_paper ? "the exact pose: LM from the paper's"
                   : covered                              ? "the exact pose: " + covering
                                                          : "the exact pose: multi-start LM";
    } else {
      ref.method = "multi-start: LM from the paper's candidates, truth and home; " + covering;
    }
    return ref;
  }

  std::optional<Pose> from_reference_x(const std::vector<double>& x) const override {
    return Pose{Eigen::Vector3d(x[0], x[1], x[2]),
                rotation_matrix(Eigen::Vector3d(x[3], x[4], x[5]))};
  }

  std::unique_ptr<AnyProblem> polish_formulation() const override { return formulation("rotvec"); }

  double scale() const override { return scale_; }
  double objective_floor() const override {
    const double reach =
        std::max(data_.base.cwiseAbs().maxCoeff(), data_.platform.cwiseAbs().maxCoeff()) +
        data_.lengths.maxCoeff();
    return std::max(kObjectiveFloor * scale_ * scale_, rounding_floor(7, reach));
  }

 private:
  // Home: the platform parallel above the base (no rotation), its joints' centroid over the
  // base joints' centroid, at the mean length.
  Pose home() const {
    return {data_.base.rowwise().mean() - data_.platform.rowwise().mean() +
                Eigen::Vector3d(0, 0, scale_),
            Eigen::Matrix3d::Identity()};
  }

  // A pose as parameters of a formulation: p / L̄, then the Cayley or rotation vector.
  std::vector<double> parameters(std::string_view formulation, const Pose& pose) const {
    const Eigen::Vector3d r =
        formulation == "cayley" ? cayley_vector(pose.R) : rotation_vector(pose.R);
    return {pose.p(0) / scale_, pose.p(1) / scale_, pose.p(2) / scale_, r(0), r(1), r(2)};
  }

  // The joints and lengths, normalised by the mean length.
  Legs normalised_legs() const {
    Legs l;
    for (int i = 0; i < 7; ++i) {
      for (int k = 0; k < 3; ++k) {
        l.a[i][k] = data_.base(k, i) / scale_;
        l.b[i][k] = data_.platform(k, i) / scale_;
      }
      l.L[i] = data_.lengths(i) / scale_;
    }
    return l;
  }

  // The start of a formulation's backends: home, in that formulation's parameters.
  std::array<double, 6> home_start(std::string_view formulation) const {
    const auto x0 = parameters(formulation, home());
    std::array<double, 6> start{};
    std::copy(x0.begin(), x0.end(), start.begin());
    return start;
  }
  CayleyFormulation cayley() const { return {normalised_legs(), home_start("cayley")}; }
  RotvecFormulation rotvec() const { return {normalised_legs(), home_start("rotvec")}; }

  std::optional<Pose> decode_cayley(const std::vector<double>& x) const {
    return Pose{scale_ * Eigen::Vector3d(x[0], x[1], x[2]),
                cayley_rotation(Eigen::Vector3d(x[3], x[4], x[5]))};
  }
  std::optional<Pose> decode_rotvec(const std::vector<double>& x) const {
    return Pose{scale_ * Eigen::Vector3d(x[0], x[1], x[2]),
                rotation_matrix(Eigen::Vector3d(x[3], x[4], x[5]))};
  }

  // Plain Newton–Raphson on legs 1..6 (the paper's named alternative), rotation vector; no line
  // search, no damping. The model is the six-leg formulation itself, its Jacobian from
  // fixed-size Jets of it (ceres::Jet<double, 6>), the step from a partial-pivoting LU: nothing
  // in the loop touches the heap (issue 15, item 4).
  Direct newton(const SolveOptions& options) const {
    Direct d;
    SolveResult* result = &d.result;
    Stopwatch timer;
    const SixLegRotvecFormulation model{normalised_legs(), {}};
    using Vector6 = Eigen::Matrix<double, 6, 1>;
    Vector6 x;
    try {
      const std::vector<double> start =
          options.initial_guess.empty() ? parameters("rotvec", home()) : options.initial_guess;
      if (start.size() != 6) {
        throw std::invalid_argument("initial guess has " + std::to_string(start.size()) +
                                    " values, formulation 'rotvec' has 6 parameters");
      }
      for (int k = 0; k < 6; ++k) x(k) = start[k];
    } catch (const std::exception& e) {
      record_exception(e, result);
      return d;
    }
    using Jet = ceres::Jet<double, 6>;
    std::array<Jet, 6> xj, rj;
    Vector6 r;
    Eigen::Matrix<double, 6, 6> J;
    result->status = Status::kMaxIterations;
    result->reason = "Newton-Raphson reached the iteration limit";
    for (int it = 0; it < options.max_iterations; ++it) {
      ++result->evaluations;  // residuals and Jacobian, from one Jet pass
      ++result->jacobian_evaluations;
      for (int k = 0; k < 6; ++k) xj[k] = Jet(x(k), k);
      if (!model.residuals(xj.data(), rj.data())) {
        result->status = Status::kFailed;
        result->reason = "the model could not be evaluated";
        break;
      }
      for (int i = 0; i < 6; ++i) {
        r(i) = rj[i].a;
        J.row(i) = rj[i].v.transpose();
      }
      const Eigen::PartialPivLU<Eigen::Matrix<double, 6, 6>> lu(J);
      // FullPivLU's rank test on this LU's pivots: a pivot at rounding relative to the largest
      // (6 ε, Eigen's default threshold at this size) is a singular configuration of the legs.
      const Vector6 pivots = lu.matrixLU().diagonal().cwiseAbs();
      if (!(pivots.minCoeff() > 6.0 * std::numeric_limits<double>::epsilon() * pivots.maxCoeff())) {
        result->status = Status::kFailed;
        result->reason = "singular Jacobian (a singular configuration of the six legs)";
        break;
      }
      const Vector6 step = lu.solve(-r);
      x += step;
      result->iterations = it + 1;
      if (!step.allFinite()) {
        result->status = Status::kFailed;
        result->reason = "the iteration diverged";
        break;
      }
      if (step.norm() <= options.parameter_tolerance * (1.0 + x.norm())) {
        result->status = Status::kOk;
        result->reason.clear();
        break;
      }
    }
    result->solve_time_s = timer.seconds();
    result->raw_status = "newton";
    result->x.assign(x.data(), x.data() + 6);
    if (x.allFinite()) d.answer = decode("rotvec", result->x);
    return d;
  }

  Data data_;
  double scale_;
};

double get(const nlohmann::json& params, const char* key, double fallback) {
  return params.contains(key) ? read_finite(params[key], key) : fallback;
}

}  // namespace

Data generate(const nlohmann::json& params) {
  const double seed = get(params, "seed", 1);
  const double noise = get(params, "noise", 0.0);
  const double noise_all = get(params, "noise_all", 0.0);
  const double max_angle = get(params, "rotation_deg", 30.0);
  const double radius = get(params, "radius", 1.0);
  // The ranges are the registry's GeneratorParam table, checked by checked_generator_params.
  std::mt19937_64 rng(static_cast<std::uint64_t>(seed));
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  Data d;
  // Six joints round a circle with jittered angles and radii (not symmetric), the sensor's
  // ends inside; the platform about 0.6 the base's size.
  auto ring = [&](double r, Eigen::Matrix<double, 3, 7>* m) {
    for (int i = 0; i < 6; ++i) {
      const double angle = 2.0 * M_PI * i / 6.0 + 0.3 * u(rng);
      const double ri = r * (1.0 + 0.2 * u(rng));
      m->col(i) << ri * std::cos(angle), ri * std::sin(angle), 0.0;
    }
    m->col(6) << 0.5 * r * u(rng), 0.5 * r * u(rng), 0.0;
  };
  ring(radius, &d.base);
  ring(0.6 * radius, &d.platform);
  Truth t;
  t.p << 0.2 * radius * u(rng), 0.2 * radius * u(rng), radius * (1.15 + 0.35 * u(rng));
  Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng));
  axis.normalize();
  const double angle = max_angle * M_PI / 180.0 * 0.5 * (1.0 + u(rng));
  t.c = std::tan(angle / 2.0) * axis;
  d.truth = t;
  d.lengths = leg_lengths(d, t.p, cayley_rotation(t.c));
  for (int i = 0; i < 7; ++i) {
    if (i == 6 || noise_all != 0.0) d.lengths(i) += noise * normal(rng);
    if (!(d.lengths(i) > 0.0)) {
      // Lengths are about 1.2 radius; a noise near its bound can still draw below zero.
      throw InputError("noise = " + shortest_text(noise) + " made length " + std::to_string(i + 1) +
                       " non-positive for seed " +
                       std::to_string(static_cast<std::uint64_t>(seed)) + "; use a smaller noise");
    }
  }
  d.name = "stewart_seed" + std::to_string(static_cast<std::uint64_t>(seed));
  d.source = "kinbench stewart_fk generator";
  return d;
}

std::vector<Data> generate_trajectory(const nlohmann::json& params, int steps) {
  nlohmann::json noiseless = params;
  noiseless["noise"] = 0.0;
  const Data first = generate(noiseless);
  const double radius = get(params, "radius", 1.0), noise = get(params, "noise", 0.0);
  const bool noise_all = get(params, "noise_all", 0.0) != 0.0;
  std::mt19937_64 rng(static_cast<std::uint64_t>(get(params, "seed", 1)) + 0x9e3779b97f4a7c15ULL);
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Matrix3d R0 = cayley_rotation(first.truth->c);
  const Eigen::Vector3d axis = Eigen::Vector3d(0.2, -0.5, 0.8).normalized();
  std::vector<Data> out;
  for (int k = 0; k < steps; ++k) {
    const double t = steps > 1 ? static_cast<double>(k) / (steps - 1) : 0.0;
    Data d = first;
    Truth truth;
    truth.p =
        first.truth->p + 0.1 * radius *
                             Eigen::Vector3d(std::sin(2 * M_PI * t), std::cos(2 * M_PI * t) - 1.0,
                                             0.5 * std::sin(4 * M_PI * t));
    const Eigen::Matrix3d R = Eigen::AngleAxisd(20.0 * M_PI / 180.0 * t, axis) * R0;
    truth.c = cayley_vector(R);
    d.truth = truth;
    d.lengths = leg_lengths(d, truth.p, R);
    for (int i = 0; i < 7; ++i) {
      if (i == 6 || noise_all) d.lengths(i) += noise * normal(rng);
    }
    d.name = first.name + "_step" + std::to_string(k);
    d.source = "kinbench stewart_fk trajectory generator";
    out.push_back(d);
  }
  return out;
}

}  // namespace kinbench::stewart

namespace kinbench {

// problems/stewart_fk/reproduction.cc
std::vector<Figure> stewart_fk_figures(const std::string& problems_dir);

ProblemEntry stewart_fk_entry() {
  return {
      .name = "stewart_fk",
      .description =
          "Lee & Shim 2001: 6-6 Stewart platform (planar) pose from 6 legs and 1 extra "
          "length sensor",
      .formulations = formulation_entries(stewart::StewartInstance::formulations()),
      .direct_solvers = direct_solver_entries(stewart::StewartInstance::direct_methods()),
      .metrics = {"leg_rms", "leg_max", "num_real_candidates", "position_error",
                  "rotation_error_deg"},
      .from_json = [](const nlohmann::json& doc) -> std::unique_ptr<Instance> {
        auto instance = std::make_unique<stewart::StewartInstance>(stewart::from_json(doc));
        if (doc.contains("reference")) {
          instance->adopt_file_reference(read_reference(doc.at("reference"), 6));
        }
        return instance;
      },
      .generator_params =
          {
              {.name = "seed",
               .fallback = 1,
               .min = 0,
               .max = 9007199254740992.0,
               .integer = true,
               .meaning = "generator seed"},
              {.name = "noise",
               .fallback = 0,
               .min = 0,
               .max = 0.25,
               .relative_to = "radius",
               .meaning = "Gaussian sigma on the sensor length (and the legs with noise_all = 1)"},
              {.name = "noise_all",
               .fallback = 0,
               .min = 0,
               .max = 1,
               .integer = true,
               .meaning = "1: noise on the six legs too"},
              {.name = "rotation_deg",
               .fallback = 30,
               .min = 0,
               .max = 180,
               .max_open = true,
               .meaning = "largest rotation from home, about a random axis"},
              {.name = "radius",
               .fallback = 1,
               .min = 0,
               .max = 1e50,
               .min_open = true,
               .meaning = "base joint circle radius"},
          },
      .generate =
          [](const nlohmann::json& params) { return stewart::to_json(stewart::generate(params)); },
      .generate_trajectory =
          [](const nlohmann::json& params, int steps) {
            std::vector<nlohmann::json> out;
            for (const auto& d : stewart::generate_trajectory(params, steps)) {
              out.push_back(stewart::to_json(d));
            }
            return out;
          },
      .near_truth_init = "truth-perturbed",
      .probe = {.params = {{"seed", 3}, {"noise", 0.0}},
                .error_metric = "position_error",
                .tolerance = 1e-6},
      .figures = stewart_fk_figures,
  };
}

}  // namespace kinbench
