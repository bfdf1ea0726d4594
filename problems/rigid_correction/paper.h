// Choo (1983), "On the Data Correction Method for the Analysis of Rigid Body Displacement":
// the approximate closed form for three points (Sec. III–IV, Steps 1–6, Eq. 4–10).
//
// Step 1  put each measured triangle in its own plane frame: origin A, x along AB, y towards C.
// Step 2  θ, ΔX, ΔY of the planar displacement [D] that moves triangle 2 onto triangle 1, from
//         the normal equations (Eq. 9) of Eq. 7 with [D] linearised (Eq. 6):
//           θ  = (CT + (SY2·SX1 − SX2·SY1)/3) / (SL − (SY2² + SX2²)/3)
//           ΔX = (SX1 − SX2 + SY2·θ)/3,   ΔY = (SY1 − SY2 − SX2·θ)/3
//           CT = Σ (y1·x2 − x1·y2),  SL = Σ (x2² + y2²)   (sums over the three points)
// Step 3  move triangle 2 with the linearised [D] (Eq. 6).
// Step 4  the corrected planar points are the midpoints of triangle 1 and the moved triangle 2.
// Step 5  carry the midpoints back to pose 2 with the exact inverse of Eq. 5 (cos θ, sin θ).
// Step 6  both corrected triangles back to 3-D through their plane frames.
//
// Readings of the printed text (each checked against Table 1 and Appendix II, which the
// appendix's Fortran printed; problems/rigid_correction/tests/rigid_correction_paper_test.cc):
// * Eq. 10 prints SL with the pose-1 coordinates (PB1, PC1). The Fortran (CORRECT, DO 20)
//   sums pose 2 (BM), which is also what Eq. 8 gives when Eq. 7 is differentiated; with pose 1
//   Σδ would be 0.2114238 and 0.1155529 instead of the printed 0.211375 and 0.115525.
// * Step 3 is linearised and step 5 exact, as in the Fortran (XD/YD use THETA; A11 = COS,
//   A12 = SIN). The other three combinations miss the printed coordinates by 2.6e-5 or more;
//   this one reproduces all 36 within 5e-7, the printing's rounding.
// * OCR damage in the listing read as its only consistent meaning: `*2` is `**2`, `+` between
//   factors is `*`; the perpendicular foot is A4 = A(1,·) + AM(3,1)·UAX (printed A(3,·)), the
//   corrected point is AC(I,·) = A(1,·) + AR(I,1)·UAX + AR(I,2)·UAY (printed A(I,·)), and
//   DELTA accumulates DELTA + √DELA + √DELB (printed DELA + √DELA).
// * Table 1 and Appendix II print the same results with different OCR errors; where they
//   differ (e.g. case 1 A'z 3.037012 / 3.037072, case 2 B'x 3.948492 / 3.948472), the computed
//   value agrees with Appendix II.
#pragma once

#include <string>

#include "problems/rigid_correction/kabsch.h"

namespace kinbench::rigid {

struct PaperOutcome {
  bool ok = false;
  std::string reason;  // why the method does not apply, when !ok
  Correction correction;
  double theta = 0.0, dx = 0.0, dy = 0.0;  // the planar displacement of Step 2
};

// The readings of the printed text that the paper leaves open. The default is the one that
// reproduces the printed figures; the others exist so that the tests can show they do not.
struct PaperReading {
  bool sl_over_pose1 = false;  // Eq. 10 as printed (pose 1) instead of the Fortran's pose 2
  bool exact_step3 = false;    // move triangle 2 with Eq. 5 (cos, sin) instead of Eq. 6
  bool linear_step5 = false;   // carry back with the inverse of Eq. 6 instead of Eq. 5
};

// Applies to exactly three non-collinear points.
PaperOutcome paper_correction(const Data& data, const PaperReading& reading = {});

}  // namespace kinbench::rigid
