# kinbench_cli: the commands (cli.h: cli_main), on top of everything; kinbench_exe is the
# `kinbench` program.
add_library(kinbench_cli cli.cc)
target_sources(kinbench_cli PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR}
  FILES cli.h)
kinbench_layer(kinbench_cli)
target_link_libraries(kinbench_cli PUBLIC kinbench_harness PRIVATE CLI11::CLI11)
target_compile_definitions(kinbench_cli PRIVATE KINBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  KINBENCH_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/kinbench")

add_executable(kinbench_exe main.cc)
set_target_properties(kinbench_exe PROPERTIES OUTPUT_NAME kinbench)
target_compile_options(kinbench_exe PRIVATE ${KINBENCH_WARNINGS})
target_link_libraries(kinbench_exe PRIVATE kinbench_cli)
