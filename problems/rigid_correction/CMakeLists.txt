# rigid_correction: Choo 1983, markers of a rigid body measured in two poses.
kinbench_problem(rigid_correction
  SOURCES instances.cc kabsch.cc paper.cc metrics.cc problem.cc reproduction.cc
  MICRO micro_bench.cc)
