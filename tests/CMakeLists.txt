find_package(GTest REQUIRED)
include(GoogleTest)

function(kinbench_test name)
  add_executable(${name} ${name}.cc ${ARGN})
  target_compile_options(${name} PRIVATE ${KINBENCH_WARNINGS})
  target_link_libraries(${name} PRIVATE kinbench GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    KINBENCH_CLI="$<TARGET_FILE:kinbench_exe>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

kinbench_test(problem_test)
kinbench_test(blocks_test)
kinbench_test(rigid_correction_paper_test)
kinbench_test(rigid_correction_kabsch_test)
kinbench_test(rigid_correction_jacobian_test)
kinbench_test(rigid_correction_constrained_test)
kinbench_test(verdict_test)
kinbench_test(backends_test)
kinbench_test(conformance_test)
kinbench_test(backend_options_test)
kinbench_test(circle_fit_test)
kinbench_test(stewart_fk_test)
kinbench_test(cli_test)
kinbench_test(harness_test)
kinbench_test(reproduction_test)
kinbench_test(bad_input_test)
kinbench_test(hardening_test)
kinbench_test(submit_test)
add_dependencies(hardening_test kinbench_exe)
add_dependencies(bad_input_test kinbench_exe)
add_dependencies(harness_test kinbench_exe)
add_dependencies(cli_test kinbench_exe)
add_dependencies(submit_test kinbench_exe)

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
