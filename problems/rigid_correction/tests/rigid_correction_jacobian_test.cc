// Jet derivatives of both rigid_correction formulations against central differences, at
// random points away from the data and at rotations where the rotation vector is special.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "problems/registry.h"
#include "problems/rigid_correction/instances.h"
#include "tests/testing/derivative_check.h"

namespace kinbench {
namespace {

std::unique_ptr<Instance> instance(int n, std::uint64_t seed) {
  return find_problem("rigid_correction")
      ->from_json(rigid::to_json(rigid::generate({.num_points = n, .noise = 0.02, .seed = seed})));
}

TEST(RigidCorrectionJacobian, BothFormulationsMatchCentralDifferences) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> normal(0.0, 0.3);
  for (int n : {3, 5, 9}) {
    const auto inst = instance(n, 100 + n);
    for (const char* name : {"constrained", "reduced"}) {
      const auto p = inst->formulation(name);
      std::vector<double> x = p->initial_guess();
      for (double& v : x) v += normal(rng);
      std::vector<double> lambda(p->num_equalities());
      for (double& v : lambda) v = normal(rng);
      EXPECT_TRUE(testing::derivatives_match(*p, x, lambda, 0.8)) << name << " n=" << n;
      EXPECT_TRUE(testing::ceres_cost_matches(*p, x)) << name << " n=" << n;
    }
  }
}

// The reduced formulation at zero rotation (the Taylor branch) and near a half turn.
TEST(RigidCorrectionJacobian, ReducedAtZeroAndHalfTurnRotation) {
  const auto p = instance(4, 7)->formulation("reduced");
  const double s = std::sqrt(4.0);  // ReducedFormulation::motion_scale(): x[0..2] = s w
  for (double angle : {0.0, 1e-3, 3.1}) {
    std::vector<double> x = p->initial_guess();
    x[0] = s * angle * 0.48, x[1] = -s * angle * 0.6, x[2] = s * angle * 0.64;  // unit axis
    EXPECT_TRUE(testing::derivatives_match(*p, x, {})) << "angle " << angle;
  }
}

}  // namespace
}  // namespace kinbench
