// stewart_fk's own micro benchmarks (part of kinbench_micro; problems/stewart_fk/CMakeLists.txt).
#include <benchmark/benchmark.h>
#include <ceres/ceres.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit_nlinear.h>

#include <Eigen/Dense>
#include <array>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "bench/micro/ipopt_reference.h"
#include "core/model_problem.h"
#include "problems/registry.h"
#include "problems/stewart_fk/instances.h"
#include "problems/stewart_fk/model.h"
#include "problems/stewart_fk/paper.h"
#include "solvers/ceres_settings.h"
#include "solvers/registry.h"

#ifndef KINBENCH_SOURCE_DIR
#define KINBENCH_SOURCE_DIR "."
#endif

namespace kb = kinbench;

namespace {

// The paper's method alone on the paper's instance: the elimination, the roots, the
// back-substitution and the selection, without the instance layer's JSON and metrics
// (issue #4's speed goal is about this number).
void register_core() {
  const std::filesystem::path dir =
      std::filesystem::path(KINBENCH_SOURCE_DIR) / "problems/stewart_fk/instances";
  for (const std::string name : {"lee_shim2001_table1", "lee_shim2001_sensor_12.47"}) {
    std::ifstream in(dir / (name + ".json"));
    const auto data = kb::stewart::from_json(nlohmann::json::parse(in));
    benchmark::RegisterBenchmark(("stewart_fk/" + name + "/core/paper_solve").c_str(),
                                 [data](benchmark::State& state) {
                                   for (auto _ : state) {
                                     auto s = kb::stewart::paper_solve(data);
                                     benchmark::DoNotOptimize(s.p);
                                   }
                                 });
    benchmark::RegisterBenchmark(("stewart_fk/" + name + "/core/paper_corrected").c_str(),
                                 [data](benchmark::State& state) {
                                   for (auto _ : state) {
                                     auto s = kb::stewart::paper_corrected(data);
                                     benchmark::DoNotOptimize(s.corrected_sensor_length);
                                   }
                                 });
  }
}

// Anchors (issue 15): the `ceres` backend on the rotvec formulation of Table 1 from home, and
// the same solve wired by hand in the same binary on the same model: the fixed-size
// AutoDiffCostFunction<F, 7, 6> (what Ceres's authors recommend for known sizes) and, for
// comparison, the DynamicAutoDiffCostFunction at stride 8, each with the backend's options.
// kinbench/reference is the wrapper's cost; the backend alone is timed (no verdict).
using Model = kb::stewart::RotvecFormulation;

struct StaticFunctor {
  const Model* model;
  template <class T>
  bool operator()(const T* x, T* r) const {
    return model->residuals(x, r);
  }
};
struct DynamicFunctor {
  const Model* model;
  template <class T>
  bool operator()(T const* const* x, T* r) const {
    return model->residuals(x[0], r);
  }
};

template <bool kStatic>
void hand_wired(benchmark::State& state, std::shared_ptr<const kb::AnyProblem> problem) {
  const Model& model = dynamic_cast<const kb::ModelProblem<Model>&>(*problem).model();
  const ceres::Solver::Options options = kb::ceres_backend_options(kb::SolveOptions{}, false);
  int iterations = 0;
  for (auto _ : state) {
    std::array<double, 6> x = model.x0;
    ceres::Problem p;
    ceres::CostFunction* cost = nullptr;
    if constexpr (kStatic) {
      cost = new ceres::AutoDiffCostFunction<StaticFunctor, 7, 6>(new StaticFunctor{&model});
    } else {
      auto* dynamic =
          new ceres::DynamicAutoDiffCostFunction<DynamicFunctor, 8>(new DynamicFunctor{&model});
      dynamic->AddParameterBlock(6);
      dynamic->SetNumResiduals(7);
      cost = dynamic;
    }
    p.AddResidualBlock(cost, nullptr, x.data());
    ceres::Solver::Summary summary;
    ceres::Solve(options, &p, &summary);
    iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
    benchmark::DoNotOptimize(x);
  }
  state.counters["iterations"] = iterations;
}

// The `gsl` anchor's reference: GSL's own driver (gsl_multifit_nlinear_driver, what its manual
// shows) on the same model, r in doubles and J from Jet<double, 6>, with the backend's method
// (trust region, Levenberg–Marquardt, Moré scaling, QR) and tolerances (xtol = gtol = 1e-12).
int gsl_f(const gsl_vector* x, void* data, gsl_vector* f) {
  const Model& model = *static_cast<const Model*>(data);
  model.residuals(gsl_vector_const_ptr(x, 0), gsl_vector_ptr(f, 0));
  return GSL_SUCCESS;
}

int gsl_df(const gsl_vector* x, void* data, gsl_matrix* jac) {
  const Model& model = *static_cast<const Model*>(data);
  using Jet = ceres::Jet<double, 6>;
  std::array<Jet, 6> xj;
  std::array<Jet, 7> rj;
  for (int k = 0; k < 6; ++k) xj[k] = Jet(gsl_vector_get(x, k), k);
  model.residuals(xj.data(), rj.data());
  for (int i = 0; i < 7; ++i) {
    for (int k = 0; k < 6; ++k) gsl_matrix_set(jac, i, k, rj[i].v[k]);
  }
  return GSL_SUCCESS;
}

void gsl_hand_wired(benchmark::State& state, std::shared_ptr<const kb::AnyProblem> problem) {
  const Model& model = dynamic_cast<const kb::ModelProblem<Model>&>(*problem).model();
  gsl_error_handler_t* previous = gsl_set_error_handler_off();
  size_t iterations = 0;
  int info = 0;
  for (auto _ : state) {
    gsl_multifit_nlinear_fdf fdf{};
    fdf.f = gsl_f;
    fdf.df = gsl_df;
    fdf.n = 7;
    fdf.p = 6;
    fdf.params = const_cast<Model*>(&model);
    const gsl_multifit_nlinear_parameters params = gsl_multifit_nlinear_default_parameters();
    gsl_multifit_nlinear_workspace* w =
        gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &params, 7, 6);
    gsl_vector_const_view x0 = gsl_vector_const_view_array(model.x0.data(), 6);
    gsl_multifit_nlinear_init(&x0.vector, &fdf, w);
    const int status =
        gsl_multifit_nlinear_driver(1000, 1e-12, 1e-12, 0.0, nullptr, nullptr, &info, w);
    iterations = gsl_multifit_nlinear_niter(w);
    benchmark::DoNotOptimize(gsl_multifit_nlinear_position(w)->data[0]);
    gsl_multifit_nlinear_free(w);
    if (status != GSL_SUCCESS && status != GSL_ENOPROG) state.SkipWithError(gsl_strerror(status));
  }
  gsl_set_error_handler(previous);
  state.counters["iterations"] = static_cast<double>(iterations);
}

