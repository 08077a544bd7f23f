#include "sasc/noise.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "sasc/validate.hpp"

namespace sasc {

namespace {
std::uint64_t splitmix64(std::uint64_t& s) noexcept {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

}  // namespace

Rng::Rng(std::uint64_t seed) noexcept {
  std::uint64_t s = seed;
  for (auto& word : s_) word = splitmix64(s);
}

namespace detail {

Ziggurat::Ziggurat() {
  double density = std::exp(-0.5 * kR * kR);
  x[0] = kV / density;
  x[1] = kR;
  x[kLayers] = 0.0;
  for (int i = 2; i < kLayers; ++i) {
    x[i] = std::sqrt(-2.0 * std::log(kV / x[i - 1] + density));
    density = std::exp(-0.5 * x[i] * x[i]);
  }
  for (int i = 0; i < kLayers; ++i) ratio[i] = x[i + 1] / x[i];
  for (int i = 0; i <= kLayers; ++i) f[i] = std::exp(-0.5 * x[i] * x[i]);
}

const Ziggurat kZiggurat;

}  // namespace detail

double Rng::normal_slow(std::uint64_t bits) noexcept {
  // The profile of a Monte Carlo batch showed Box-Muller's log and sincos at over 40% of the time;
  // the ziggurat replaced it. The loop is the whole method; normal() has already tried the fast
  // path for the first `bits`, and trying it again here is harmless.
  const detail::Ziggurat& z = detail::kZiggurat;
  for (;; bits = next()) {
    const int i = detail::ziggurat_layer(bits);
    const double u = detail::ziggurat_u(bits);
    if (std::abs(u) < z.ratio[i]) return u * z.x[i];
    if (i == 0) {  // the tail beyond R (Marsaglia 1964)
      double t, y;
      do {
        t = std::log(uniform()) / detail::Ziggurat::kR;
        y = std::log(uniform());
      } while (-2.0 * y < t * t);
      return u < 0 ? t - detail::Ziggurat::kR : detail::Ziggurat::kR - t;
    }
    // The wedge: accept xx under the density, f(x[i]) < ... < f(x[i+1]) with one exp per test.
    const double xx = u * z.x[i];
    if (z.f[i + 1] + uniform() * (z.f[i] - z.f[i + 1]) < std::exp(-0.5 * xx * xx)) return xx;
  }
}

}  // namespace sasc
