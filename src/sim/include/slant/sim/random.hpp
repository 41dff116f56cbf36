#pragma once
// Random draws that give the same numbers with every standard library: the
// mt19937_64 engine is fully specified by the standard, the std distributions
// are not, so the transforms to uniform and normal are our own.
#include <cstdint>
#include <random>

namespace slant::sim {

class Rng {
 public:
  // Independent streams from one scenario seed (range noise, navigation noise,
  // terrain, ...), so that changing one part of a scenario leaves the others alone.
  Rng(std::uint64_t seed, std::uint64_t stream);

  std::uint64_t bits() { return engine_(); }
  // Uniform in [0, 1), 53 bits.
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  // Standard normal (Marsaglia's polar method; the second value is kept for the next call).
  double normal();

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace slant::sim
