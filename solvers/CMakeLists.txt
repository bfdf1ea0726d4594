# kinbench_solvers: the backends and their registry (registry.h). They see kinbench_core only:
# an AnyProblem in, a SolveResult out.
add_library(kinbench_solvers registry.cc ceres.cc ceres_bridge.cc nlopt.cc ipopt.cc tiny.cc gsl.cc)
target_sources(kinbench_solvers PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR}
  FILES registry.h ceres_bridge.h)
kinbench_layer(kinbench_solvers)
# Ipopt's headers need HAVE_CSTDDEF (from its pkg-config cflags); they are third-party, so they
# are included as system headers to keep -Werror ours.
target_link_libraries(kinbench_solvers PUBLIC kinbench_core PRIVATE ${KINBENCH_NLOPT}
  PkgConfig::IPOPT GSL::gsl)
get_target_property(_ipopt_inc PkgConfig::IPOPT INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(kinbench_solvers SYSTEM PRIVATE ${_ipopt_inc})
