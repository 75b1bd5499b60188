// Seeded randomness that does not depend on the thread count.
//
// Each frame of each stage draws from its own generator, seeded from (root seed, stream name,
// frame id), so frame 12 gets the same numbers whether it runs first, last, or on another
// thread. The generator (xoshiro256**) and the distributions are written out here rather than
// taken from <random>, whose distributions differ between standard libraries.
// Thread-safety: an Rng is a value; never share one between threads.
#pragma once

#include <cstdint>
#include <string_view>

namespace hs {

class Rng {
 public:
  explicit Rng(uint64_t seed);

  uint64_t NextU64();
  // Uniform in [0, 1).
  double Uniform();
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n), n > 0, without modulo bias.
  uint64_t UniformInt(uint64_t n);
  // Standard normal (Box–Muller).
  double Normal();
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }
  bool Bernoulli(double p) { return Uniform() < p; }

 private:
  uint64_t s_[4];
  double spare_normal_ = 0;
  bool has_spare_ = false;
};

// The generator for one item of one stream: e.g. FrameRng(config.seed(), "synth", "000012").
Rng FrameRng(uint64_t root_seed, std::string_view stream, std::string_view item);

}  // namespace hs
