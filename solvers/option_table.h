// A backend's table of native options (docs/backend-options.md) over one settings struct:
// each option's name, how its text is read and checked, and where its value lives. A backend
// checks and canonicalises user options with apply(), and lists its effective defaults with
// values(); the table is the one place an option is named.
//
// Example (compiled by tests/header_examples.cmake):
//
//   #include <ceres/solver.h>
//
//   // The user's options applied over Ceres' settings; "" when all were valid, else why not.
//   std::string apply_ceres_options(kinbench::BackendOptions* user, ceres::Solver::Options* o) {
//     kinbench::OptionTable<ceres::Solver::Options> t("Ceres");
//     t.real("function_tolerance", &ceres::Solver::Options::function_tolerance, 0.0);
//     return t.apply(user, o);
//   }
#pragma once

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "core/outcome.h"  // shortest_text
#include "core/solver.h"

namespace kinbench {

// The whole of `text` as a finite double; false for anything else ("", "1e", "nan", "inf").
inline bool parse_real(const std::string& text, double* value) {
  if (text.empty() || std::isspace(static_cast<unsigned char>(text.front()))) return false;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) return false;
  *value = v;
  return true;
}

// The whole of `text` as an int (decimal, optional sign).
inline bool parse_integer(const std::string& text, int* value) {
  if (text.empty() || std::isspace(static_cast<unsigned char>(text.front()))) return false;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (end != text.c_str() + text.size() || errno == ERANGE || v < std::numeric_limits<int>::min() ||
      v > std::numeric_limits<int>::max()) {
    return false;
  }
  *value = static_cast<int>(v);
  return true;
}

// true/false, also 1/0 and yes/no.
inline bool parse_boolean(const std::string& text, bool* value) {
  if (text == "true" || text == "1" || text == "yes") {
    *value = true;
    return true;
  }
  if (text == "false" || text == "0" || text == "no") {
    *value = false;
    return true;
  }
  return false;
}

// kinbench's bounds on every solve (docs/backend-options.md, "Bounds"): the time limit, the
// iteration cap, and what one iteration may do or store. A native option may tighten them, never
// lift them.
//
// An option that sizes the work or the storage inside one iteration (line-search steps,
// linear-solver iterations, second-order corrections, an L-BFGS history) takes at most
// max(100, 10 × the library's default): backends check the time limit between iterations,
// and such an option could make one iteration outlast it (or allocate beyond the worker's
// memory) however small the problem.
inline constexpr int inner_work_cap(int library_default) {
  return library_default * 10 > 100 ? library_default * 10 : 100;
}
inline std::string inner_work_why(int library_default) {
  return "kinbench's cap on the work or storage of one iteration, max(100, 10 × the library's "
         "default of " +
         std::to_string(library_default) + "): the time limit is checked between iterations";
}

// An L-BFGS history (NLopt vector_storage, Ceres max_lbfgs_rank, Ipopt
// limited_memory_max_history) is held at max(the library's default, 1310720 / n) vectors of n
// parameters: 2·M·n doubles, at most 21 MB beyond the default's own (NLopt's rule for its
// default, luksan_plis's MEMAVAIL), however many the option asks for. NLopt and Ceres allocate
// the whole history before the first iteration, outside the time limit (Ipopt grows it): a
// larger M could exhaust the worker's memory on a large problem.
inline constexpr int kHistoryDoubles = 1310720;
inline int history_cap(int library_default, int n) {
  const int per_vector = kHistoryDoubles / (n > 0 ? n : 1);
  return per_vector > library_default ? per_vector : library_default;
}

// The bound an option may not lift: its value, and what it is in words.
struct OptionBound {
  std::string key;  // the option
  double bound;
  std::string what;  // "kinbench's time limit, 1 s (--time-limit, a suite's time_limit_s)"
};
inline OptionBound time_bound(std::string key, const SolveOptions& limits) {
  return {std::move(key), limits.time_limit_s,
          "kinbench's time limit, " + shortest_text(limits.time_limit_s) +
              " s (kinbench solve --time-limit, a suite's time_limit_s)"};
}
inline OptionBound iteration_bound(std::string key, const SolveOptions& limits) {
  return {std::move(key), static_cast<double>(limits.max_iterations),
          "kinbench's iteration cap, " + std::to_string(limits.max_iterations) +
              " (kinbench solve --max-iterations, a suite's max_iterations)"};
}

// Empty when no option of `options` (canonical text) named by a bound is above it; else the
// sentence refusing the first that is.
inline std::string check_bounds(const std::string& library, const BackendOptions& options,
                                const std::vector<OptionBound>& bounds) {
  for (const auto& b : bounds) {
    const auto it = options.find(b.key);
    double v = 0.0;
    if (it == options.end() || !parse_real(it->second, &v) || v <= b.bound) continue;
    return library + " option '" + b.key + "' = '" + it->second + "' is above " + b.what +
           ": a native option can tighten kinbench's bounds, not lift them";
  }
  return {};
}

