// Runs a kinbench suite with an external backend registered beside kinbench's own:
//   kinbench_external SUITE.toml OUT_DIR
// The suite's `solvers` may name "example:*". Exits 0 when the run completes and the external
// backend solved at least one instance (status ok), 1 otherwise, 2 for a bad suite.
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "bench/csv.h"
#include "bench/runner.h"
#include "bench/suite.h"

namespace example {
void register_gauss_newton();
}

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: kinbench_external SUITE.toml OUT_DIR\n";
    return 2;
  }
  example::register_gauss_newton();
  kinbench::RunOptions options;
  options.out_dir = argv[2];
  options.command_line = std::string(argv[0]) + " " + argv[1] + " " + argv[2];
  try {
    const kinbench::Suite suite = kinbench::read_suite(argv[1], ".");
    const kinbench::RunSummary s = kinbench::run_suite(suite, options);
    std::ifstream in(s.csv_path);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    // Columns by name (docs/csv-schema.md): their positions change as the schema grows.
    const auto records = kinbench::csv_parse(text, nullptr);
    int ours = 0, ours_ok = 0;
    if (!records.empty()) {
      const auto& header = records.front();
      const auto column = [&](const char* name) {
        return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
      };
      const size_t solver = column("solver"), status = column("status");
      for (size_t i = 1; i < records.size(); ++i) {
        const auto& row = records[i];
        if (solver < row.size() && status < row.size() && row[solver] == "example:gauss-newton") {
          ++ours;
          ours_ok += row[status] == "ok";
        }
      }
    }
    std::cerr << "kinbench_external: " << s.rows_written << " rows in " << s.csv_path << "; "
              << "example:gauss-newton ok on " << ours_ok << " of " << ours << "\n";
    return !s.interrupted && ours_ok > 0 ? 0 : 1;
  } catch (const kinbench::SuiteError& e) {
    std::cerr << "kinbench_external: " << e.what() << "\n";
    return 2;
  }
}
