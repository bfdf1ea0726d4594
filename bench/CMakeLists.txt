# kinbench_harness: the one solve -> assess step (solve.h), suites, the runner and its worker
# pool, resume, progress, the results CSV, meta.json, SLURM submission. It is where problems
# and backends meet.
add_library(kinbench_harness solve.cc record.cc row.cc trace_rows.cc isolation.cc csv.cc suite.cc runner.cc meta.cc io.cc submit.cc
  worker_pool.cc resume.cc progress.cc conformance.cc memory.cc yardstick.cc)
target_sources(kinbench_harness PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR}
  FILES solve.h record.h row.h trace_rows.h isolation.h suite.h csv.h runner.h worker_pool.h io.h meta.h conformance.h memory.h
  yardstick.h)
kinbench_layer(kinbench_harness)
target_link_libraries(kinbench_harness PUBLIC kinbench_problems kinbench_solvers
  PRIVATE tomlplusplus::tomlplusplus PkgConfig::IPOPT)
# What meta.json records about the build (bench/meta.cc).
string(TOUPPER "${CMAKE_BUILD_TYPE}" _build_type)
set_source_files_properties(meta.cc PROPERTIES COMPILE_DEFINITIONS
  "KINBENCH_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\";KINBENCH_CXX_COMPILER=\"${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}\";KINBENCH_CXX_FLAGS=\"${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_build_type}}\";KINBENCH_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\"")
get_target_property(_ipopt_inc PkgConfig::IPOPT INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(kinbench_harness SYSTEM PRIVATE ${_ipopt_inc})

# The micro benchmarks: the registry-driven ones here, and each problem's own (its MICRO
# sources, problems/<id>/CMakeLists.txt).
if(KINBENCH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  get_property(_micro GLOBAL PROPERTY KINBENCH_MICRO_SOURCES)
  add_executable(kinbench_micro micro/micro_bench.cc ${_micro})
  target_compile_options(kinbench_micro PRIVATE ${KINBENCH_WARNINGS})
  target_link_libraries(kinbench_micro PRIVATE kinbench_harness benchmark::benchmark
    PkgConfig::IPOPT GSL::gsl)
  target_include_directories(kinbench_micro SYSTEM PRIVATE ${_ipopt_inc})
  target_compile_definitions(kinbench_micro PRIVATE KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # The calibration of the backends' size models (run by hand; docs/benchmarking.md).
  add_executable(kinbench_size_model micro/size_model_bench.cc)
  target_compile_options(kinbench_size_model PRIVATE ${KINBENCH_WARNINGS})
  target_link_libraries(kinbench_size_model PRIVATE kinbench_harness benchmark::benchmark)
  target_compile_definitions(kinbench_size_model PRIVATE KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
