#include "problems/reproduction.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "problems/instance.h"
#include "problems/registry.h"

namespace kinbench {

nlohmann::json read_instance_json(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the file");
  std::ostringstream text;
  text << in.rdbuf();
  try {
    return parse_json_strict(text.str());  // the one JSON reader: depth-bounded
  } catch (const InputError& e) {
    throw InputError(path + ": " + e.what());
  }
}

Figure unjudged_figure(const std::string& problem, const std::string& source,
                       const std::string& figure, const std::string& printed, double computed) {
  Figure f;
  f.problem = problem;
  f.source = source;
  f.figure = figure;
  f.printed = printed;
  f.computed = computed;
  return f;
}

Figure printed_figure(const std::string& problem, const std::string& source,
                      const std::string& figure, const std::string& printed, double computed,
                      const std::string& note, double tolerance) {
  Figure f = unjudged_figure(problem, source, figure, printed, computed);
  f.difference = std::abs(computed - std::stod(printed));
  f.tolerance = std::isnan(tolerance) ? half_unit_of_last_digit(printed) : tolerance;
  f.note = note;
  return f;
}

double half_unit_of_last_digit(const std::string& printed) {
  const auto dot = printed.find('.');
  if (dot == std::string::npos) return 0.5;
  size_t end = printed.find_first_not_of("0123456789", dot + 1);
  if (end == std::string::npos) end = printed.size();
  return 0.5 * std::pow(10.0, -static_cast<double>(end - dot - 1));
}

std::vector<Figure> all_figures(const std::string& problems_dir) {
  std::vector<Figure> out;
  for (const auto& entry : problem_registry()) {
    if (!entry.figures) continue;
    for (auto& f : entry.figures(problems_dir)) out.push_back(std::move(f));
  }
  return out;
}

}  // namespace kinbench
