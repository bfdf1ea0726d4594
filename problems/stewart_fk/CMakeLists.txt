# stewart_fk: Lee & Shim 2001, 6-6 planar Stewart platform forward kinematics.
kinbench_problem(stewart_fk
  SOURCES instances.cc paper.cc problem.cc reproduction.cc search.cc
  MICRO micro_bench.cc)
