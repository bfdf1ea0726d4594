// The reproduction table (problems/reproduction.h): every printed figure agrees with
// kinbench's value within half a unit of its last printed digit (or the noted tolerance),
// except the documented misprints and unexplained values, which must disagree. How many of
// each a problem has is its own test's (problems/<id>/tests/).
#include "problems/reproduction.h"

#include <gtest/gtest.h>

#include <cmath>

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
  EXPECT_FALSE(figures.empty());
  for (const auto& f : figures) {
    SCOPED_TRACE(f.source + ": " + f.figure + " printed " + f.printed);
    const bool misprint = f.note.rfind("misprint", 0) == 0 || f.note.rfind("OCR", 0) == 0;
    const bool unexplained = f.note.rfind("not a root", 0) == 0;
    const std::string v = f.verdict();
    if (f.printed == "(figure only)") {
      EXPECT_EQ(v, "n/a");
      EXPECT_TRUE(std::isfinite(f.computed));
    } else if (misprint || unexplained) {
      EXPECT_EQ(v, "disagree") << "difference " << f.difference;
      EXPECT_FALSE(f.note.empty());
    } else {
      EXPECT_EQ(v, "agree") << "computed " << f.computed << ", difference " << f.difference
                            << ", tolerance " << f.tolerance;
    }
  }
}

}  // namespace
}  // namespace kinbench
