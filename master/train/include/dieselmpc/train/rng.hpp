// The trainer's random numbers, written out so that a seed gives the same stream on every compiler,
// standard library and machine (libstdc++'s distributions are implementation-defined).
// Generator: xoshiro256** (Blackman & Vigna), state seeded through SplitMix64.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace dieselmpc::train {

// Independent streams derived from one user seed, so that e.g. the number of epochs does not change
// the initial weights or the data split.
enum class RngStream : std::uint64_t { Init = 1, Split = 2, Shuffle = 3, Synthetic = 4, BlockSplit = 5 };

class Rng {
public:
  explicit Rng(std::uint64_t seed, RngStream stream = RngStream::Init);
  // Raw generator state (for checking against the published xoshiro256** reference outputs).
  static Rng from_state(std::uint64_t s0, std::uint64_t s1, std::uint64_t s2, std::uint64_t s3);
  // SplitMix64 step, exposed for its published test values.
  static std::uint64_t splitmix64(std::uint64_t& x);
  std::uint64_t next_u64();
  // Uniform in [0, 1) with 24 random bits (every float32 step of [0,1) equally likely).
  double uniform01_24();
  // Uniform float in [lo, hi), as PyTorch's uniform_(lo, hi): lo + (hi - lo) * u.
  float uniform_float(float lo, float hi);
  // Uniform double in [0, 1) with 53 random bits.
  double uniform01();
  // Standard normal (Box-Muller on uniform01), for synthetic data.
  double normal();
  // Uniform integer in [0, n), exact (Lemire's multiply-and-reject), n > 0.
  std::uint64_t below(std::uint64_t n);
  // Fisher-Yates.
  void shuffle(std::span<std::size_t> v);
  std::vector<std::size_t> permutation(std::size_t n);

private:
  Rng() = default;
  std::uint64_t s_[4];
};

}  // namespace dieselmpc::train
