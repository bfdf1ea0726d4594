// Every figure the papers print, beside kinbench's value: the reproduction table of
// the report (`kinbench reproduce` writes it as results/reproduction.csv; analysis/report.py
// reads it). The tests pin each verdict (tests/reproduction_test.cc), and the detailed
// reproduction tests (problems/<id>/tests/: *_paper_test.cc, stewart_fk_test.cc) explain the
// readings.
#pragma once

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace kinbench {

struct Figure {
  std::string problem;  // the registry name
  std::string source;   // paper, table / section / equation
  std::string figure;   // what the number is
  std::string printed;  // as printed ("(figure only)" where the paper prints no number)
  double computed = std::nan("");
  double difference = std::nan("");  // |computed − printed|, or a distance for complex roots
  double tolerance = std::nan("");   // half a unit of the printed last digit, or as noted
  std::string note;                  // misprints, readings, explanations
  // "agree" (difference <= tolerance), "disagree", or "n/a" (nothing printed to compare).
  std::string verdict() const {
    if (std::isnan(difference) || std::isnan(tolerance)) return "n/a";
    return difference <= tolerance ? "agree" : "disagree";
  }
};

// Every registered problem's figures (its ProblemEntry::figures, in registry order);
// `problems_dir` is the folder holding the problems' shipped instances (<source>/problems).
// Throws InputError when an instance file is missing.
std::vector<Figure> all_figures(const std::string& problems_dir);

// For a problem's figures (problems/<id>/reproduction.cc):
// an instance file's JSON (InputError when it cannot be opened);
nlohmann::json read_instance_json(const std::string& path);
// a figure with nothing printed to compare (verdict n/a unless difference and tolerance are
// set);
Figure unjudged_figure(const std::string& problem, const std::string& source,
                       const std::string& figure, const std::string& printed, double computed);
// a printed number beside kinbench's: difference |computed − printed|, tolerance half a unit of
// its last digit unless given.
Figure printed_figure(const std::string& problem, const std::string& source,
                      const std::string& figure, const std::string& printed, double computed,
                      const std::string& note = "", double tolerance = std::nan(""));

// Half a unit of the last digit of a printed decimal ("0.211375" -> 5e-7).
double half_unit_of_last_digit(const std::string& printed);

}  // namespace kinbench
