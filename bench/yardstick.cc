#include "bench/yardstick.h"

#include <ceres/ceres.h>
#include <ceres/tiny_solver.h>
#include <ceres/tiny_solver_autodiff_function.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <optional>
#include <sstream>
#include <vector>

#include "bench/meta.h"  // utc_now

namespace kinbench {
namespace {

// An answer within this of the one the data was made from is the known one. The fits are
// zero-residual and converge quadratically (their error is ~1e-12); a wrong answer (a
// miscompiled or broken library) is off by far more than this.
constexpr double kAnswerTolerance = 1e-7;

// Part 1: y = a exp(-b t) + c at t = 0, 0.1, ..., 3.9, from (a, b, c) = (2 + 0.05 k, 0.8 + 0.03 k,
// 0.4 - 0.01 k), k = 0 .. 39, each fitted from 4 starts around it: the exact minimiser is the
// (a, b, c) the data were made from (zero residual; the three are identifiable from 40 points).
constexpr int kDecayPoints = 40, kDecaySets = 40;

struct ExponentialDecay {
  template <typename T>
  bool operator()(const T* p, T* r) const {
    using std::exp;
    for (int i = 0; i < kDecayPoints; ++i) r[i] = p[0] * exp(-p[1] * (0.1 * i)) + p[2] - y[i];
    return true;
  }
  std::array<double, kDecayPoints> y{};
};

std::string decay_fits(double* checksum) {
  using Function = ceres::TinySolverAutoDiffFunction<ExponentialDecay, kDecayPoints, 3>;
  // (a, b) scaled, c shifted.
  constexpr std::array<std::array<double, 3>, 4> starts = {
      {{0.5, 0.5, -0.3}, {1.5, 1.4, 0.3}, {0.8, 1.2, 0.0}, {1.2, 0.7, -0.1}}};
  for (int k = 0; k < kDecaySets; ++k) {
    const std::array<double, 3> truth = {2.0 + 0.05 * k, 0.8 + 0.03 * k, 0.4 - 0.01 * k};
    ExponentialDecay decay;
    for (int i = 0; i < kDecayPoints; ++i) {
      decay.y[i] = truth[0] * std::exp(-truth[1] * (0.1 * i)) + truth[2];
    }
    const Function f(decay);
    for (const auto& start : starts) {
      ceres::TinySolver<Function> solver;
      solver.options.max_num_iterations = 100;
      solver.options.gradient_tolerance = 1e-14;
      solver.options.parameter_tolerance = 1e-14;
      solver.options.function_tolerance = 1e-16;
      solver.options.cost_threshold = 1e-30;
      Eigen::Vector3d x(start[0] * truth[0], start[1] * truth[1], start[2] + truth[2]);
      solver.Solve(f, &x);
      for (int j = 0; j < 3; ++j) {
        if (!(std::abs(x[j] - truth[j]) <= kAnswerTolerance)) {
          return "the exponential-decay fit " + std::to_string(k) + " (TinySolver) ended at (" +
                 std::to_string(x[0]) + ", " + std::to_string(x[1]) + ", " + std::to_string(x[2]) +
                 "), not (" + std::to_string(truth[0]) + ", " + std::to_string(truth[1]) + ", " +
                 std::to_string(truth[2]) + ")";
        }
      }
      *checksum += x.sum();
    }
  }
  return "";
}

// Part 2: the distance of 32 points on a sphere (centre (0.3 + 0.1 k, -1.2 + 0.05 k, 0.8 - 0.07
// k), radius 1.7 + 0.1 k, k = 0 .. 15, at the fixed directions of a Fibonacci lattice) to a
// sphere (cx, cy, cz, r), minus r, from the unit sphere at the origin: the exact minimiser is
// the sphere the points were made from (zero residual; 32 points on no common plane fix it).
constexpr int kSpherePoints = 32, kSpheres = 16;

struct SphereDistance {
  template <typename T>
  bool operator()(const T* s, T* r) const {
    using std::sqrt;
    const T dx = px - s[0], dy = py - s[1], dz = pz - s[2];
    r[0] = sqrt(dx * dx + dy * dy + dz * dz) - s[3];
    return true;
  }
  double px, py, pz;
};

std::string sphere_fit(int k, double* checksum) {
  const std::array<double, 4> truth = {0.3 + 0.1 * k, -1.2 + 0.05 * k, 0.8 - 0.07 * k,
                                       1.7 + 0.1 * k};
  std::array<double, 4> s = {0.0, 0.0, 0.0, 1.0};
  ceres::Problem problem;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < kSpherePoints; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / kSpherePoints, rho = std::sqrt(1.0 - z * z);
    const SphereDistance d{truth[0] + truth[3] * rho * std::cos(golden * i),
                           truth[1] + truth[3] * rho * std::sin(golden * i),
                           truth[2] + truth[3] * z};
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<SphereDistance, 1, 4>(new SphereDistance(d)), nullptr,
        s.data());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.num_threads = 1;
  options.max_num_iterations = 100;
  options.function_tolerance = 1e-16;
  options.gradient_tolerance = 1e-16;
  options.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  for (int j = 0; j < 4; ++j) {
    if (!(std::abs(s[j] - truth[j]) <= kAnswerTolerance)) {
      return "the sphere fit " + std::to_string(k) + " (ceres::Problem) ended at centre (" +
             std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) +
             ") radius " + std::to_string(s[3]) + ", not (" + std::to_string(truth[0]) + ", " +
             std::to_string(truth[1]) + ", " + std::to_string(truth[2]) + ") radius " +
             std::to_string(truth[3]);
    }
  }
  *checksum += s[0] + s[1] + s[2] + s[3];
  return "";
}

