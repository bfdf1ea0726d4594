find_package(GTest REQUIRED)
include(GoogleTest)

function(kinbench_test name)
  add_executable(${name} ${name}.cc ${ARGN})
  target_compile_options(${name} PRIVATE ${KINBENCH_WARNINGS})
  target_link_libraries(${name} PRIVATE kinbench GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    KINBENCH_CLI="$<TARGET_FILE:kinbench_cli>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

kinbench_test(problem_test)
kinbench_test(rigid_correction_paper_test)
kinbench_test(rigid_correction_kabsch_test)
kinbench_test(rigid_correction_jacobian_test)
kinbench_test(backends_test)
kinbench_test(circle_fit_test)
kinbench_test(stewart_fk_test)
kinbench_test(cli_test)
kinbench_test(harness_test)
add_dependencies(harness_test kinbench_cli)
add_dependencies(cli_test kinbench_cli)
