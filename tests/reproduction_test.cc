// The reproduction table (problems/reproduction.h): every printed figure agrees with
// kinbench's value within half a unit of its last printed digit (or the noted tolerance),
// except the documented misprints and Table 2's unexplained roots, which must disagree.
#include "problems/reproduction.h"

#include <gtest/gtest.h>

#include <map>

namespace kinbench {
namespace {

const std::string kProblems = std::string(KINBENCH_SOURCE_DIR) + "/problems";

TEST(Reproduction, HalfUnitOfTheLastPrintedDigit) {
  EXPECT_DOUBLE_EQ(half_unit_of_last_digit("0.211375"), 5e-7);
  EXPECT_DOUBLE_EQ(half_unit_of_last_digit("-0.015392"), 5e-7);
  EXPECT_DOUBLE_EQ(half_unit_of_last_digit("10.4470925"), 5e-8);
  EXPECT_DOUBLE_EQ(half_unit_of_last_digit("12"), 0.5);
}

TEST(Reproduction, EveryPrintedFigureAgreesExceptTheDocumentedOnes) {
  const auto figures = all_figures(kProblems);
  std::map<std::string, int> agree, disagree, other;
  for (const auto& f : figures) {
    SCOPED_TRACE(f.source + ": " + f.figure + " printed " + f.printed);
    const bool misprint = f.note.rfind("misprint", 0) == 0 || f.note.rfind("OCR", 0) == 0;
    const bool unexplained = f.note.rfind("not a root", 0) == 0;
    const std::string v = f.verdict();
    if (f.printed == "(figure only)") {
      EXPECT_EQ(v, "n/a");
      EXPECT_TRUE(std::isfinite(f.computed));
      ++other[f.problem];
    } else if (misprint || unexplained) {
      EXPECT_EQ(v, "disagree") << "difference " << f.difference;
      EXPECT_FALSE(f.note.empty());
      ++disagree[f.problem];
    } else {
      EXPECT_EQ(v, "agree") << "computed " << f.computed << ", difference " << f.difference
                            << ", tolerance " << f.tolerance;
      ++agree[f.problem];
    }
  }
  // Choo: 2 × Σδ, 36 Appendix II coordinates, the exact optimum; 4 Table 1 OCR misprints.
  EXPECT_EQ(agree["rigid_correction"], 39);
  EXPECT_EQ(disagree["rigid_correction"], 4);
  // Lee & Shim: 6 lengths, p0, c0, the true root, p̄, c̄, D, p̄', c̄', D', L7'', p̄'', c̄'',
  // the converged L7; L6 and Table 2's other seven roots disagree.
  EXPECT_EQ(agree["stewart_fk"], 6 + 6 + 1 + 6 + 1 + 6 + 1 + 1 + 6 + 1);
  EXPECT_EQ(disagree["stewart_fk"], 1 + 7);
  // Kim et al. print figures only: kinbench's values stand alone.
  EXPECT_EQ(other["circle_fit"], 4);
}

}  // namespace
}  // namespace kinbench
