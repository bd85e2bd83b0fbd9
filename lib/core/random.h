// Seeded random numbers whose sequence is fixed by the C++ standard (std::mt19937_64) and by
// this file (the normal deviates), so the same seed gives byte-identical simulator output on
// every standard library. std::normal_distribution is not used: its algorithm is unspecified.
#pragma once

#include <cstdint>
#include <random>
#include <string>

namespace tracemet {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}
  // Uniform in [0, 1) with 53 random bits.
  [[nodiscard]] double uniform();
  // Standard normal deviate (Marsaglia polar method).
  [[nodiscard]] double normal();
  [[nodiscard]] std::uint64_t next_u64() { return engine_(); }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// The splitmix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mix, used to derive
// independent streams (a frame's, a Monte Carlo trial's) from one seed.
[[nodiscard]] constexpr std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// A stable 64-bit seed from a name (FNV-1a), e.g. to seed a test from its own name.
[[nodiscard]] std::uint64_t seed_from_name(const std::string& name);

}  // namespace tracemet
