// CPU-time and machine-load figures for timing reports. On a shared machine wall time counts other
// processes' time as ours; the calling thread's CPU clock does not, and the load average says how shared
// the machine was while a wall time was taken.
#pragma once

#include <cstdlib>
#include <ctime>

namespace dieselmpc {

// CPU time the calling thread has used so far [s] (CLOCK_THREAD_CPUTIME_ID; 0 if the clock is unavailable).
inline double thread_cpu_seconds() {
  timespec ts{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts) != 0) return 0;
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// CPU time of the whole process so far [s] (all threads).
inline double process_cpu_seconds() {
  timespec ts{};
  if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts) != 0) return 0;
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The 1-minute load average (runnable processes), or -1 where the system does not report it.
inline double load_average_1min() {
  double l[1];
  return getloadavg(l, 1) == 1 ? l[0] : -1.0;
}

}  // namespace dieselmpc
