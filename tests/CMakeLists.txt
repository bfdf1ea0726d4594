find_package(GTest REQUIRED)
include(GoogleTest)

# kinbench_test(<name> [<source>]): one gtest executable from <source> (default <name>.cc here).
function(kinbench_test name)
  if(ARGC GREATER 1)
    set(_source ${ARGV1})
  else()
    set(_source ${name}.cc)
  endif()
  add_executable(${name} ${_source})
  target_compile_options(${name} PRIVATE ${KINBENCH_WARNINGS})
  target_link_libraries(${name} PRIVATE kinbench GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    KINBENCH_CLI="$<TARGET_FILE:kinbench_exe>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

kinbench_test(problem_test)
kinbench_test(blocks_test)
kinbench_test(verdict_test)
kinbench_test(backends_test)
kinbench_test(conformance_test)
kinbench_test(backend_options_test)
kinbench_test(cli_test)
kinbench_test(harness_test)
kinbench_test(row_traces_test)
kinbench_test(reproduction_test)
kinbench_test(bad_input_test)
kinbench_test(hardening_test)
kinbench_test(submit_test)
kinbench_test(trace_test)
kinbench_test(yardstick_test)

# Each problem's own tests, from its folder (problems/<id>/tests/*_test.cc, found by glob in
# every folder kinbench_problem() registered; docs/adding-a-problem.md): one executable each,
# named after its file.
get_property(_problem_dirs GLOBAL PROPERTY KINBENCH_PROBLEM_DIRS)
foreach(_dir IN LISTS _problem_dirs)
  file(GLOB _problem_tests CONFIGURE_DEPENDS ${_dir}/tests/*_test.cc)
  foreach(_test IN LISTS _problem_tests)
    get_filename_component(_name ${_test} NAME_WE)
    kinbench_test(${_name} ${_test})
  endforeach()
endforeach()
add_dependencies(hardening_test kinbench_exe)
add_dependencies(bad_input_test kinbench_exe)
add_dependencies(harness_test kinbench_exe)
add_dependencies(cli_test kinbench_exe)
add_dependencies(submit_test kinbench_exe)
add_dependencies(yardstick_test kinbench_exe)

# docs/cluster.md's SLURM recipe on a real one-node cluster (scripts/slurm-test, about 2 min):
# skipped (exit 77, the reason printed) only when the SLURM daemons cannot start on this machine;
# KINBENCH_SLURM_REQUIRED=1 (CI) makes that a failure too. Alone, since it uses both cores.
add_test(NAME slurm COMMAND ${PROJECT_SOURCE_DIR}/scripts/slurm-test
                            $<TARGET_FILE:kinbench_exe> ${CMAKE_BINARY_DIR}/slurm-test)
set_tests_properties(slurm PROPERTIES LABELS slurm RUN_SERIAL TRUE SKIP_RETURN_CODE 77
                                      TIMEOUT 400)

# The install check (scripts/check-install, about 30 s): a fresh install of this build, the
# external example built against it with find_package(kinbench), its backend through
# check-backend and the installed paper suite in two shards. Not in sanitizer builds: the
# example is built without the sanitizer runtime they would need.
if(NOT CMAKE_CXX_FLAGS MATCHES "sanitize")
  add_test(NAME install_check COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-install
                                      ${CMAKE_BINARY_DIR})
  set_tests_properties(install_check PROPERTIES LABELS install RUN_SERIAL TRUE TIMEOUT 600)
endif()

# The layers see only downward (scripts/check-layers; docs/design.md, "Layout").
add_test(NAME layers COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-layers ${PROJECT_SOURCE_DIR})
include(docs_examples.cmake)
include(header_examples.cmake)
