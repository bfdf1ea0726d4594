cmake_minimum_required(VERSION 3.22)
project(kinbench VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(KINBENCH_WERROR "Treat warnings in kinbench's own code as errors" OFF)
option(KINBENCH_BUILD_TESTS "Build the GoogleTest suite" ON)
option(KINBENCH_BUILD_BENCHMARKS "Build the Google Benchmark micro benchmarks" ON)
option(KINBENCH_BUILD_FUZZERS "Build the libFuzzer targets (clang; the fuzz preset)" OFF)

# Every dependency is a Debian package (scripts/install-deps installs them).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(NLopt REQUIRED)
# libnlopt-cxx-dev and libnlopt-dev both ship an NLoptConfig.cmake; nlopt.hpp needs only the C
# API, so either library will do.
if(TARGET NLopt::nlopt_cxx)
  set(KINBENCH_NLOPT NLopt::nlopt_cxx)
else()
  set(KINBENCH_NLOPT NLopt::nlopt)
endif()
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)

set(KINBENCH_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
if(KINBENCH_WERROR)
  list(APPEND KINBENCH_WARNINGS -Werror)
endif()

add_library(kinbench
  problems/problem.cc
  problems/verdict.cc
  problems/instance.cc
  problems/registry.cc
  problems/reproduction.cc
  problems/rigid_correction/instances.cc
  problems/rigid_correction/kabsch.cc
  problems/rigid_correction/paper.cc
  problems/rigid_correction/metrics.cc
  problems/rigid_correction/problem.cc
  problems/circle_fit/instances.cc
  problems/circle_fit/circle.cc
  problems/circle_fit/paper.cc
  problems/circle_fit/direct.cc
  problems/circle_fit/problem.cc
  problems/stewart_fk/instances.cc
  problems/stewart_fk/paper.cc
  problems/stewart_fk/problem.cc
  solvers/solver.cc
  solvers/size_model.cc
  solvers/registry.cc
  solvers/ceres.cc
  solvers/nlopt.cc
  solvers/ipopt.cc
  solvers/tiny.cc
  bench/csv.cc
  bench/suite.cc
  bench/runner.cc
  bench/meta.cc
  bench/io.cc
  bench/submit.cc
  bench/worker_pool.cc
  bench/resume.cc
  bench/progress.cc
)
target_include_directories(kinbench PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/kinbench>)
target_compile_options(kinbench PRIVATE ${KINBENCH_WARNINGS})
# Ipopt's headers need HAVE_CSTDDEF (from its pkg-config cflags); they are
# third-party, so they are included as system headers to keep -Werror ours.
target_link_libraries(kinbench
  PUBLIC Eigen3::Eigen Ceres::ceres nlohmann_json::nlohmann_json
  PRIVATE ${KINBENCH_NLOPT} PkgConfig::IPOPT tomlplusplus::tomlplusplus)
# What meta.json records about the build (bench/meta.cc).
string(TOUPPER "${CMAKE_BUILD_TYPE}" _build_type)
set_source_files_properties(bench/meta.cc PROPERTIES COMPILE_DEFINITIONS
  "KINBENCH_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\";KINBENCH_CXX_COMPILER=\"${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}\";KINBENCH_CXX_FLAGS=\"${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_build_type}}\";KINBENCH_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\"")
get_target_property(_ipopt_inc PkgConfig::IPOPT INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(kinbench SYSTEM PRIVATE ${_ipopt_inc})

add_executable(kinbench_cli bench/main.cc)
set_target_properties(kinbench_cli PROPERTIES OUTPUT_NAME kinbench)
target_compile_options(kinbench_cli PRIVATE ${KINBENCH_WARNINGS})
target_link_libraries(kinbench_cli PRIVATE kinbench CLI11::CLI11)
target_compile_definitions(kinbench_cli PRIVATE KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  KINBENCH_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/kinbench")

if(KINBENCH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_executable(kinbench_micro bench/micro/micro_bench.cc)
  target_compile_options(kinbench_micro PRIVATE ${KINBENCH_WARNINGS})
  target_link_libraries(kinbench_micro PRIVATE kinbench benchmark::benchmark)
  target_compile_definitions(kinbench_micro PRIVATE KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # The calibration of the backends' size models (run by hand; docs/benchmarking.md).
  add_executable(kinbench_size_model bench/micro/size_model_bench.cc)
  target_compile_options(kinbench_size_model PRIVATE ${KINBENCH_WARNINGS})
  target_link_libraries(kinbench_size_model PRIVATE kinbench benchmark::benchmark)
endif()

if(KINBENCH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(KINBENCH_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# cmake --install: the library, its headers, the CLI, the shipped suites and instances, and
# kinbenchConfig.cmake, so that another project can find_package(kinbench), add a backend and
# run the suites with it (examples/external-backend).
set(KINBENCH_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/kinbench)
install(TARGETS kinbench kinbench_cli EXPORT kinbenchTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY problems solvers bench DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/kinbench
  FILES_MATCHING PATTERN "*.h" PATTERN "bench/micro" EXCLUDE)
install(DIRECTORY problems DESTINATION ${KINBENCH_INSTALL_DATADIR}
  FILES_MATCHING PATTERN "*.json")
install(DIRECTORY bench/suites DESTINATION ${KINBENCH_INSTALL_DATADIR}/bench
  FILES_MATCHING PATTERN "*.toml" PATTERN "*.json")
install(EXPORT kinbenchTargets NAMESPACE kinbench::
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/kinbench)
configure_package_config_file(cmake/kinbenchConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/kinbenchConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/kinbench
  PATH_VARS KINBENCH_INSTALL_DATADIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/kinbenchConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/kinbenchConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/kinbenchConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/kinbench)
