#include "dieselmpc/emissionsphysics/noise.hpp"

#include <cmath>
#include <numbers>

namespace dieselmpc::emissionsphysics {

double GaussianNoise::next_uniform_open() {
  // splitmix64 (Steele, Lea & Flood 2014), 53 random bits mapped into (0, 1).
  s_ += 0x9E3779B97F4A7C15ULL;
  std::uint64_t z = s_;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return (static_cast<double>(z >> 11) + 0.5) * 0x1.0p-53;
}

double GaussianNoise::next() {
  // Box-Muller, one variate per pair (keeps the state a single word).
  const double u1 = next_uniform_open();
  const double u2 = next_uniform_open();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace dieselmpc::emissionsphysics
