#include "problems/reproduction.h"

#include <Eigen/Core>
#include <complex>
#include <fstream>

#include "problems/circle_fit/instances.h"
#include "problems/circle_fit/paper.h"
#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/rigid_correction/instances.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/metrics.h"
#include "problems/rigid_correction/paper.h"
#include "problems/stewart_fk/instances.h"
#include "problems/stewart_fk/paper.h"

namespace kinbench {
namespace {

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open the file");
  return nlohmann::json::parse(in);
}

Figure plain(const std::string& problem, const std::string& source, const std::string& figure,
             const std::string& printed, double computed) {
  Figure f;
  f.problem = problem;
  f.source = source;
  f.figure = figure;
  f.printed = printed;
  f.computed = computed;
  return f;
}

Figure number(const std::string& problem, const std::string& source, const std::string& figure,
              const std::string& printed, double computed, const std::string& note = "",
              double tolerance = std::nan("")) {
  Figure f = plain(problem, source, figure, printed, computed);
  f.difference = std::abs(computed - std::stod(printed));
  f.tolerance = std::isnan(tolerance) ? half_unit_of_last_digit(printed) : tolerance;
  f.note = note;
  return f;
}

const char* kAxis[] = {"x", "y", "z"};

}  // namespace

double half_unit_of_last_digit(const std::string& printed) {
  const auto dot = printed.find('.');
  if (dot == std::string::npos) return 0.5;
  size_t end = printed.find_first_not_of("0123456789", dot + 1);
  if (end == std::string::npos) end = printed.size();
  return 0.5 * std::pow(10.0, -static_cast<double>(end - dot - 1));
}

std::vector<Figure> rigid_correction_figures(const std::string& dir) {
  using namespace rigid;
  std::vector<Figure> out;
  const std::string p = "rigid_correction";
  // Appendix II: the program's output, 6 decimals (tests/rigid_correction_paper_test.cc).
  struct Case {
    const char* file;
    const char* run;
    double sum_delta_printed;
    const char* sum_delta;
    std::array<std::array<const char*, 3>, 3> a, b;  // triangles A (pose 1) and B (pose 2)
  };
  const Case cases[] = {
      {"choo1983_case1",
       "first run",
       0.211375,
       "0.211375",
       {{{"0.996223", "0", "3.037072"},
         {"-1.026849", "0", "-0.015392"},
         {"3.030626", "0", "-0.021680"}}},
       {{{"-1.609437", "5.968923", "0"},
         {"-1.983376", "2.326049", "0"},
         {"1.612855", "4.204950", "0"}}}},
      {"choo1983_case2",
       "second run",
       0.115525,
       "0.115525",
       {{{"-4.024693", "0.039831", "0.036083"},
         {"3.948472", "0.018169", "0.047970"},
         {"-0.014779", "3.043000", "0.006948"}}},
       {{{"-3.983355", "-0.044106", "-0.027947"},
         {"3.989519", "0.028155", "-0.024976"},
         {"-0.009160", "3.005952", "0.018923"}}}},
  };
  const char* names = "ABC";
  for (const auto& c : cases) {
    const Data data = from_json(read_json(dir + "/rigid_correction/instances/" + c.file + ".json"));
    const PaperOutcome paper = paper_correction(data);
    const Metrics m = compute_metrics(data, paper.correction);
    out.push_back(number(p, "Choo 1983, Table 1 and Appendix II (" + std::string(c.run) + ")",
                         "sum of delta (Eq. 11), paper's method", c.sum_delta, m.sum_delta));
    for (int pose = 0; pose < 2; ++pose) {
      const auto& printed = pose == 0 ? c.a : c.b;
      const Eigen::Matrix3Xd& got = pose == 0 ? paper.correction.pose1 : paper.correction.pose2;
      for (int i = 0; i < 3; ++i) {
        for (int k = 0; k < 3; ++k) {
          out.push_back(number(p, "Choo 1983, Appendix II (" + std::string(c.run) + ")",
                               std::string("corrected ") + (pose == 0 ? "A" : "B") + ": " +
                                   names[i] + "'" + kAxis[k],
                               printed[i][k], got(k, i),
                               "Eq. 10 with SL over pose 2 and step 3 linearised, step 5 exact "
                               "(the Fortran's reading; problems/rigid_correction/paper.h)",
                               5e-7));  // the program's F format: 6 decimals
        }
      }
    }
  }
  // Table 1 prints the same results transposed; OCR damaged some digits. The computed
  // values agree with Appendix II instead.
  struct Misprint {
    const char* file;
    int pose, point, axis;
    const char* printed;
    const char* appendix;
  };
  const Misprint misprints[] = {
      {"choo1983_case1", 0, 0, 2, "3.037012", "3.037072"},
      {"choo1983_case1", 0, 1, 2, "-0.015892", "-0.015392"},
      {"choo1983_case2", 0, 0, 1, "0.03981", "0.039831"},
      {"choo1983_case2", 0, 1, 0, "3.948492", "3.948472"},
  };
  for (const auto& mp : misprints) {
    const Data data =
        from_json(read_json(dir + "/rigid_correction/instances/" + mp.file + ".json"));
    const PaperOutcome paper = paper_correction(data);
    const Eigen::Matrix3Xd& got = mp.pose == 0 ? paper.correction.pose1 : paper.correction.pose2;
    out.push_back(number(p, "Choo 1983, Table 1 (" + std::string(mp.file) + ")",
                         std::string("corrected ") + (mp.pose == 0 ? "A" : "B") + ": " +
                             names[mp.point] + "'" + kAxis[mp.axis],
                         mp.printed, got(mp.axis, mp.point),
                         std::string("OCR damage in Table 1: Appendix II prints ") + mp.appendix +
                             ", which kinbench reproduces"));
  }
  const Data case2 = from_json(read_json(dir + "/rigid_correction/instances/choo1983_case2.json"));
  out.push_back(number(p, "Choo 1983, Sec. V (second run)",
                       "sum of delta without the approximation (the exact optimum, kabsch)",
                       "0.115532", compute_metrics(case2, kabsch_correction(case2)).sum_delta));
  return out;
}