std::string sphere_fits(double* checksum) {
  for (int k = 0; k < kSpheres; ++k) {
    if (std::string why = sphere_fit(k, checksum); !why.empty()) return why;
  }
  return "";
}

// Part 3: A x = A x* for the symmetric positive definite A(i, j) = 1 / (1 + |i - j|) + n δij
// (diagonally dominant: each row's other entries sum to less than 2 (1 + ln n) < n), by LLT;
// and the least-squares solution of B x = B y* for the 160x60 B(i, j) = cos(0.37 i + 0.11 j i /
// 60) + δij (full column rank), by column-pivoting QR. Both are exactly x* and y*.
std::string dense_solves(double* checksum) {
  constexpr int n = 120, rows = 160, cols = 60;
  const Eigen::MatrixXd a = Eigen::MatrixXd::NullaryExpr(n, n, [](Eigen::Index i, Eigen::Index j) {
    return 1.0 / (1.0 + std::abs(static_cast<double>(i - j))) + (i == j ? n : 0.0);
  });
  const Eigen::VectorXd x_true =
      Eigen::VectorXd::NullaryExpr(n, [](Eigen::Index i) { return (i % 7) - 3.0 + 0.25; });
  const Eigen::VectorXd x = a.llt().solve(a * x_true);
  const Eigen::MatrixXd b =
      Eigen::MatrixXd::NullaryExpr(rows, cols, [](Eigen::Index i, Eigen::Index j) {
        const double di = static_cast<double>(i), dj = static_cast<double>(j);
        return std::cos(0.37 * di + 0.11 * dj * di / cols) + (i == j ? 1.0 : 0.0);
      });
  const Eigen::VectorXd y_true =
      Eigen::VectorXd::NullaryExpr(cols, [](Eigen::Index i) { return 1.0 - 0.03 * i; });
  const Eigen::VectorXd y = b.colPivHouseholderQr().solve(b * y_true);
  const double ex = (x - x_true).lpNorm<Eigen::Infinity>();
  const double ey = (y - y_true).lpNorm<Eigen::Infinity>();
  if (!(ex <= kAnswerTolerance) || !(ey <= kAnswerTolerance)) {
    return "the dense solves (Eigen LLT, QR) are off by " + std::to_string(ex) + " and " +
           std::to_string(ey);
  }
  *checksum += x.sum() + y.sum();
  return "";
}

// Part 4: a two-link planar arm (links 1 and 0.7): the closed-form inverse kinematics (the
// elbow's law of cosines, then the shoulder's two atan2) of the end point that joint angles
// (q1, q2) with 0 < q2 < π reach gives (q1, q2) back.
std::string closed_form_kinematics(double* checksum) {
  constexpr double l1 = 1.0, l2 = 0.7;
  constexpr int targets = 4000;
  double sum = 0.0;
  for (int k = 0; k < targets; ++k) {
    const double q1 = -2.0 + 4.0 * k / (targets - 1), q2 = 0.2 + 2.5 * (k % 17) / 16.0;
    const double x = l1 * std::cos(q1) + l2 * std::cos(q1 + q2);
    const double y = l1 * std::sin(q1) + l2 * std::sin(q1 + q2);
    const double c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    const double s2 = std::sqrt(std::max(0.0, 1.0 - c2 * c2));
    const double e2 = std::atan2(s2, c2);
    const double e1 = std::atan2(y, x) - std::atan2(l2 * s2, l1 + l2 * c2);
    // e1 may differ from q1 by a whole turn (atan2's range).
    const double d1 = std::remainder(e1 - q1, 2.0 * std::numbers::pi);
    if (!(std::abs(d1) <= kAnswerTolerance) || !(std::abs(e2 - q2) <= kAnswerTolerance)) {
      return "the closed-form inverse kinematics of target " + std::to_string(k) + " is off by " +
             std::to_string(d1) + " and " + std::to_string(e2 - q2) + " rad";
    }
    sum += e1 + e2;
  }
  *checksum += sum;
  return "";
}

