// circle_fit: every figure its paper prints, beside kinbench's value (problems/reproduction.h;
// the entry's `figures`).
#include "problems/reproduction.h"

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include "problems/circle_fit/instances.h"
#include "problems/circle_fit/paper.h"
#include "problems/instance.h"
#include "problems/registry.h"

namespace kinbench {

std::vector<Figure> circle_fit_figures(const std::string& dir) {
  using namespace circle;
  std::vector<Figure> out;
  const std::string p = "circle_fit";
  const ProblemEntry& entry = *find_problem(p);
  const auto one = read_instance_json(dir + "/circle_fit/instances/kim_output1.json");
  const Data d1 = from_json(one);
  const SphereFit s1 = paper_sphere(d1);
  double worst = 0.0;
  for (int i = 0; i < 4; ++i) {
    worst = std::max(worst, std::abs((d1.points.col(i) - s1.center).norm() - s1.radius));
  }
  Figure f = unjudged_figure(p, "Kim et al., Sec. 4.1, Fig. 3 (Output I)",
                             "sphere of Eq. 9 through the four points: largest |distance - R| / R",
                             "(figure only)", worst / s1.radius);
  f.note = "four points lie on exactly one sphere; the paper plots it";
  out.push_back(f);
  const auto inst1 = entry.from_json(one);
  for (const char* solver : {"paper", "direct"}) {
    const Outcome o = inst1->solve_direct(solver, {}).value();  // direct solvers only
    double rms = std::nan("");
    for (const auto& [k, v] : o.metrics) {
      if (k == "rms_distance") rms = v;
    }
    Figure g =
        unjudged_figure(p, "Kim et al., Sec. 4.1, Fig. 3 (Output I)",
                        std::string("RMS distance of the points between to the circle: ") + solver,
                        "(figure only)", rms);
    g.note = std::string(solver) == "paper"
                 ? "Algorithm II takes the great circle through start and end, far from the "
                   "points between"
                 : "the circle through start and end that fits the points between";
    out.push_back(g);
  }
  const Data d2 = from_json(read_instance_json(dir + "/circle_fit/instances/kim_output2.json"));
  Figure h = unjudged_figure(p, "Kim et al., Sec. 4.2, Fig. 4 (Output II)",
                             "condition number of the sphere system of Eq. 9", "(figure only)",
                             paper_sphere(d2).condition);
  h.note = "the points satisfy x + y = 9 (coplanar): infinitely many spheres; `paper` fails";
  out.push_back(h);
  return out;
}

}  // namespace kinbench
