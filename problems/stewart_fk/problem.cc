// stewart_fk as a registered problem: formulations, the paper's solver and its sensor
// correction, Newton-Raphson, initial guesses, decoding, metrics and validation.
#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/stewart_fk/instances.h"
#include "problems/stewart_fk/model.h"
#include "problems/stewart_fk/paper.h"
#include "solvers/timer.h"

namespace kinbench::stewart {
namespace {

// Leg residuals above this fraction of the mean length mean the lengths fit no pose.
constexpr double kConsistency = 1e-6;
// The same assembly mode as the truth: other modes sit far away (Table 1's other real
// candidate: 12.6 length units and 160° off), while a sensor error of 0.03 (Sec. 4, L7 = 12.47)
// moves the paper's pose by 0.53 units and 5.0°. A heuristic, documented in docs/design.md.
constexpr double kAssemblyPosition = 0.2;
constexpr double kAssemblyRotationDeg = 20.0;

Eigen::Vector3d cayley_of(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return std::tan(aa.angle() / 2.0) * aa.axis();  // infinite at a half turn
}

std::string format(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

struct Pose {
  Eigen::Vector3d p;
  Eigen::Matrix3d R;
};

class StewartInstance final : public Instance {
 public:
  explicit StewartInstance(Data data) : data_(std::move(data)), scale_(length_scale(data_)) {}

  const std::string& name() const override { return data_.name; }

  std::unique_ptr<AnyProblem> formulation(std::string_view name) const override {
    return formulation_with(name, 7);
  }

  std::vector<double> initial_guess(std::string_view formulation,
                                    std::string_view init) const override {
    std::vector<double> x(6, 0.0);
    if (init.empty() || init == "default" || init == "home") {
      // Home: the platform parallel above the base (no rotation), its joints' centroid over
      // the base joints' centroid, at the mean length.
      const Eigen::Vector3d p = data_.base.rowwise().mean() - data_.platform.rowwise().mean() +
                                Eigen::Vector3d(0, 0, scale_);
      for (int k = 0; k < 3; ++k) x[k] = p(k) / scale_;
    } else if (init.substr(0, 15) == "truth-perturbed") {
      if (!data_.truth) throw InputError("init 'truth-perturbed' needs an instance with \"truth\"");
      // Deterministic: 5 % of the mean length along (1, −1, 1)/√3 and 5° about (1, 2, 3)/√14,
      // both times f for "truth-perturbed:f" (0 < f <= 20).
      double f = 1.0;
      if (init.size() > 15) {
        const std::string tail(init.substr(15));
        char* end = nullptr;
        f = tail[0] == ':' ? std::strtod(tail.c_str() + 1, &end) : 0.0;
        if (tail[0] != ':' || end != tail.c_str() + tail.size() || !(f > 0.0 && f <= 20.0)) {
          throw InputError("init '" + std::string(init) +
                           "': expected truth-perturbed:f with 0 < f <= 20");
        }
      }
      const Eigen::Vector3d p =
          data_.truth->p + 0.05 * f * scale_ * Eigen::Vector3d(1, -1, 1).normalized();
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(5.0 * f * M_PI / 180.0, Eigen::Vector3d(1, 2, 3).normalized()) *
          cayley_rotation(data_.truth->c);
      for (int k = 0; k < 3; ++k) x[k] = p(k) / scale_;
      const Eigen::AngleAxisd aa(R);
      const Eigen::Vector3d r =
          formulation == "cayley" ? cayley_of(R) : Eigen::Vector3d(aa.angle() * aa.axis());
      for (int k = 0; k < 3; ++k) x[3 + k] = r(k);
    } else if (init == "previous") {
      throw InputError("init 'previous' needs a trajectory of poses (a suite), not one instance");
    } else {
      throw InputError("stewart_fk has no initial guess '" + std::string(init) +
                       "' (home, truth-perturbed, truth-perturbed:f, previous)");
    }
    return x;
  }

  std::vector<double> initial_guess_from(std::string_view formulation,
                                         const Outcome& previous) const override {
    const auto& s = previous.solution;
    if (!s.is_object() || !s.contains("p") || !s.contains("R")) {
      throw InputError("init 'previous': the previous step has no pose");
    }
    Eigen::Vector3d p;
    Eigen::Matrix3d R;
    for (int k = 0; k < 3; ++k) p(k) = s["p"][k].get<double>();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) R(i, j) = s["R"][i][j].get<double>();
    }
    std::vector<double> x(6);
    for (int k = 0; k < 3; ++k) x[k] = p(k) / scale_;
    const Eigen::AngleAxisd aa(R);
    const Eigen::Vector3d r =
        formulation == "cayley" ? cayley_of(R) : Eigen::Vector3d(aa.angle() * aa.axis());
    for (int k = 0; k < 3; ++k) x[3 + k] = r(k);
    return x;
  }