std::optional<std::string> read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::stringstream s;
  s << in.rdbuf();
  if (in.bad()) return std::nullopt;
  return s.str();
}

// The first number of a file (sysfs files hold one); nullopt when there is none.
std::optional<double> read_number(const std::filesystem::path& path) {
  const auto text = read_text(path);
  if (!text) return std::nullopt;
  std::istringstream in(*text);
  double v = 0.0;
  if (!(in >> v) || !std::isfinite(v)) return std::nullopt;
  return v;
}

// The CPU directories under sys/devices/system/cpu (cpu0, cpu1, ...), in numeric order.
std::vector<std::filesystem::path> cpu_directories(const std::filesystem::path& cpu_root) {
  std::vector<std::pair<long, std::filesystem::path>> found;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(cpu_root, ec), end; !ec && it != end;
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.size() <= 3 || name.compare(0, 3, "cpu") != 0 ||
        !std::all_of(name.begin() + 3, name.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      continue;
    }
    found.emplace_back(std::stol(name.substr(3)), it->path());
  }
  std::sort(found.begin(), found.end());
  std::vector<std::filesystem::path> out;
  for (auto& [n, p] : found) out.push_back(std::move(p));
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

YardstickAnswer yardstick_kernel() {
  YardstickAnswer answer;
  for (const auto part : {decay_fits, sphere_fits, dense_solves, closed_form_kinematics}) {
    answer.error = part(&answer.checksum);
    if (!answer.error.empty()) break;
  }
  return answer;
}

nlohmann::json machine_state(const std::string& root) {
  namespace fs = std::filesystem;
  const fs::path base = root.empty() ? fs::path("/") : fs::path(root);
  const fs::path cpu_root = base / "sys/devices/system/cpu";
  nlohmann::json state;

  state["loadavg"] = nullptr;
  if (const auto text = read_text(base / "proc/loadavg")) {
    std::istringstream in(*text);
    double l1 = 0.0, l5 = 0.0, l15 = 0.0;
    if (in >> l1 >> l5 >> l15) state["loadavg"] = {l1, l5, l15};
  }

  const std::vector<fs::path> cpus = cpu_directories(cpu_root);
  state["governor"] = nullptr;
  for (const auto& cpu : cpus) {
    if (auto text = read_text(cpu / "cpufreq/scaling_governor")) {
      text->erase(std::find_if(text->begin(), text->end(), [](char c) { return c == '\n'; }),
                  text->end());
      if (!text->empty()) state["governor"] = *text;
      break;
    }
  }

  // sysfs frequencies are in kHz.
  nlohmann::json frequencies = nlohmann::json::array();
  bool any = false;
  std::optional<double> max_khz;
  for (const auto& cpu : cpus) {
    const auto cur = read_number(cpu / "cpufreq/scaling_cur_freq");
    any = any || cur.has_value();
    frequencies.push_back(cur ? nlohmann::json(*cur / 1000.0) : nlohmann::json(nullptr));
    auto max = read_number(cpu / "cpufreq/cpuinfo_max_freq");
    if (!max) max = read_number(cpu / "cpufreq/scaling_max_freq");
    if (max) max_khz = std::max(max_khz.value_or(*max), *max);
  }
  if (!any) {
    frequencies = nlohmann::json::array();
    if (const auto text = read_text(base / "proc/cpuinfo")) {
      std::istringstream in(*text);
      std::string line;
      while (std::getline(in, line)) {
        if (line.rfind("cpu MHz", 0) != 0) continue;
        const auto colon = line.find(':');
        if (colon == std::string::npos) continue;
        std::istringstream value(line.substr(colon + 1));
        double mhz = 0.0;
        if (value >> mhz && std::isfinite(mhz)) frequencies.push_back(mhz);
      }
    }
  }
  state["frequency_mhz"] = frequencies.empty() ? nlohmann::json(nullptr) : frequencies;
  state["max_frequency_mhz"] =
      max_khz ? nlohmann::json(*max_khz / 1000.0) : nlohmann::json(nullptr);

  state["turbo"] = nullptr;
  if (const auto no_turbo = read_number(cpu_root / "intel_pstate/no_turbo")) {
    state["turbo"] = *no_turbo == 0.0;
  } else if (const auto boost = read_number(cpu_root / "cpufreq/boost")) {
    state["turbo"] = *boost != 0.0;
  }

  // Summed over every CPU and counter (core and package; a package's counter is seen by each
  // of its CPUs): a count to compare between the start and the end of a run, not an absolute.
  std::optional<long long> throttles;
  for (const auto& cpu : cpus) {
    std::error_code ec;
    for (fs::directory_iterator it(cpu / "thermal_throttle", ec), end; !ec && it != end;
         it.increment(ec)) {
      const std::string name = it->path().filename().string();
      const std::string tail = "_throttle_count";
      if (name.size() <= tail.size() || name.compare(name.size() - tail.size(), tail.size(), tail))
        continue;
      if (const auto v = read_number(it->path()); v && *v >= 0.0) {
        throttles = throttles.value_or(0) + static_cast<long long>(*v);
      }
    }
  }
  state["throttle_events"] = throttles ? nlohmann::json(*throttles) : nlohmann::json(nullptr);
  return state;
}

