// The `kinbench` program.
#include "cli/cli.h"

int main(int argc, char** argv) { return kinbench::cli_main(argc, argv); }
