// libFuzzer target (issue #7): the instance reader and the closed-form solve path of every
// problem. An input is a problem id, a newline, and the instance file's text: the id routes it
// (problems/<id>/fuzz/ holds each problem's seeds, each beginning "<id>\n"), so a seed means the
// same problem whatever problems are added, anywhere in the registry. An input whose first line
// names no problem is skipped. Whatever the bytes, kinbench must answer with an InputError or an
// Outcome: never crash, hang, leak or touch memory it does not own (the target is built with
// AddressSanitizer and UBSan).
//   cmake --preset fuzz && cmake --build --preset fuzz && mkdir -p /tmp/corpus
//   build/fuzz/fuzz/instance_fuzzer -max_total_time=60 /tmp/corpus problems/*/fuzz
// (new inputs go to the first folder; the seed folders are only read).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "bench/solve.h"
#include "problems/instance.h"
#include "problems/registry.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const std::size_t newline = input.find('\n');
  if (newline == std::string_view::npos) return 0;
  const kinbench::ProblemEntry* found = kinbench::find_problem(input.substr(0, newline));
  if (found == nullptr) return 0;  // not a problem id: nothing of kinbench to exercise
  const kinbench::ProblemEntry& entry = *found;
  const std::string text(input.substr(newline + 1));
  nlohmann::json doc;
  try {
    doc = kinbench::parse_json_strict(text);  // the CLI's reader: depth-bounded, no key twice
  } catch (const kinbench::InputError&) {
    return 0;  // the CLI reports malformed JSON
  }
  std::unique_ptr<kinbench::Instance> instance;
  try {
    instance = entry.from_json(doc);
  } catch (const kinbench::InputError&) {
    return 0;  // a clear error: what bad input should get
  } catch (const nlohmann::json::exception&) {
    return 0;  // the CLI reports it as an unexpected JSON structure
  }
  // Every closed form (they are fast; the iterative backends are covered by the tests).
  for (const auto& direct : entry.direct_solvers) {
    if (direct.uses_initial_guess()) continue;
    const kinbench::Outcome o = solve(*instance, direct.name, "", {});
    (void)o;
  }
  return 0;
}