nlohmann::json measure_yardstick(int samples, const std::string& root,
                                 const std::function<YardstickAnswer()>& kernel) {
  using Clock = std::chrono::steady_clock;
  nlohmann::json m;
  m["at"] = utc_now();
  // Every pass's checksum goes here: the compiler cannot drop a pass whose result is stored.
  static volatile double sink = 0.0;
  std::string error;
  std::vector<double> times;
  for (int i = 0; i <= samples && error.empty(); ++i) {  // pass 0: the warm-up
    const auto t0 = Clock::now();
    const YardstickAnswer answer = kernel();
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    sink = sink + answer.checksum;
    if (!answer.error.empty()) {
      error = answer.error;
    } else if (i > 0) {
      times.push_back(s);
    }
  }
  if (error.empty() && !times.empty()) {
    m["kernel_s"] = median(times);
    m["samples_s"] = times;
  } else {
    m["kernel_s"] = nullptr;
    m["samples_s"] = nlohmann::json::array();
    m["error"] = error.empty() ? "no timed samples" : "wrong answer: " + error;
  }
  m.update(machine_state(root));
  return m;
}

nlohmann::json yardstick_json(const nlohmann::json& start, const nlohmann::json& end) {
  const auto kernel_s = [](const nlohmann::json& m) -> std::optional<double> {
    if (!m.is_object() || !m.contains("kernel_s") || !m["kernel_s"].is_number()) {
      return std::nullopt;
    }
    return m["kernel_s"].get<double>();
  };
  nlohmann::json unit = nullptr;
  if (const auto s = kernel_s(start); s && end.is_null()) {
    unit = *s;
  } else if (const auto e = kernel_s(end); s && e) {
    // The less disturbed of the two (yardstick.h): a transient at one end moves no unit.
    unit = std::min(*s, *e);
  }
  return {{"kernel", kYardstickKernel}, {"unit_s", unit}, {"start", start}, {"end", end}};
}

nlohmann::json checked_yardstick(const nlohmann::json& y) {
  if (!y.is_object()) return nullptr;
  const auto number = [](const nlohmann::json& v) {
    return v.is_number() ? v : nlohmann::json(nullptr);
  };
  const auto numbers = [](const nlohmann::json& v, bool nulls) {
    if (!v.is_array()) return nlohmann::json(nullptr);
    nlohmann::json out = nlohmann::json::array();
    for (const auto& x : v) {
      if (x.is_number() || (nulls && x.is_null())) out.push_back(x);
    }
    return out;
  };
  const auto measurement = [&](const nlohmann::json& m) {
    if (!m.is_object()) return nlohmann::json(nullptr);
    nlohmann::json out;
    const auto get = [&](const char* key) { return m.contains(key) ? m[key] : nlohmann::json(); };
    out["at"] = get("at").is_string() ? get("at") : nlohmann::json(nullptr);
    out["kernel_s"] = number(get("kernel_s"));
    out["samples_s"] = numbers(get("samples_s"), false);
    if (out["samples_s"].is_null()) out["samples_s"] = nlohmann::json::array();
    out["loadavg"] = numbers(get("loadavg"), false);
    out["governor"] = get("governor").is_string() ? get("governor") : nlohmann::json(nullptr);
    out["frequency_mhz"] = numbers(get("frequency_mhz"), true);
    out["max_frequency_mhz"] = number(get("max_frequency_mhz"));
    out["turbo"] = get("turbo").is_boolean() ? get("turbo") : nlohmann::json(nullptr);
    out["throttle_events"] =
        get("throttle_events").is_number_integer() ? get("throttle_events") : nlohmann::json();
    if (get("error").is_string()) out["error"] = get("error");
    return out;
  };
  return {{"kernel",
           y.contains("kernel") && y["kernel"].is_string() ? y["kernel"] : nlohmann::json(nullptr)},
          {"unit_s", y.contains("unit_s") ? number(y["unit_s"]) : nlohmann::json(nullptr)},
          {"start", y.contains("start") ? measurement(y["start"]) : nlohmann::json(nullptr)},
          {"end", y.contains("end") ? measurement(y["end"]) : nlohmann::json(nullptr)}};
}

}  // namespace kinbench
