// libFuzzer target (issue #7): the instance reader and the closed-form solve path of every
// problem. The first byte picks the problem, the rest is the instance file's text. Whatever
// the bytes, kinbench must answer with an InputError or an Outcome: never crash, hang, leak
// or touch memory it does not own (the target is built with AddressSanitizer and UBSan).
//   cmake --preset fuzz && cmake --build --preset fuzz
//   build/fuzz/fuzz/instance_fuzzer -max_total_time=60 fuzz/corpus
#include <cstddef>
#include <cstdint>
#include <string>

#include "bench/solve.h"
#include "problems/instance.h"
#include "problems/registry.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const auto& problems = kinbench::problem_registry();
  const kinbench::ProblemEntry& entry = problems[data[0] % problems.size()];
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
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
