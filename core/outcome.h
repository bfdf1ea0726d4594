// What every solve produces, whoever solved it (an Outcome), and the errors an instance
// raises: the shared vocabulary of problems, backends and the harness (kinbench_core).
#pragma once

#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/solver.h"
#include "core/verdict.h"

namespace kinbench {

// An instance file that cannot be used: malformed, non-finite, wrong counts, degenerate.
// The message names the fault; the CLI prefixes the file name and exits with code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An instance cannot give this formulation (e.g. rigid_correction's `constrained` on collinear
// points, where its anchor frame is undefined): the solve is `skipped` with the message.
class FormulationUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Outcome {
  std::string formulation;  // "closed_form" for direct solvers
  std::string solver;
  SolveResult result;
  // The problem's objective of the answer: Σ of squared residuals in the user's units, the same
  // whoever solved it (core/verdict.h); NaN without an answer.
  double objective = std::numeric_limits<double>::quiet_NaN();
  std::shared_ptr<const Reference> reference;           // the instance's, whatever the status
  nlohmann::json solution;                              // problem-specific fields, or null
  std::vector<std::pair<std::string, double>> metrics;  // objective_gap and the problem's own
  // The floor objective_gap divided by where the reference is below it (core/verdict.h), in the
  // user's units; NaN where the answer was not judged.
  double objective_floor = std::numeric_limits<double>::quiet_NaN();
};

// The formulation column of direct solvers, which solve no AnyProblem.
inline constexpr const char* kClosedForm = "closed_form";

// The shortest text that reads back as the same double ("1e-08", "0.1"; "inf", "nan").
// Messages use it: std::to_string prints 1e-8 as 0.000000.
std::string shortest_text(double v);

// User input quoted in an error line (a JSON or TOML value, a command-line value, a CSV cell):
// at most `max_chars` characters (UTF-8 code points), cut with an ellipsis ("…"), so that a
// 3 MB value never becomes a 3 MB error line (a UTF-8 sequence is never cut).
inline constexpr std::size_t kMaxEchoedChars = 80;
std::string excerpt(std::string_view text, std::size_t max_chars = kMaxEchoedChars);

// What is wrong with a name that becomes a results cell, a row key and a table entry (an
// instance's, a suite's, a solver label): "" when nothing; else "is empty", "holds a control
// character" (a byte below 0x20, or 0x7f: it would break the report's tables and lines) or
// "is longer than 256 bytes".
std::string name_fault(std::string_view name);

// A finite JSON number; throws InputError naming `what` (every JSON reader shares it).
double read_finite(const nlohmann::json& value, const std::string& what);

}  // namespace kinbench
