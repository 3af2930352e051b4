#include "dieselmpc/identify/excitation.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace dieselmpc::identify {

std::uint64_t SplitMix64::next() {
  std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double SplitMix64::uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

std::pair<double, double> rbs_levels(const RbsSpec& s) {
  if (!(s.amplitude >= 0) || !std::isfinite(s.centre) || !(s.hi >= s.lo))
    throw std::invalid_argument("excitation: amplitude must be >= 0, centre finite and lo <= hi");
  if (2 * s.amplitude > s.hi - s.lo)
    throw std::invalid_argument("excitation: levels 2 x " + std::to_string(s.amplitude) + " do not fit in [" +
                                std::to_string(s.lo) + ", " + std::to_string(s.hi) + "]");
  double a = s.centre - s.amplitude, b = s.centre + s.amplitude;
  if (a < s.lo) { b += s.lo - a; a = s.lo; }
  if (b > s.hi) { a -= b - s.hi; b = s.hi; }
  return {a, b};
}

std::vector<double> random_binary_sequence(const RbsSpec& spec, std::size_t n, std::uint64_t seed) {
  if (spec.clock_samples < 1) throw std::invalid_argument("excitation: clock_samples must be >= 1");
  const auto [lo, hi] = rbs_levels(spec);
  SplitMix64 rng(seed);
  std::vector<double> u(n);
  bool high = rng.uniform() < 0.5;
  for (std::size_t k = 0; k < n; ++k) {
    if (k > 0 && k % static_cast<std::size_t>(spec.clock_samples) == 0 && rng.uniform() < 0.5) high = !high;
    u[k] = high ? hi : lo;
  }
  return u;
}

std::uint64_t point_seed(std::uint64_t base, int i, int j, int input) {
  SplitMix64 r(base ^ (static_cast<std::uint64_t>(i) << 40) ^ (static_cast<std::uint64_t>(j) << 20) ^
               static_cast<std::uint64_t>(input));
  r.next();
  return r.next();
}

}  // namespace dieselmpc::identify
