# circle_fit: Kim et al., the circle through the exact start and end points.
kinbench_problem(circle_fit
  SOURCES instances.cc circle.cc paper.cc direct.cc problem.cc reproduction.cc
  MICRO micro_bench.cc)
