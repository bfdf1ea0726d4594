#include "core/solver.h"

#include <array>
#include <stdexcept>
#include <utility>

#include "core/outcome.h"  // excerpt

namespace kinbench {
namespace {

constexpr std::array<std::pair<Status, std::string_view>, 10> kStatusNames = {{
    {Status::kOk, "ok"},
    {Status::kInaccurate, "inaccurate"},
    {Status::kWrongSolution, "wrong_solution"},
    {Status::kMaxIterations, "max_iterations"},
    {Status::kFailed, "failed"},
    {Status::kError, "error"},
    {Status::kTimeout, "timeout"},
    {Status::kCrash, "crash"},
    {Status::kSkipped, "skipped"},
    {Status::kInvalidInput, "invalid_input"},
}};

}  // namespace

std::string_view to_string(Status status) {
  for (const auto& [s, name] : kStatusNames) {
    if (s == status) return name;
  }
  return "unknown";
}

std::optional<Status> status_from_string(std::string_view text) {
  for (const auto& [s, name] : kStatusNames) {
    if (name == text) return s;
  }
  return std::nullopt;
}

SolveOptions options_for(const RowSettings& settings) {
  SolveOptions o;
  o.max_iterations = settings.max_iterations;
  o.time_limit_s = settings.time_limit_s;
  o.target_gap = settings.target_gap;
  return o;
}

std::vector<double> starting_point(const AnyProblem& problem, const SolveOptions& options) {
  if (options.initial_guess.empty()) return problem.initial_guess();
  if (static_cast<int>(options.initial_guess.size()) != problem.num_parameters()) {
    throw std::invalid_argument("initial guess has " +
                                std::to_string(options.initial_guess.size()) +
                                " values, formulation '" + problem.name() + "' has " +
                                std::to_string(problem.num_parameters()) + " parameters");
  }
  return options.initial_guess;
}

std::string canonical_options(const BackendOptions& options) {
  std::string text;
  for (const auto& [key, value] : options) {
    if (!text.empty()) text += ';';
    text += key;
    text += '=';
    text += value;
  }
  return text;
}

std::string check_option_text(const std::string& key, const std::string& value) {
  if (key.empty()) return "an option has an empty name";
  if (key.find_first_of("=; \t\r\n,\"") != std::string::npos) {
    return "option name '" + excerpt(key) + "' holds one of = ; , \" or white space";
  }
  if (value.find_first_of(";\r\n") != std::string::npos) {
    return "option '" + excerpt(key) + "': the value holds ';' or a line break";
  }
  return {};
}

std::string Solver::check_options(BackendOptions* options) const {
  if (options->empty()) return {};
  return "takes no options (option '" + excerpt(options->begin()->first) + "')";
}

SolveResult skipped(std::string reason) {
  SolveResult result;
  result.status = Status::kSkipped;
  result.raw_status = "not run";
  result.reason = std::move(reason);
  return result;
}

SolveResult invalid_options(std::string why) {
  SolveResult result;
  result.status = Status::kError;
  result.raw_status = "options";
  result.reason = std::move(why);
  return result;
}

void record_exception(const std::exception& e, SolveResult* result) {
  result->status = Status::kError;
  result->reason = e.what();
  result->raw_status = "exception";
}

}  // namespace kinbench
