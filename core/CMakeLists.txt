# kinbench_core: the residual-model contract (problem.h), the solver interface, statuses,
# options and results (solver.h, outcome.h), the backends' size models, and the verdict
# (verdict.h). Everything else builds on it; it sees no problem and no backend.
add_library(kinbench_core problem.cc solver.cc size_model.cc verdict.cc outcome.cc)
target_sources(kinbench_core PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR}
  FILES blocks.h problem.h settings.h solver.h size_model.h timer.h verdict.h outcome.h)
kinbench_layer(kinbench_core)
target_link_libraries(kinbench_core PUBLIC Eigen3::Eigen Ceres::ceres nlohmann_json::nlohmann_json)