void register_anchors() {
  const std::filesystem::path file = std::filesystem::path(KINBENCH_SOURCE_DIR) /
                                     "problems/stewart_fk/instances/lee_shim2001_table1.json";
  std::ifstream in(file);
  const kb::ProblemEntry& entry = *kb::find_problem("stewart_fk");
  const std::shared_ptr<const kb::Instance> instance = entry.from_json(nlohmann::json::parse(in));
  const std::shared_ptr<const kb::AnyProblem> problem = instance->formulation("rotvec");
  kb::micro::register_backend_anchor("ceres_stewart", "ceres", problem);
  benchmark::RegisterBenchmark("anchor/ceres_stewart/reference", hand_wired<true>, problem);
  benchmark::RegisterBenchmark("anchor/ceres_stewart/reference_dynamic", hand_wired<false>,
                               problem);
  kb::micro::register_ipopt_anchor("ipopt_stewart", problem);
  kb::micro::register_backend_anchor("gsl_stewart", "gsl", problem);
  benchmark::RegisterBenchmark("anchor/gsl_stewart/reference", gsl_hand_wired, problem);

  // newton from 0.1 % of the mean length and 0.1° away (truth-perturbed:0.02). kinbench: the
  // direct method through the instance, timed as its row is (the method's own solve_time_s,
  // manual time; the verdict after it is not in a row's time either); reference: the same
  // Newton-Raphson written out on the same six-leg model (fixed-size Jets, PartialPivLU).
  const std::vector<double> near = instance->initial_guess("rotvec", "truth-perturbed:0.02");
  benchmark::RegisterBenchmark("anchor/newton_stewart/kinbench", [instance,
                                                                  near](benchmark::State& s) {
    kb::SolveOptions options;
    options.initial_guess = near;
    int iterations = 0;
    for (auto _ : s) {
      const auto o = instance->solve_direct("newton", options);
      s.SetIterationTime(o->result.solve_time_s);
      iterations = o->result.iterations;
      if (o->result.status != kb::Status::kOk) {
        s.SkipWithError(o->result.reason.c_str());
      }
    }
    s.counters["iterations"] = iterations;
    // The report's goal for kinbench / reference (its "Framework overhead" table; 1.10 for an
    // anchor without one): 1.5, this anchor's since the table was first written, for a solve
    // of a few µs.
    s.counters["goal"] = 1.5;
  })->UseManualTime();
  const Model& seven = dynamic_cast<const kb::ModelProblem<Model>&>(*problem).model();
  const kb::stewart::SixLegRotvecFormulation six{seven.legs, seven.x0};
  benchmark::RegisterBenchmark("anchor/newton_stewart/reference", [six, near](benchmark::State& s) {
    using Jet = ceres::Jet<double, 6>;
    int iterations = 0;
    for (auto _ : s) {
      Eigen::Matrix<double, 6, 1> x = Eigen::Map<const Eigen::Matrix<double, 6, 1>>(near.data());
      std::array<Jet, 6> xj, rj;
      Eigen::Matrix<double, 6, 1> r;
      Eigen::Matrix<double, 6, 6> J;
      for (iterations = 1; iterations <= 100; ++iterations) {
        for (int k = 0; k < 6; ++k) xj[k] = Jet(x(k), k);
        six.residuals(xj.data(), rj.data());
        for (int i = 0; i < 6; ++i) {
          r(i) = rj[i].a;
          J.row(i) = rj[i].v.transpose();
        }
        const Eigen::Matrix<double, 6, 1> step = J.partialPivLu().solve(-r);
        x += step;
        if (step.norm() <= 1e-12 * (1.0 + x.norm())) break;
      }
      benchmark::DoNotOptimize(x);
    }
    s.counters["iterations"] = iterations;
  });
}

[[maybe_unused]] const bool registered = (register_core(), register_anchors(), true);

}  // namespace
