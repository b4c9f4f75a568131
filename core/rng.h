#pragma once

#include <cstdint>

namespace alper {

// Seeded random numbers with the same sequence on every platform and standard
// library (the std:: distributions are implementation-defined). A campaign
// derives one independent stream per run id with ForStream, so a run's noise
// depends only on (master seed, run id), not on threads or shards.
class Rng {
 public:
  explicit Rng(uint64_t seed = 0);
  // An independent generator for stream `stream_id` of `master_seed`.
  static Rng ForStream(uint64_t master_seed, uint64_t stream_id);

  uint64_t NextU64();                  // xoshiro256**
  double Uniform();                    // [0, 1)
  double Uniform(double lo, double hi);
  uint64_t UniformInt(uint64_t n);     // [0, n), unbiased; n > 0
  double Normal();                     // standard normal
  double Normal(double mean, double sigma) { return mean + sigma * Normal(); }

 private:
  uint64_t s_[4];
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// SplitMix64 step: a good 64-bit mix, used to seed and to hash ids.
uint64_t SplitMix64(uint64_t& state);

}  // namespace alper
