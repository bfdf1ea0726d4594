# kinbench_core: the residual-model contract (model.h: concepts and Jet evaluators;
# any_problem.h: the type-erased problem; model_problem.h: the model adapter), the solver
# interface, statuses, options and results (solver.h, outcome.h), the backends' size models, and
# the verdict (verdict.h). Everything else builds on it; it sees no problem and no backend (of
# Ceres, only its Jet: the include directories below, not the solver).
add_library(kinbench_core any_problem.cc solver.cc size_model.cc trace.cc verdict.cc outcome.cc)
target_sources(kinbench_core PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR}
  FILES any_problem.h blocks.h model.h model_problem.h settings.h solver.h size_model.h timer.h trace.h
  verdict.h outcome.h)
kinbench_layer(kinbench_core)
target_link_libraries(kinbench_core PUBLIC Eigen3::Eigen Ceres::ceres nlohmann_json::nlohmann_json)
