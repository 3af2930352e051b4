// Persistently exciting perturbation signals for the identification: random binary sequences (RBS) on a
// clock, one independent sequence per input, deterministic from a seed.
//
// An RBS of clock T_c switches between two levels with probability 1/2 at every clock tick; its spectrum is
// flat to about 1/(2 T_c) and every hold length k·T_c occurs with probability 2^-k, so it excites time
// constants from T_c up to several T_c. Levels are `centre ± amplitude`, shifted as a pair into [lo, hi] when
// the centre sits closer than `amplitude` to a limit (EGR closed, minimum fuel): the excitation keeps its full
// height instead of being clipped to a one-sided half.
#pragma once

#include <cstdint>
#include <vector>

namespace dieselmpc::identify {

// splitmix64: tiny, portable, the same numbers on every platform and library version (std:: engines are
// portable but the distributions are not).
class SplitMix64 {
public:
  explicit SplitMix64(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next();
  double uniform();  // [0, 1)
private:
  std::uint64_t s_;
};

struct RbsSpec {
  double centre = 0;     // the baseline value
  double amplitude = 0;  // half the distance between the two levels (>= 0)
  double lo = -1e300, hi = 1e300;  // admissible range of the signal
  int clock_samples = 1;  // samples per clock tick (>= 1)
};

// The two levels after the shift into [lo, hi]; throws std::invalid_argument when 2·amplitude > hi − lo.
std::pair<double, double> rbs_levels(const RbsSpec& spec);

// `n` samples; sample k holds over [k·Ts, (k+1)·Ts). The first clock tick starts on the low or high level at
// random, so the record mean is close to the levels' midpoint.
std::vector<double> random_binary_sequence(const RbsSpec& spec, std::size_t n, std::uint64_t seed);

// Seed of input `input` at grid point (i, j) from the run's base seed: every point and input gets its own
// stream, reproducible whatever the number of threads or the order in which points run.
std::uint64_t point_seed(std::uint64_t base, int i, int j, int input);

}  // namespace dieselmpc::identify
