#include "core/outcome.h"

#include <charconv>
#include <cmath>

namespace kinbench {

std::string shortest_text(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string excerpt(std::string_view text, std::size_t max_chars) {
  std::size_t chars = 0, i = 0;
  while (i < text.size()) {
    if (chars == max_chars) return std::string(text.substr(0, i)) + "\u2026";
    // A UTF-8 sequence is one character: skip its continuation bytes.
    ++i;
    while (i < text.size() && (static_cast<unsigned char>(text[i]) & 0xC0) == 0x80) ++i;
    ++chars;
  }
  return std::string(text);
}

std::string name_fault(std::string_view name) {
  if (name.empty()) return "is empty";
  for (const char c : name) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) return "holds a control character";
  }
  if (name.size() > 256) return "is longer than 256 bytes";
  return "";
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
