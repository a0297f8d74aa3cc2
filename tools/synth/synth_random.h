// Deterministic random numbers for the synthetic survey generator.
//
// Everything soffit synth draws comes from these helpers so that a survey is a pure function
// of (parameters, seed): the same on every run, for any thread count. The distributions are
// written out here rather than taken from <random> because the standard leaves
// std::normal_distribution and friends implementation-defined, and a survey generated on one
// standard library must be regenerated bit for bit from its truth.json on another.
//
// Thread safety: the free functions are pure. A SynthRandom is a small value owned by one
// thread; give each parallel task its own stream, seeded with DeriveSeed().
#pragma once

#include <cmath>
#include <cstdint>

namespace soffit {

// SplitMix64's finaliser: a cheap, well-mixed 64-bit hash.
constexpr uint64_t MixBits(uint64_t x) {
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ULL;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebULL;
  x ^= x >> 31;
  return x;
}

// A seed for one purpose (a stream tag) and one item (an image index, a cell...).
constexpr uint64_t DeriveSeed(uint64_t seed, uint64_t tag, uint64_t item = 0) {
  return MixBits(MixBits(seed ^ MixBits(tag + 0x9e3779b97f4a7c15ULL)) + item);
}

// The top 53 bits of a hash as a double in [0, 1).
constexpr double UnitFromBits(uint64_t bits) {
  return static_cast<double>(bits >> 11) * (1.0 / 9007199254740992.0);
}

// A SplitMix64 stream.
class SynthRandom {
 public:
  explicit SynthRandom(uint64_t seed) : state_(seed) {}

  uint64_t NextBits() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return MixBits(state_);
  }
  double Uniform() { return UnitFromBits(NextBits()); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Log-uniform in [lo, hi]: widths and sizes spread over decades.
  double LogUniform(double lo, double hi) { return std::exp(Uniform(std::log(lo), std::log(hi))); }
  // An integer in [0, n).
  int Index(int n) { return static_cast<int>(Uniform() * n); }
  bool Chance(double p) { return Uniform() < p; }
  // Standard normal by Box-Muller (one of the pair is dropped: simplicity over speed).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]: log stays finite
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
  }
  double Normal(double mean, double sigma) { return mean + sigma * Normal(); }

 private:
  uint64_t state_;
};

}  // namespace soffit