std::vector<Figure> circle_fit_figures(const std::string& dir) {
  using namespace circle;
  std::vector<Figure> out;
  const std::string p = "circle_fit";
  const ProblemEntry& entry = *find_problem(p);
  const auto one = read_json(dir + "/circle_fit/instances/kim_output1.json");
  const Data d1 = from_json(one);
  const SphereFit s1 = paper_sphere(d1);
  double worst = 0.0;
  for (int i = 0; i < 4; ++i) {
    worst = std::max(worst, std::abs((d1.points.col(i) - s1.center).norm() - s1.radius));
  }
  Figure f = plain(p, "Kim et al., Sec. 4.1, Fig. 3 (Output I)",
                   "sphere of Eq. 9 through the four points: largest |distance - R| / R",
                   "(figure only)", worst / s1.radius);
  f.note = "four points lie on exactly one sphere; the paper plots it";
  out.push_back(f);
  const auto inst1 = entry.from_json(one);
  for (const char* solver : {"paper", "direct"}) {
    const Outcome o = inst1->solve(solver, "", {});
    double rms = std::nan("");
    for (const auto& [k, v] : o.metrics) {
      if (k == "rms_distance") rms = v;
    }
    Figure g = plain(p, "Kim et al., Sec. 4.1, Fig. 3 (Output I)",
                     std::string("RMS distance of the points between to the circle: ") + solver,
                     "(figure only)", rms);
    g.note = std::string(solver) == "paper"
                 ? "Algorithm II takes the great circle through start and end, far from the "
                   "points between"
                 : "the circle through start and end that fits the points between";
    out.push_back(g);
  }
  const Data d2 = from_json(read_json(dir + "/circle_fit/instances/kim_output2.json"));
  Figure h = plain(p, "Kim et al., Sec. 4.2, Fig. 4 (Output II)",
                   "condition number of the sphere system of Eq. 9", "(figure only)",
                   paper_sphere(d2).condition);
  h.note = "the points satisfy x + y = 9 (coplanar): infinitely many spheres; `paper` fails";
  out.push_back(h);
  return out;
}

