// Deliberately faulty backends for the harness's isolation tests (test-only): one dies of a
// signal, one never returns, one throws. Registered with kinbench::register_solver.
#pragma once

#include <chrono>
#include <csignal>
#include <stdexcept>
#include <thread>

#include "solvers/registry.h"

namespace kinbench::testing {

class FaultySolver final : public Solver {
 public:
  enum class Fault { kCrash, kHang, kThrow };
  explicit FaultySolver(Fault fault) : fault_(fault) {}
  std::string unsupported_reason(const FormulationTraits& traits) const override {
    return traits.has_equalities ? "unconstrained formulations only" : "";
  }
  SolveResult solve(const AnyProblem&, const SolveOptions&) const override {
    switch (fault_) {
      case Fault::kCrash:
        std::raise(SIGSEGV);
        break;
      case Fault::kHang:
        while (true) std::this_thread::sleep_for(std::chrono::seconds(1));
      case Fault::kThrow:
        throw std::runtime_error("the faulty test solver throws");
    }
    return {};
  }

 private:
  Fault fault_;
};

// Idempotent: registers test:crash, test:hang and test:throw once per process.
inline void register_faulty_solvers() {
  if (find_solver("test:crash") != nullptr) return;
  using F = FaultySolver::Fault;
  register_solver({"test:crash", "test only: raises SIGSEGV",
                   [] { return std::make_unique<FaultySolver>(F::kCrash); }});
  register_solver({"test:hang", "test only: never returns",
                   [] { return std::make_unique<FaultySolver>(F::kHang); }});
  register_solver({"test:throw", "test only: throws std::runtime_error",
                   [] { return std::make_unique<FaultySolver>(F::kThrow); }});
}

}  // namespace kinbench::testing
