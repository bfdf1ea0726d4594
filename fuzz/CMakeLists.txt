# libFuzzer targets (clang only): the fuzz preset builds kinbench with
# -fsanitize=address,undefined,fuzzer-no-link and this target with -fsanitize=fuzzer.
add_executable(instance_fuzzer instance_fuzzer.cc)
target_link_libraries(instance_fuzzer PRIVATE kinbench)
target_compile_options(instance_fuzzer PRIVATE -fsanitize=fuzzer)
target_link_options(instance_fuzzer PRIVATE -fsanitize=fuzzer)
