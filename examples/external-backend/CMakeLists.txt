# A project outside kinbench: finds an installed kinbench, adds its own backend, and runs
# kinbench suites with it. Build it against an install:
#   cmake --install build/release --prefix /tmp/kb
#   cmake -S examples/external-backend -B /tmp/ext -DCMAKE_PREFIX_PATH=/tmp/kb
#   cmake --build /tmp/ext && /tmp/ext/kinbench_external /tmp/kb/share/kinbench/bench/suites/paper.toml out
cmake_minimum_required(VERSION 3.22)
project(kinbench_external_backend LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(kinbench 0.1 REQUIRED)

add_executable(kinbench_external main.cc gauss_newton.cc)
target_link_libraries(kinbench_external PRIVATE kinbench::kinbench)
target_compile_options(kinbench_external PRIVATE -Wall -Wextra)
