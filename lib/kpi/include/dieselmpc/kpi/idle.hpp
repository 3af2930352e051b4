// Sustained actuator oscillation at idle (issue 14's vendor-plant acceptance check, docs/vendor_plant.md; issue 12
// item 5 carries it for the study): a limit cycle of a command at idle, which the emissions KPIs do not show.
//
//   idle speed         the window's speed at the quantile idle_speed_quantile (2 %): the value of rank
//                      floor(q (n - 1)) of its n speeds sorted. Not the least speed: one dip below idle (the FTP
//                      falls to 571 rpm for under a second, 0.24 % of its window, below 590 rpm) would move the band
//                      off the cycle's 600 rpm idle and hide it. Needs the run to idle for more than q of its window
//                      (FTP about 40 %, WHTC about 20 %); dips below idle of up to q of it are tolerated
//   idle phases        the samples in the window whose speed is within idle_band_rpm of the idle speed (either
//                      side), in runs of at least min_phase_samples (shorter runs are not idle phases); the first
//                      skip_samples of each phase are left out (the settling after the tip-out)
//   oscillating        the reversals of the command's direction inside a phase that sit in a run of at least
//                      min_reversals successive ones, each of both moves larger than min_move (in the command's
//                      unit); a reversal is counted at its middle sample, so it stands for one sample of the phase
//   oscillating_pct    100 x oscillating reversals / idle samples; 0 when there are no idle samples
//   idle_s             idle samples x the window's mean sampling interval
// Bad input (sizes, non-finite values, time going back, an empty window, a quantile outside [0, 0.5)) throws
// std::invalid_argument naming it.
#pragma once

#include <cstddef>
#include <span>

#include "dieselmpc/kpi/kpi.hpp"

namespace dieselmpc::kpi {

// The acceptance limit: at most this share of the idle time in sustained oscillation, per actuator (docs/vendor_plant.md).
inline constexpr double kIdleOscillationLimitPct = 5.0;

struct IdleOscillationOptions {
  Window window;
  double idle_speed_quantile = 0.02;  // fraction of the window's samples, in [0, 0.5)
  double idle_band_rpm = 10.0;
  std::size_t min_phase_samples = 60;  // 3 s at the study's 0.05 s
  std::size_t skip_samples = 20;       // 1 s
  double min_move = 0.25;              // %-points per sample for the actuator commands
  int min_reversals = 10;              // 0.5 s of chatter
};

struct IdleOscillationKpi {
  double idle_s = 0;
  double oscillating_pct = 0;
};

IdleOscillationKpi idle_oscillation(std::span<const double> t_s, std::span<const double> N_e_rpm,
                                    std::span<const double> command, const IdleOscillationOptions& options = {});

}  // namespace dieselmpc::kpi
