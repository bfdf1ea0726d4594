# A project outside kinbench: finds an installed kinbench, adds its own backend, and gets the
# whole kinbench command line with it (main.cc). Against an install (scripts/check-install
# does exactly this, and then runs the conformance suite and the paper suite with it):
#   cmake --install build/release --prefix /tmp/kb
#   cmake -S examples/external-backend -B /tmp/ext -DCMAKE_PREFIX_PATH=/tmp/kb
#   cmake --build /tmp/ext && /tmp/ext/kinbench_external check-backend example:gauss-newton
cmake_minimum_required(VERSION 3.22)
project(kinbench_external_backend VERSION 0.1.0 LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(kinbench 0.1 REQUIRED)

# This project's commit, for meta.json's "caller" (empty outside a git checkout).
execute_process(COMMAND git rev-parse HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
  OUTPUT_VARIABLE EXAMPLE_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)

add_executable(kinbench_external main.cc gauss_newton.cc)
target_link_libraries(kinbench_external PRIVATE kinbench::kinbench)
target_compile_options(kinbench_external PRIVATE -Wall -Wextra)
# KINBENCH_DATA_DIR is the install's <prefix>/share/kinbench (kinbenchConfig.cmake).
target_compile_definitions(kinbench_external PRIVATE KINBENCH_DATA_DIR="${KINBENCH_DATA_DIR}"
  EXAMPLE_VERSION="${PROJECT_VERSION}" EXAMPLE_GIT_COMMIT="${EXAMPLE_GIT_COMMIT}")
