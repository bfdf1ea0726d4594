#include "core/problem.h"

#include <cmath>

namespace kinbench {

double AnyProblem::cost(const double* x) const {
  std::vector<double> r(num_residuals());
  if (!evaluate(x, r.data(), nullptr)) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0.0;
  for (double v : r) sum += v * v;
  return 0.5 * sum;
}

}  // namespace kinbench
