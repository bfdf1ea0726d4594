// circle_fit's own micro benchmarks (part of kinbench_micro; problems/circle_fit/CMakeLists.txt).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "bench/micro/ipopt_reference.h"
#include "problems/registry.h"

#ifndef KINBENCH_SOURCE_DIR
#define KINBENCH_SOURCE_DIR "."
#endif

namespace kb = kinbench;

namespace {

// Anchor (issue 15): the `ipopt` backend on the reduced formulation of a noisy 120° arc
// against a minimal TNLP on the same problem (bench/micro/ipopt_reference.h).
void register_anchors() {
  std::ifstream in(std::filesystem::path(KINBENCH_SOURCE_DIR) /
                   "problems/circle_fit/instances/arc120_n9_noise.json");
  const std::shared_ptr<const kb::Instance> instance =
      kb::find_problem("circle_fit")->from_json(nlohmann::json::parse(in));
  kb::micro::register_ipopt_anchor("ipopt_circle", instance->formulation("reduced"));
}

[[maybe_unused]] const bool registered = (register_anchors(), true);

}  // namespace
