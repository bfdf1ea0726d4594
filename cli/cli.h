// The kinbench command line as a library: `kinbench` is main() calling cli_main, and a program
// that registers more problems or backends before calling it gets the same commands.
//
//   int main(int argc, char** argv) {
//     mylib::register_backends();  // kinbench::register_solver(...)
//     return kinbench::cli_main(argc, argv, {.data_dir = KINBENCH_DATA_DIR,
//                                            .caller = {"mytool", "1.2", "<git commit>"}});
//   }
//
// gives that program every command of `kinbench` (list, solve, run with --shard, --resume and
// progress, merge, submit, reproduce, generate, check-backend) with its backends beside
// kinbench's own, and the shipped suites by name (`run --suite paper`).
#pragma once

#include <string>

#include "bench/meta.h"  // CallerInfo

namespace kinbench {

struct CliConfig {
  // The directory of the shipped suites and instances (bench/suites/, problems/): an
  // installed kinbench's is <prefix>/share/kinbench, which find_package(kinbench) gives as
  // ${KINBENCH_DATA_DIR}. $KINBENCH_DATA_DIR overrides it; where it is empty or holds no
  // suites (an install that moved): the source tree kinbench was built from, else <dir of the
  // program>/../share/kinbench, else the install prefix kinbench was configured with.
  std::string data_dir = {};
  // The calling program (name, version, commit), recorded in meta.json's "caller" by `run`;
  // empty: null there.
  CallerInfo caller = {};
};

// Parses argv and runs the command (docs/design.md, "The CLI"). Returns the exit code: 0 a
// result was produced, 2 unusable input or usage, 1 an internal error or (check-backend) a
// failed check.
int cli_main(int argc, char** argv);
int cli_main(int argc, char** argv, const CliConfig& config);

}  // namespace kinbench
