// rigid_correction: every figure its paper prints, beside kinbench's value
// (problems/reproduction.h; the entry's `figures`).
#include "problems/reproduction.h"

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <complex>
#include <string>
#include <vector>

#include "problems/instance.h"
#include "problems/registry.h"
#include "problems/rigid_correction/instances.h"
#include "problems/rigid_correction/kabsch.h"
#include "problems/rigid_correction/metrics.h"
#include "problems/rigid_correction/paper.h"

namespace kinbench {

namespace {

const char* kAxis[] = {"x", "y", "z"};

}  // namespace

std::vector<Figure> rigid_correction_figures(const std::string& dir) {
  using namespace rigid;
  std::vector<Figure> out;
  const std::string p = "rigid_correction";
  // Appendix II: the program's output, 6 decimals
  // (problems/rigid_correction/tests/rigid_correction_paper_test.cc).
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
    const Data data =
        from_json(read_instance_json(dir + "/rigid_correction/instances/" + c.file + ".json"));
    const PaperOutcome paper = paper_correction(data);
    const Metrics m = compute_metrics(data, paper.correction);
    out.push_back(
        printed_figure(p, "Choo 1983, Table 1 and Appendix II (" + std::string(c.run) + ")",
                       "sum of delta (Eq. 11), paper's method", c.sum_delta, m.sum_delta));
    for (int pose = 0; pose < 2; ++pose) {
      const auto& printed = pose == 0 ? c.a : c.b;
      const Eigen::Matrix3Xd& got = pose == 0 ? paper.correction.pose1 : paper.correction.pose2;
      for (int i = 0; i < 3; ++i) {
        for (int k = 0; k < 3; ++k) {
          out.push_back(
              printed_figure(p, "Choo 1983, Appendix II (" + std::string(c.run) + ")",
                             std::string("corrected ") + (pose == 0 ? "A" : "B") + ": " + names[i] +
                                 "'" + kAxis[k],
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
        from_json(read_instance_json(dir + "/rigid_correction/instances/" + mp.file + ".json"));
    const PaperOutcome paper = paper_correction(data);
    const Eigen::Matrix3Xd& got = mp.pose == 0 ? paper.correction.pose1 : paper.correction.pose2;
    out.push_back(printed_figure(p, "Choo 1983, Table 1 (" + std::string(mp.file) + ")",
                                 std::string("corrected ") + (mp.pose == 0 ? "A" : "B") + ": " +
                                     names[mp.point] + "'" + kAxis[mp.axis],
                                 mp.printed, got(mp.axis, mp.point),
                                 std::string("OCR damage in Table 1: Appendix II prints ") +
                                     mp.appendix + ", which kinbench reproduces"));
  }
  const Data case2 =
      from_json(read_instance_json(dir + "/rigid_correction/instances/choo1983_case2.json"));
  out.push_back(printed_figure(p, "Choo 1983, Sec. V (second run)",
                               "sum of delta without the approximation (the exact optimum, kabsch)",
                               "0.115532",
                               compute_metrics(case2, kabsch_correction(case2)).sum_delta));
  return out;
}

}  // namespace kinbench
