// Settings of the `ipopt` backends that the micro benchmarks' hand-wired reference shares
// (bench/micro/ipopt_reference.h), so the two cannot drift apart.
#pragma once

namespace kinbench {

// MUMPS's workspace, in percent above its own estimate (Ipopt's `mumps_mem_percent`, default
// 1000). At the default, MUMPS allocates and frees 11x its estimate at every factorisation:
// on these small KKT systems that churn was the largest single cost of an Ipopt iteration
// (issue 15's perf profile: 21 % in dmumps_compute_memory_save). A short workspace is not an
// error: on MUMPS's INFO(1) = -8/-9 Ipopt doubles ICNTL(14) and factorises again (up to 20
// times; IpMumpsSolverInterface.cpp, Factorization). Chosen by measurement: docs/benchmarking.md.
inline constexpr int kIpoptMumpsMemPercent = 10;

}  // namespace kinbench
