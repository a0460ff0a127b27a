// Small deterministic random sources for simulation and noise models: the
// same seed gives the same numbers on every machine (unlike <random>'s
// distributions, whose algorithms the standard leaves open).
#pragma once

#include <cmath>
#include <cstdint>

namespace seamhead {

// Marsaglia's xorshift32; state must not be 0.
inline std::uint32_t XorShift32(std::uint32_t& state) {
  state ^= state << 13;
  state ^= state >> 17;
  state ^= state << 5;
  return state;
}

// Box–Muller: two independent standard normal samples from two uniforms,
// u1 in (0, 1], u2 in [0, 1).
inline void BoxMuller(double u1, double u2, double* z0, double* z1) {
  const double m = std::sqrt(-2.0 * std::log(u1));
  *z0 = m * std::cos(2 * M_PI * u2);
  *z1 = m * std::sin(2 * M_PI * u2);
}

// Numerical Recipes' 32-bit linear congruential generator.
class Lcg {
 public:
  explicit Lcg(std::uint32_t seed) : state_(seed) {}
  std::uint32_t Next() { return state_ = state_ * 1664525u + 1013904223u; }
  // Uniform in [-1, 1).
  double Uniform() { return (Next() >> 8) / 8388608.0 - 1.0; }
  // Standard normal (Box–Muller, cosine branch; two draws).
  double Gaussian() {
    const double u1 = ((Next() >> 8) + 1.0) / 16777217.0;
    const double u2 = (Next() >> 8) / 16777216.0;
    double z0, z1;
    BoxMuller(u1, u2, &z0, &z1);
    return z0;
  }
  std::uint32_t state() const { return state_; }

 private:
  std::uint32_t state_;
};

}  // namespace seamhead
