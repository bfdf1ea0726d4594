// Deliberately faulty backends for the harness's isolation tests (test-only): one dies of a
// signal, one never returns, one throws; one fails to allocate and claims success anyway, one
// fails to allocate and aborts, one writes to its standard output and then claims success.
// Registered with kinbench::register_solver.
#pragma once

#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdlib>
#include <stdexcept>
#include <thread>

#include "solvers/registry.h"

namespace kinbench::testing {

class FaultySolver final : public Solver {
 public:
  enum class Fault { kCrash, kHang, kThrow, kOomClaimsOk, kOomAborts, kPrints };
  // What the allocating faults ask malloc for: beyond any memory limit a test sets (and the
  // machine's memory); it fails at once, and nothing is ever touched.
  static constexpr std::size_t kHugeAllocation = std::size_t{1} << 40;
  explicit FaultySolver(Fault fault) : fault_(fault) {}
  std::string unsupported_reason(const FormulationTraits& traits) const override {
    return traits.has_equalities ? "unconstrained formulations only" : "";
  }
  SolveResult solve(const AnyProblem& problem, const SolveOptions& options) const override {
    switch (fault_) {
      case Fault::kCrash:
        std::raise(SIGSEGV);
        break;
      case Fault::kHang:
        while (true) std::this_thread::sleep_for(std::chrono::seconds(1));
      case Fault::kThrow:
        throw std::runtime_error("the faulty test solver throws");
      case Fault::kOomClaimsOk:
      case Fault::kOomAborts:
      case Fault::kPrints: {
        if (fault_ == Fault::kPrints) {
          // A closed pipe on stdout makes this EPIPE, or (signal not ignored) SIGPIPE.
          [[maybe_unused]] const ssize_t n = ::write(STDOUT_FILENO, "printed\n", 8);
        } else {
          void* volatile p = std::malloc(kHugeAllocation);  // volatile: not optimised away
          if (p == nullptr && fault_ == Fault::kOomAborts) std::abort();
          std::free(p);
        }
        SolveResult r;
        r.status = Status::kOk;
        r.raw_status = "FAULTY_CONVERGED";
        r.x = starting_point(problem, options);
        return r;
      }
    }
    return {};
  }

 private:
  Fault fault_;
};

// Idempotent: registers test:crash, test:hang, test:throw, test:oom, test:oom-abort and
// test:prints once per process.
inline void register_faulty_solvers() {
  if (find_solver("test:crash") != nullptr) return;
  using F = FaultySolver::Fault;
  register_solver({"test:crash", "test only: raises SIGSEGV",
                   [] { return std::make_unique<FaultySolver>(F::kCrash); }});
  register_solver({"test:hang", "test only: never returns",
                   [] { return std::make_unique<FaultySolver>(F::kHang); }});
  register_solver({"test:throw", "test only: throws std::runtime_error",
                   [] { return std::make_unique<FaultySolver>(F::kThrow); }});
  register_solver({"test:oom", "test only: a failed allocation, then a claimed success",
                   [] { return std::make_unique<FaultySolver>(F::kOomClaimsOk); }});
  register_solver({"test:oom-abort", "test only: a failed allocation, then abort()",
                   [] { return std::make_unique<FaultySolver>(F::kOomAborts); }});
  register_solver({"test:prints", "test only: writes to stdout, then a claimed success",
                   [] { return std::make_unique<FaultySolver>(F::kPrints); }});
}

}  // namespace kinbench::testing
