#pragma once
// Seeded standard-normal source with a one-word state (splitmix64 + Box-Muller); portable: the same seed
// gives the same numbers on every platform and standard library (std::normal_distribution does not).
#include <cstdint>

namespace dieselmpc::emissionsphysics {

class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed) : s_(seed) {}
  double next();  // N(0, 1)
  std::uint64_t state() const { return s_; }
  void set_state(std::uint64_t s) { s_ = s; }

 private:
  double next_uniform_open();  // (0, 1)
  std::uint64_t s_;
};

}  // namespace dieselmpc::emissionsphysics