template <class Settings>
class OptionTable {
 public:
  // `library` names the backend's library in messages ("Ceres", "NLopt", ...).
  explicit OptionTable(std::string library) : library_(std::move(library)) {}

  // A finite real in [lo, hi]; `why` (if any) follows the range in the refusal.
  OptionTable& real(std::string name, double Settings::*field,
                    double lo = -std::numeric_limits<double>::max(),
                    double hi = std::numeric_limits<double>::max(), std::string why = {}) {
    entries_.push_back(
        {std::move(name),
         [field, lo, hi, why](const std::string& text, Settings& s, std::string* canonical) {
           double v = 0.0;
           if (!parse_real(text, &v)) return std::string("is not a finite number");
           if (v < lo || v > hi) {
             return "is outside [" + shortest_text(lo) + ", " + shortest_text(hi) + "]" +
                    (why.empty() ? "" : ": " + why);
           }
           s.*field = v;
           *canonical = shortest_text(v);
           return std::string();
         },
         [field](const Settings& s) { return shortest_text(s.*field); }});
    return *this;
  }

  // An int in [lo, hi]; `why` (if any) follows the range in the refusal.
  OptionTable& integer(std::string name, int Settings::*field,
                       int lo = std::numeric_limits<int>::min(),
                       int hi = std::numeric_limits<int>::max(), std::string why = {}) {
    entries_.push_back(
        {std::move(name),
         [field, lo, hi, why](const std::string& text, Settings& s, std::string* canonical) {
           int v = 0;
           if (!parse_integer(text, &v)) return std::string("is not an integer");
           if (v < lo || v > hi) {
             return "is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]" +
                    (why.empty() ? "" : ": " + why);
           }
           s.*field = v;
           *canonical = std::to_string(v);
           return std::string();
         },
         [field](const Settings& s) { return std::to_string(s.*field); }});
    return *this;
  }

  OptionTable& boolean(std::string name, bool Settings::*field) {
    entries_.push_back(
        {std::move(name),
         [field](const std::string& text, Settings& s, std::string* canonical) {
           bool v = false;
           if (!parse_boolean(text, &v)) return std::string("is not true or false");
           s.*field = v;
           *canonical = v ? "true" : "false";
           return std::string();
         },
         [field](const Settings& s) { return std::string(s.*field ? "true" : "false"); }});
    return *this;
  }

  // An enumeration read and written by the library's own functions (Ceres' StringToX and
  // XToString); the canonical text is the library's spelling.
  template <class E>
  OptionTable& choice(std::string name, E Settings::*field, bool (*parse)(std::string, E*),
                      const char* (*show)(E)) {
    entries_.push_back(
        {std::move(name),
         [field, parse, show](const std::string& text, Settings& s, std::string* canonical) {
           E v{};
           if (!parse(text, &v)) return std::string("is not one of its library's values");
           s.*field = v;
           *canonical = show(v);
           return std::string();
         },
         [field, show](const Settings& s) { return std::string(show(s.*field)); }});
    return *this;
  }

  // Reads every option of `options` into `settings`, rewriting its value in canonical text.
  // Empty when all are known and valid; else "unknown <library> option 'k'" or
  // "<library> option 'k' = 'v' <why>" for the first bad one.
  std::string apply(BackendOptions* options, Settings* settings) const {
    for (auto& [key, value] : *options) {
      if (auto why = check_option_text(key, value); !why.empty()) return why;
      const Entry* entry = find(key);
      if (entry == nullptr) return "unknown " + library_ + " option '" + key + "'";
      std::string canonical;
      if (auto why = entry->apply(value, *settings, &canonical); !why.empty()) {
        return library_ + " option '" + key + "' = '" + value + "' " + why;
      }
      value = std::move(canonical);
    }
    return {};
  }

  // Every option's value in `settings`, in canonical text.
  BackendOptions values(const Settings& settings) const {
    BackendOptions out;
    for (const auto& e : entries_) out[e.name] = e.show(settings);
    return out;
  }

 private:
  struct Entry {
    std::string name;
    std::function<std::string(const std::string&, Settings&, std::string*)> apply;
    std::function<std::string(const Settings&)> show;
  };

  const Entry* find(const std::string& name) const {
    for (const auto& e : entries_) {
      if (e.name == name) return &e;
    }
    return nullptr;
  }

  std::string library_;
  std::vector<Entry> entries_;
};

}  // namespace kinbench