  Outcome solve(std::string_view solver, std::string_view formulation,
                const SolveOptions& options) const override {
    Outcome out;
    out.solver = solver;
    std::optional<Pose> pose;
    int num_candidates = -1;
    if (solver == "paper" || solver == "paper:corrected") {
      out.formulation = kClosedForm;
      Stopwatch timer;
      PaperSolution s;
      if (solver == "paper") {
        s = paper_solve(data_);
      } else {
        const CorrectedSolution cs = paper_corrected(data_);
        s = cs.solution;
        out.result.iterations = cs.steps;
        out.solution["corrected_sensor_length"] = cs.corrected_sensor_length;
        out.solution["correction_steps"] = cs.steps;
      }
      out.result.solve_time_s = timer.seconds();
      out.result.raw_status = "closed form";
      num_candidates = static_cast<int>(s.candidates.size());
      auto candidates = nlohmann::json::array();
      for (const auto& c : s.candidates) {
        candidates.push_back(
            {{"p", vector_json(c.p)}, {"c", vector_json(c.c)}, {"eq33_residual", c.eq33_residual}});
      }
      out.solution["candidates"] = candidates;
      auto roots = nlohmann::json::array();
      for (const auto& r : s.roots) roots.push_back({r.real(), r.imag()});
      out.solution["c3_roots"] = roots;
      if (!s.ok || !s.reason.empty()) {
        out.result.status = s.ok ? Status::kMaxIterations : Status::kFailed;
        out.result.reason = s.reason;
        if (!s.ok) return out;
      } else {
        out.result.status = Status::kOk;
      }
      pose = Pose{s.p, s.R};
      if (s.pre_rotation != 0.0) out.solution["pre_rotation_rad"] = s.pre_rotation;
      out.solution["polish_steps"] = s.polish_steps;
    } else if (solver == "newton") {
      out.formulation = "rotvec";
      pose = newton(options, &out.result);
    } else {
      out.formulation = formulation;
      const auto problem = this->formulation(formulation);
      out.result = run_backend(solver, *problem, options);
      if (out.result.x.empty() || out.result.status == Status::kSkipped) return out;
      pose = decode(formulation, out.result.x);
    }
    if (!pose) return out;
    finish(*pose, num_candidates, &out);
    return out;
  }

 private:
  std::unique_ptr<AnyProblem> formulation_with(std::string_view name, int legs) const {
    if (name != "cayley" && name != "rotvec") {
      throw InputError("stewart_fk has no formulation '" + std::string(name) +
                       "' (cayley, rotvec)");
    }
    Legs l;
    l.count = legs;
    for (int i = 0; i < 7; ++i) {
      for (int k = 0; k < 3; ++k) {
        l.a[i][k] = data_.base(k, i) / scale_;
        l.b[i][k] = data_.platform(k, i) / scale_;
      }
      l.L[i] = data_.lengths(i) / scale_;
    }
    const auto x0 = initial_guess(name, "home");
    std::array<double, 6> start{};
    std::copy(x0.begin(), x0.end(), start.begin());
    if (name == "cayley") return make_problem("cayley", CayleyFormulation{l, start});
    return make_problem("rotvec", RotvecFormulation{l, start});
  }

  Pose decode(std::string_view formulation, const std::vector<double>& x) const {
    const Eigen::Vector3d p = scale_ * Eigen::Vector3d(x[0], x[1], x[2]);
    const Eigen::Vector3d r(x[3], x[4], x[5]);
    if (formulation == "cayley") return {p, cayley_rotation(r)};
    const Eigen::Matrix3d R = r.norm() > 0.0
                                  ? Eigen::AngleAxisd(r.norm(), r / r.norm()).toRotationMatrix()
                                  : Eigen::Matrix3d::Identity();
    return {p, R};
  }

  // Plain Newton–Raphson on legs 1..6 (the paper's named alternative), rotation vector, Jet
  // Jacobian of the same model; no line search, no damping.
  std::optional<Pose> newton(const SolveOptions& options, SolveResult* result) const {
    const auto problem = formulation_with("rotvec", 6);
    Stopwatch timer;
    std::vector<double> x;
    try {
      x = options.initial_guess.empty() ? initial_guess("rotvec", "home")
                                        : starting_point(*problem, options);
    } catch (const std::exception& e) {
      record_exception(e, result);
      return std::nullopt;
    }
    Eigen::Matrix<double, 6, 1> r;
    Eigen::Matrix<double, 6, 6, Eigen::RowMajor> J;
    result->status = Status::kMaxIterations;
    result->reason = "Newton-Raphson reached the iteration limit";
    for (int it = 0; it < options.max_iterations; ++it) {
      ++result->evaluations;
      if (!problem->evaluate(x.data(), r.data(), J.data())) {
        result->status = Status::kFailed;
        result->reason = "the model could not be evaluated";
        break;
      }
      const Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(J);
      if (!lu.isInvertible()) {
        result->status = Status::kFailed;
        result->reason = "singular Jacobian (a singular configuration of the six legs)";
        break;
      }
      const Eigen::Matrix<double, 6, 1> step = lu.solve(-r);
      for (int k = 0; k < 6; ++k) x[k] += step(k);
      result->iterations = it + 1;
      if (!step.allFinite()) {
        result->status = Status::kFailed;
        result->reason = "the iteration diverged";
        break;
      }
      if (step.norm() <= options.parameter_tolerance *
                             (1.0 + Eigen::Map<Eigen::Matrix<double, 6, 1>>(x.data()).norm())) {
        result->status = Status::kOk;
        result->reason.clear();
        break;
      }
    }
    result->solve_time_s = timer.seconds();
    result->raw_status = "newton";
    result->x = x;
    if (result->status == Status::kFailed &&
        !Eigen::Map<Eigen::Matrix<double, 6, 1>>(x.data()).allFinite()) {
      return std::nullopt;
    }
    return decode("rotvec", x);
  }

