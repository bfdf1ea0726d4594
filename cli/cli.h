// The kinbench command line as a library: `kinbench` is main() calling cli_main, and a program
// that registers more problems or backends before calling it gets the same commands.
#pragma once

namespace kinbench {

// Parses argv and runs the command (docs/design.md, "The CLI"). Returns the exit code: 0 a
// result was produced, 2 unusable input or usage, 1 an internal error.
int cli_main(int argc, char** argv);

}  // namespace kinbench
