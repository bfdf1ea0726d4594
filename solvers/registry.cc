#include "solvers/registry.h"

#include <stdexcept>

namespace kinbench {

// The backends' factories, each defined in its own file (docs/adding-a-backend.md): a new
// backend is its file, its factory here and its entries below, and its file in
// solvers/CMakeLists.txt.
std::unique_ptr<Solver> make_ceres_solver(bool dogleg);
std::unique_ptr<Solver> make_nlopt_solver(std::string_view algorithm);  // slsqp, lbfgs, cobyla
std::unique_ptr<Solver> make_ipopt_solver(bool limited_memory);
std::unique_ptr<Solver> make_tiny_solver();
std::unique_ptr<Solver> make_gsl_solver(bool dogleg);
// The libraries each uses and their versions (SolverEntry::libraries), from the same files.
std::vector<LibraryVersion> ceres_libraries();
std::vector<LibraryVersion> nlopt_libraries();
std::vector<LibraryVersion> ipopt_libraries();
std::vector<LibraryVersion> tiny_libraries();
std::vector<LibraryVersion> gsl_libraries();

namespace {

std::vector<SolverEntry>& registry() {
  static std::vector<SolverEntry> entries = {
      {"ceres", "Ceres Levenberg-Marquardt, dense QR, autodiff on the model (unconstrained only)",
       [] { return make_ceres_solver(false); }, ceres_libraries()},
      {"ceres:dogleg", "Ceres Powell dogleg trust region (unconstrained only)",
       [] { return make_ceres_solver(true); }, ceres_libraries()},
      {"nlopt", "NLopt LD_SLSQP on ½‖r‖² with the equalities, Jet gradients",
       [] { return make_nlopt_solver("slsqp"); }, nlopt_libraries()},
      {"nlopt:lbfgs", "NLopt LD_LBFGS on ½‖r‖² (unconstrained only)",
       [] { return make_nlopt_solver("lbfgs"); }, nlopt_libraries()},
      {"nlopt:cobyla", "NLopt LN_COBYLA, derivative-free, with the equalities",
       [] { return make_nlopt_solver("cobyla"); }, nlopt_libraries()},
      {"ipopt", "Ipopt interior point, exact Lagrangian Hessian from nested Jets",
       [] { return make_ipopt_solver(false); }, ipopt_libraries()},
      {"ipopt:lbfgs", "Ipopt interior point with its limited-memory quasi-Newton Hessian",
       [] { return make_ipopt_solver(true); }, ipopt_libraries()},
      {"tiny", "Ceres TinySolver: small dense Levenberg-Marquardt (unconstrained only)",
       [] { return make_tiny_solver(); }, tiny_libraries()},
      {"gsl", "GSL multifit_nlinear trust region, Levenberg-Marquardt (unconstrained only)",
       [] { return make_gsl_solver(false); }, gsl_libraries()},
      {"gsl:dogleg", "GSL multifit_nlinear trust region, Powell's dogleg (unconstrained only)",
       [] { return make_gsl_solver(true); }, gsl_libraries()},
  };
  return entries;
}

}  // namespace

const std::vector<SolverEntry>& solver_registry() { return registry(); }

void register_solver(SolverEntry entry) {
  if (entry.name.empty() || find_solver(entry.name) != nullptr || !entry.make) {
    throw std::invalid_argument("register_solver: the name '" + entry.name +
                                "' is empty or taken, or the entry has no factory");
  }
  registry().push_back(std::move(entry));
}

const SolverEntry* find_solver(std::string_view name) {
  for (const auto& entry : solver_registry()) {
    if (entry.name == name) return &entry;
  }
  return nullptr;
}

}  // namespace kinbench
