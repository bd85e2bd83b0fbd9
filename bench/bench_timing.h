// Timing helpers shared by the benchmark programs: thread CPU time (so that load from other
// processes on the shared machine does not count), the warm second call of a pair, and pinning
// the process to the CPU it starts on.
#pragma once

#include <ctime>

#ifdef __linux__
#include <sched.h>
#endif

namespace tracemet::bench {

inline double thread_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Thread CPU seconds of the second of two back-to-back calls (the first warms the caches).
template <typename F>
double timed(F&& f) {
  f();
  const double t0 = thread_seconds();
  f();
  return thread_seconds() - t0;
}

inline void pin_to_current_cpu() {
#ifdef __linux__
  const int cpu = sched_getcpu();
  if (cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    sched_setaffinity(0, sizeof(set), &set);
  }
#endif
}

}  // namespace tracemet::bench
