// stewart_fk's own micro benchmarks (part of kinbench_micro; problems/stewart_fk/CMakeLists.txt).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "problems/stewart_fk/instances.h"
#include "problems/stewart_fk/paper.h"

#ifndef KINBENCH_SOURCE_DIR
#define KINBENCH_SOURCE_DIR "."
#endif

namespace kb = kinbench;

namespace {

// The paper's method alone on the paper's instance: the elimination, the roots, the
// back-substitution and the selection, without the instance layer's JSON and metrics
// (issue #4's speed goal is about this number).
void register_core() {
  const std::filesystem::path dir =
      std::filesystem::path(KINBENCH_SOURCE_DIR) / "problems/stewart_fk/instances";
  for (const std::string name : {"lee_shim2001_table1", "lee_shim2001_sensor_12.47"}) {
    std::ifstream in(dir / (name + ".json"));
    const auto data = kb::stewart::from_json(nlohmann::json::parse(in));
    benchmark::RegisterBenchmark(("stewart_fk/" + name + "/core/paper_solve").c_str(),
                                 [data](benchmark::State& state) {
                                   for (auto _ : state) {
                                     auto s = kb::stewart::paper_solve(data);
                                     benchmark::DoNotOptimize(s.p);
                                   }
                                 });
    benchmark::RegisterBenchmark(("stewart_fk/" + name + "/core/paper_corrected").c_str(),
                                 [data](benchmark::State& state) {
                                   for (auto _ : state) {
                                     auto s = kb::stewart::paper_corrected(data);
                                     benchmark::DoNotOptimize(s.corrected_sensor_length);
                                   }
                                 });
  }
}

[[maybe_unused]] const bool registered = (register_core(), true);

}  // namespace