std::vector<Figure> stewart_fk_figures(const std::string& dir) {
  using namespace stewart;
  std::vector<Figure> out;
  const std::string p = "stewart_fk";
  const std::string inst = dir + "/stewart_fk/instances/";
  const Data table1 = from_json(read_json(inst + "lee_shim2001_table1.json"));
  const Data printed = from_json(read_json(inst + "lee_shim2001_table1_printed.json"));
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
    out.push_back(
        number(p, "Lee & Shim 2001, Table 1",
               "L" + std::to_string(i + 1) + " from the stated pose p = [1, 2, 10], c = [1, 2, 3]",
               table1_lengths[i], regenerated(i), note, 1e-12));
  }
  // Sec. 4: the solution of Table 1's (consistent) instance.
  const PaperSolution s = paper_solve(table1);
  const char* p0_printed[] = {"0.99999999999936", "2.00000000000002", "10.0"};
  const char* c0_printed[] = {"0.99999999999992", "2.00000000000003", "3.0"};
  for (int k = 0; k < 3; ++k) {
    out.push_back(number(p, "Lee & Shim 2001, Sec. 4", std::string("p0_") + kAxis[k], p0_printed[k],
                         s.p(k), "the paper's own rounding; compared to 1e-9", 1e-9));
  }
  for (int k = 0; k < 3; ++k) {
    out.push_back(number(p, "Lee & Shim 2001, Sec. 4", std::string("c0_") + kAxis[k], c0_printed[k],
                         s.c(k), "the paper's own rounding; compared to 1e-9", 1e-9));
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
    Figure f = plain(p, "Lee & Shim 2001, Table 2",
                     "another root of Eq. 28 (distance to kinbench's nearest)", text, std::abs(r));
    f.difference = d;
    f.tolerance = 1e-6;
    f.note =
        "not a root of this instance's polynomial; kinbench's other seven are -3.58779, -1.89962, "
        "-1.40263, -0.22688, 0.86118, 2.33984 +- 0.92454i, unchanged when other legs form the "
        "common rows: unexplained (computed = |nearest root|)";
    out.push_back(f);
  }
  // Sec. 4 with the sensor reading 12.47 (Eq. 37-39), printed with 7 decimals.
  const Data sensor = from_json(read_json(inst + "lee_shim2001_sensor_12.47.json"));
  PaperSolution bar, bar1, bar2;
  const double D = sensor_mismatch(sensor, 12.47, &bar);
  const double D1 = sensor_mismatch(sensor, 12.471, &bar1);
  const double l7 = 12.47 - D * 0.001 / (D1 - D);
  sensor_mismatch(sensor, l7, &bar2);
  auto vec = [&](const char* name, const char* eq, const Eigen::Vector3d& v,
                 std::array<const char*, 3> text) {
    for (int k = 0; k < 3; ++k) {
      out.push_back(number(p, std::string("Lee & Shim 2001, Sec. 4, ") + eq,
                           std::string(name) + "_" + kAxis[k], text[k], v(k)));
    }
  };
  vec("p-bar (L7 = 12.47)", "Eq. 37", bar.p, {"0.7739088", "2.1838937", "10.4470925"});
  vec("c-bar (L7 = 12.47)", "Eq. 37", bar.c, {"0.8911307", "1.9387967", "2.6742798"});
  out.push_back(number(p, "Lee & Shim 2001, Sec. 4, Eq. 37", "D(12.47)", "9.5100684", D));
  vec("p-bar' (L7 = 12.471)", "Eq. 38", bar1.p, {"0.7653878", "2.1900731", "10.4625566"});
  vec("c-bar' (L7 = 12.471)", "Eq. 38", bar1.c, {"0.8877729", "1.9369748", "2.6639949"});
  out.push_back(number(p, "Lee & Shim 2001, Sec. 4, Eq. 38", "D(12.471)", "9.8473300", D1));
  out.push_back(number(p, "Lee & Shim 2001, Sec. 4, Eq. 39", "L7'' after one secant step",
                       "12.4418021", l7,
                       "Eq. 36 prints D(L7) - D(L7) in the denominator; Eq. 39 computes "
                       "D(L7') - D(L7)"));
  vec("p-bar''", "Eq. 39", bar2.p, {"1.0004747", "1.9995639", "9.9989645"});
  vec("c-bar''", "Eq. 39", bar2.c, {"1.0002796", "2.0001608", "3.0008186"});
  const CorrectedSolution corrected = paper_corrected(sensor);
  out.push_back(number(p, "Lee & Shim 2001, Sec. 4 and Table 1", "L7 after iterating Eq. 36",
                       "12.4418648119966", corrected.corrected_sensor_length,
                       "the iteration converges to the true sensor length", 1e-10));
  return out;
}

std::vector<Figure> all_figures(const std::string& problems_dir) {
  std::vector<Figure> out = rigid_correction_figures(problems_dir);
  for (auto f : {circle_fit_figures, stewart_fk_figures}) {
    for (auto& x : f(problems_dir)) out.push_back(std::move(x));
  }
  return out;
}

}  // namespace kinbench
