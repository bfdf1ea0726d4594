#include "core/outcome.h"

#include <charconv>
#include <cmath>

namespace kinbench {

std::string shortest_text(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

double read_finite(const nlohmann::json& value, const std::string& what) {
  if (!value.is_number()) {
    throw InputError(what + " is not a number (found " + std::string(value.type_name()) + ")");
  }
  const double v = value.get<double>();
  if (!std::isfinite(v)) throw InputError(what + " is not finite (overflow, Inf or NaN)");
  return v;
}

}  // namespace kinbench
