// A small deterministic random generator for seeded sampling (RANSAC, sparsity patterns).
//
// std::uniform_int_distribution and std::normal_distribution differ between standard libraries, so the
// sparsity sweep would not pick the same subsets everywhere; this generator is fully specified:
// splitmix64 for the stream, rejection sampling for bounded integers, Box–Muller for normals.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>

namespace spade {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}

  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform integer in [0, n), n >= 1, without modulo bias (rejection).
  std::uint64_t Below(std::uint64_t n) {
    const std::uint64_t limit = ~std::uint64_t{0} - (~std::uint64_t{0} % n);
    std::uint64_t x;
    do {
      x = Next();
    } while (x >= limit);
    return x % n;
  }
  // Uniform double in [0, 1) from the top 53 bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * (1.0 / 9007199254740992.0); }
  // Standard normal (Box–Muller, one value per call).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::uint64_t state_;
};

// FNV-1a 64 of a string, to derive seeds from frame ids.
inline std::uint64_t Fnv1a64(const std::string& s) {
  std::uint64_t h = 0xCBF29CE484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x00000100000001B3ull;
  return h;
}

// Seed for (frame id, salt): mixes both so that nearby salts give unrelated streams.
inline std::uint64_t SeedFor(const std::string& frame_id, std::uint64_t salt) {
  SplitMix64 mix(Fnv1a64(frame_id) ^ (salt * 0xD1B54A32D192ED03ull));
  return mix.Next();
}

}  // namespace spade
