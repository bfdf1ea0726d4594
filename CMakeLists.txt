cmake_minimum_required(VERSION 3.23)  # FILE_SET HEADERS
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

# Every dependency, in one list shared with the package config (cmake/kinbenchDependencies.cmake).
include(${PROJECT_SOURCE_DIR}/cmake/kinbenchDependencies.cmake)
kinbench_find_dependencies(find_package)
# libnlopt-cxx-dev and libnlopt-dev both ship an NLoptConfig.cmake; nlopt.hpp needs only the C
# API, so either library will do.
if(TARGET NLopt::nlopt_cxx)
  set(KINBENCH_NLOPT NLopt::nlopt_cxx)
else()
  set(KINBENCH_NLOPT NLopt::nlopt)
endif()

set(KINBENCH_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
if(KINBENCH_WERROR)
  list(APPEND KINBENCH_WARNINGS -Werror)
endif()

# The layers, each a target that sees only the ones below it (docs/design.md, "Layout"):
#   kinbench_core      the residual-model contract, statuses, options, results, verdicts
#   kinbench_solvers   the backends (Ceres, NLopt, Ipopt, TinySolver) and their registry
#   kinbench_problems  the instance base, the problem registry and one folder per problem
#   kinbench_harness   solve -> assess, suites, the runner, CSV, meta.json, SLURM submission
#   kinbench_cli       the `kinbench` commands (kinbench_exe is the program)
# `kinbench` is all of them, for a project that links "the library".
function(kinbench_layer name)
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/kinbench>)
  target_compile_options(${name} PRIVATE ${KINBENCH_WARNINGS})
endfunction()

# The programs (kinbench, kinbench_micro, kinbench_size_model) at the top of the build tree:
# build/release/kinbench, as the README and the docs say.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

add_subdirectory(core)
add_subdirectory(solvers)
add_subdirectory(problems)
add_subdirectory(bench)
add_subdirectory(cli)
unset(CMAKE_RUNTIME_OUTPUT_DIRECTORY)

add_library(kinbench INTERFACE)
target_link_libraries(kinbench INTERFACE kinbench_cli kinbench_harness kinbench_problems
  kinbench_solvers kinbench_core)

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
# Only the layers' public headers (each target's HEADERS file set); a problem's internals
# (its paper's algebra, polynomial.h, ...) stay in the source tree.
install(TARGETS kinbench kinbench_core kinbench_solvers kinbench_problems kinbench_harness
  kinbench_cli kinbench_exe EXPORT kinbenchTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  FILE_SET HEADERS DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/kinbench)
install(DIRECTORY problems DESTINATION ${KINBENCH_INSTALL_DATADIR}
  FILES_MATCHING PATTERN "*.json" PATTERN "analysis.py" PATTERN "tests" EXCLUDE)
# The analysis scripts (`kinbench compare` runs <prefix>/share/kinbench/analysis/compare.py;
# kbanalysis finds the problems' analysis.py plug-ins in ../problems), without their tests.
install(DIRECTORY analysis DESTINATION ${KINBENCH_INSTALL_DATADIR}
  FILES_MATCHING PATTERN "*.py" PATTERN "tests" EXCLUDE)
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
  ${CMAKE_CURRENT_BINARY_DIR}/kinbenchConfigVersion.cmake cmake/kinbenchDependencies.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/kinbench)
