// kinbench_external: the whole `kinbench` command line (list, solve, run with --shard, --resume
// and progress, merge, submit, reproduce, generate, check-backend) with this project's backend
// registered beside kinbench's own, and the installed suites by name:
//   kinbench_external check-backend example:gauss-newton
//   kinbench_external run --suite paper --out results
// KINBENCH_DATA_DIR (the install's shipped suites and instances) and this project's version
// and commit come from CMakeLists.txt.
#include "cli/cli.h"

namespace example {
void register_gauss_newton();
}

int main(int argc, char** argv) {
  example::register_gauss_newton();
  return kinbench::cli_main(
      argc, argv,
      {.data_dir = KINBENCH_DATA_DIR,
       .caller = {"kinbench_external_backend", EXAMPLE_VERSION, EXAMPLE_GIT_COMMIT}});
}
