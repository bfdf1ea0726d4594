// stewart_fk: every figure its paper prints, beside kinbench's value (problems/reproduction.h;
// the entry's `figures`).
#include "problems/reproduction.h"

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/stewart_fk/instances.h"
#include "problems/stewart_fk/paper.h"

namespace kinbench {

namespace {

const char* kAxis[] = {"x", "y", "z"};

}  // namespace

std::vector<Figure> stewart_fk_figures(const std::string& dir) {
  using namespace stewart;
  std::vector<Figure> out;
  const std::string p = "stewart_fk";
  const std::string inst = dir + "/stewart_fk/instances/";
  const Data table1 = from_json(read_instance_json(inst + "lee_shim2001_table1.json"));
  const Data printed = from_json(read_instance_json(inst + "lee_shim2001_table1_printed.json"));
  const Eigen::Vector3d p0(1, 2, 10), c0(1, 2, 3);
  // Table 1: the lengths regenerated from the stated pose.
  // As printed (15 significant digits, Table 1's last column).
  const char* table1_lengths[] = {"10.2469507659596", "13.9880901722382", "15.4811713596442",
                                  "17.2568826848884", "15.6268998844940", "17.2568826848884",
                                  "12.4418648119966"};
  const Eigen::Matrix<double, 7, 1> regenerated = leg_lengths(printed, p0, cayley_rotation(c0));
  for (int i = 0; i < 7; ++i) {
    // Printed with 15 significant digits: rounding 5e-14 at these lengths; 1e-12 allows for
    // the paper's own arithmetic.
    std::string note = i == 5 ? "misprint: a copy of L4; the stated pose gives 12.6806939873179 "
                                "(the consistent instance ships with that)"
                              : "";
    // Appended, not chained with +: GCC 12 warns falsely (-Wrestrict) on the chain here.
    std::string figure = "L";
    figure += std::to_string(i + 1);
    figure += " from the stated pose p = [1, 2, 10], c = [1, 2, 3]";
    out.push_back(printed_figure(p, "Lee & Shim 2001, Table 1", figure, table1_lengths[i],
                                 regenerated(i), note, 1e-12));
  }
  // Sec. 4: the solution of Table 1's (consistent) instance.
  const PaperSolution s = paper_solve(table1);
  const char* p0_printed[] = {"0.99999999999936", "2.00000000000002", "10.0"};
  const char* c0_printed[] = {"0.99999999999992", "2.00000000000003", "3.0"};
  for (int k = 0; k < 3; ++k) {
    out.push_back(printed_figure(p, "Lee & Shim 2001, Sec. 4", std::string("p0_") + kAxis[k],
                                 p0_printed[k], s.p(k),
                                 "the paper's own rounding; compared to 1e-9", 1e-9));
  }
  for (int k = 0; k < 3; ++k) {
    out.push_back(printed_figure(p, "Lee & Shim 2001, Sec. 4", std::string("c0_") + kAxis[k],
                                 c0_printed[k], s.c(k),
                                 "the paper's own rounding; compared to 1e-9", 1e-9));
  }
  // Table 2: the eight roots of Eq. 28.
  auto nearest = [&](std::complex<double> z) {
    double best = 1e300;
    std::complex<double> at;
    for (const auto& r : s.roots) {
      if (std::abs(r - z) < best) best = std::abs(r - z), at = r;
    }
    return std::pair<double, std::complex<double>>{best, at};
  };
  {
    const auto [d, r] = nearest(3.0);
    Figure f{
        p,    "Lee & Shim 2001, Table 2",   "the true root c3", "2.99999999999999", r.real(), d,
        1e-9, "the root of the stated pose"};
    out.push_back(f);
  }
  const std::pair<const char*, std::complex<double>> others[] = {
      {"-0.884945990455167", -0.884945990455167},
      {"1.38966565483335", 1.38966565483335},
      {"-2.22097549463538", -2.22097549463538},
      {"-0.144234291873568 + 2.13432456211199i", {-0.144234291873568, 2.13432456211199}},
      {"-0.144234291873568 - 2.13432456211199i", {-0.144234291873568, -2.13432456211199}},
      {"-0.186494697895484 + 1.03361396089361i", {-0.186494697895484, 1.03361396089361}},
      {"-0.186494697895484 - 1.03361396089361i", {-0.186494697895484, -1.03361396089361}},
  };
  for (const auto& [text, z] : others) {
    const auto [d, r] = nearest(z);
    Figure f = unjudged_figure(p, "Lee & Shim 2001, Table 2",
                               "another root of Eq. 28 (distance to kinbench's nearest)", text,
                               std::abs(r));
    f.difference = d;
    f.tolerance = 1e-6;
    f.note =
        "not a root of this instance's polynomial; kinbench's other seven are -3.58779, -1.89962, "
        "-1.40263, -0.22688, 0.86118, 2.33984 +- 0.92454i, unchanged when other legs form the "
        "common rows: unexplained (computed = |nearest root|)";
    out.push_back(f);
  }
  // Sec. 4 with the sensor reading 12.47 (Eq. 37-39), printed with 7 decimals.
  const Data sensor = from_json(read_instance_json(inst + "lee_shim2001_sensor_12.47.json"));
  PaperSolution bar, bar1, bar2;
  const double D = sensor_mismatch(sensor, 12.47, &bar);
  const double D1 = sensor_mismatch(sensor, 12.471, &bar1);
  const double l7 = 12.47 - D * 0.001 / (D1 - D);
  sensor_mismatch(sensor, l7, &bar2);
  auto vec = [&](const char* name, const char* eq, const Eigen::Vector3d& v,
                 std::array<const char*, 3> text) {
    for (int k = 0; k < 3; ++k) {
      out.push_back(printed_figure(p, std::string("Lee & Shim 2001, Sec. 4, ") + eq,
                                   std::string(name) + "_" + kAxis[k], text[k], v(k)));
    }
  };
  vec("p-bar (L7 = 12.47)", "Eq. 37", bar.p, {"0.7739088", "2.1838937", "10.4470925"});
  vec("c-bar (L7 = 12.47)", "Eq. 37", bar.c, {"0.8911307", "1.9387967", "2.6742798"});
  out.push_back(printed_figure(p, "Lee & Shim 2001, Sec. 4, Eq. 37", "D(12.47)", "9.5100684", D));
  vec("p-bar' (L7 = 12.471)", "Eq. 38", bar1.p, {"0.7653878", "2.1900731", "10.4625566"});
  vec("c-bar' (L7 = 12.471)", "Eq. 38", bar1.c, {"0.8877729", "1.9369748", "2.6639949"});
  out.push_back(printed_figure(p, "Lee & Shim 2001, Sec. 4, Eq. 38", "D(12.471)", "9.8473300", D1));
  out.push_back(printed_figure(p, "Lee & Shim 2001, Sec. 4, Eq. 39", "L7'' after one secant step",
                               "12.4418021", l7,
                               "Eq. 36 prints D(L7) - D(L7) in the denominator; Eq. 39 computes "
                               "D(L7') - D(L7)"));
  vec("p-bar''", "Eq. 39", bar2.p, {"1.0004747", "1.9995639", "9.9989645"});
  vec("c-bar''", "Eq. 39", bar2.c, {"1.0002796", "2.0001608", "3.0008186"});
  const CorrectedSolution corrected = paper_corrected(sensor);
  out.push_back(printed_figure(p, "Lee & Shim 2001, Sec. 4 and Table 1",
                               "L7 after iterating Eq. 36", "12.4418648119966",
                               corrected.corrected_sensor_length,
                               "the iteration converges to the true sensor length", 1e-10));
  return out;
}

}  // namespace kinbench
