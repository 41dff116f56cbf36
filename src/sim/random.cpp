#include "slant/sim/random.hpp"

#include <cmath>

namespace slant::sim {

namespace {

// SplitMix64 finaliser: spreads nearby (seed, stream) pairs over the whole state space.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace

Rng::Rng(std::uint64_t seed, std::uint64_t stream)
    : engine_(mix(mix(seed) ^ (stream * 0xD1B54A32D192ED03ull))) {}

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // Rejection of the square outside the unit disc: accepts pi/4 of the draws,
  // so more than 64 rejections in a row has probability below 1e-43.
  for (int i = 0; i < 64; ++i) {
    const double u = 2.0 * uniform() - 1.0;
    const double v = 2.0 * uniform() - 1.0;
    const double s = u * u + v * v;
    if (s > 0.0 && s < 1.0) {
      const double f = std::sqrt(-2.0 * std::log(s) / s);
      spare_ = v * f;
      has_spare_ = true;
      return u * f;
    }
  }
  return 0.0;
}

}  // namespace slant::sim