  void finish(const Pose& pose, int num_candidates, Outcome* out) const {
    const Eigen::Matrix<double, 7, 1> legs = leg_lengths(data_, pose.p, pose.R) - data_.lengths;
    const double leg_rms = std::sqrt(legs.squaredNorm() / 7.0),
                 leg_max = legs.cwiseAbs().maxCoeff();
    const Eigen::Vector3d c = cayley_of(pose.R);
    const Eigen::Matrix3d& R = pose.R;
    out->solution["p"] = vector_json(pose.p);
    out->solution["c"] = c.allFinite() ? vector_json(c) : nlohmann::json(nullptr);
    out->solution["R"] = {
        {R(0, 0), R(0, 1), R(0, 2)}, {R(1, 0), R(1, 1), R(1, 2)}, {R(2, 0), R(2, 1), R(2, 2)}};
    out->solution["leg_residuals"] = std::vector<double>(legs.data(), legs.data() + 7);
    out->metrics = {{"leg_rms", leg_rms}, {"leg_max", leg_max}};
    out->metrics.push_back({"num_real_candidates", num_candidates >= 0 ? num_candidates : NAN});
    out->result.objective = 0.5 * legs.squaredNorm();
    double position_error = NAN, rotation_error = NAN, assembly = NAN;
    if (data_.truth) {
      position_error = (pose.p - data_.truth->p).norm();
      const Eigen::AngleAxisd d(pose.R.transpose() * cayley_rotation(data_.truth->c));
      rotation_error = d.angle() * 180.0 / M_PI;
      assembly =
          (position_error <= kAssemblyPosition * scale_ && rotation_error <= kAssemblyRotationDeg)
              ? 1.0
              : 0.0;
    }
    out->metrics.push_back({"position_error", position_error});
    out->metrics.push_back({"rotation_error_deg", rotation_error});
    out->metrics.push_back({"assembly_ok", assembly});
    if (out->result.status != Status::kOk) return;
    if (assembly == 0.0) {
      out->result.status = Status::kWrongSolution;
      out->result.reason = "converged to another assembly mode than the truth's";
      return;
    }
    if (leg_max > kConsistency * scale_) {
      // Documented choice (docs/design.md): the pose is returned with status ok, and the
      // reason says that the lengths fit no pose exactly, with the residual.
      out->result.reason = "warning: the lengths fit no pose exactly (largest leg residual " +
                           format(leg_max) + ", " + format(leg_max / scale_) +
                           " of the mean length)";
      out->solution["warning"] = out->result.reason;
    }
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
  if (seed != std::floor(seed) || seed < 0 || seed > 9007199254740992.0) {
    throw InputError("seed must be a non-negative integer");
  }
  if (!(noise >= 0.0)) throw InputError("noise must not be negative");
  if (!(radius > 0.0 && radius <= 1e50)) throw InputError("radius must be positive, at most 1e50");
  if (!(max_angle >= 0.0 && max_angle < 180.0)) {
    throw InputError("rotation_deg must be in [0, 180)");
  }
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
    truth.c = cayley_of(R);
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

ProblemEntry stewart_fk_entry() {
  return {
      "stewart_fk",
      "Lee & Shim 2001: 6-6 Stewart platform (planar) pose from 6 legs and 1 extra length sensor",
      {{"cayley", "position and Cayley vector (6), the paper's parameters; 7 length residuals",
        false},
       {"rotvec", "position and rotation vector (6); 7 length residuals", false}},
      {{"paper",
        "Lee & Shim elimination to a degree-8 polynomial in c3, back-substitution, "
        "selection (Eq. 7-33)"},
       {"paper:corrected",
        "the same with the sensor reading corrected by secant steps (Eq. 34-36)"},
       {"newton", "plain Newton-Raphson on the six legs from the initial guess (rotation vector)",
        true}},
      {"leg_rms", "leg_max", "num_real_candidates", "position_error", "rotation_error_deg",
       "assembly_ok"},
      [](const nlohmann::json& doc) -> std::unique_ptr<Instance> {
        return std::make_unique<stewart::StewartInstance>(stewart::from_json(doc));
      },
      {"seed", "noise", "noise_all", "rotation_deg", "radius"},
      [](const nlohmann::json& params) { return stewart::to_json(stewart::generate(params)); },
      [](const nlohmann::json& params, int steps) {
        std::vector<nlohmann::json> out;
        for (const auto& d : stewart::generate_trajectory(params, steps)) {
          out.push_back(stewart::to_json(d));
        }
        return out;
      },
  };
}

}  // namespace kinbench
