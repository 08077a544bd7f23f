#pragma once
/// \file trig.hpp
/// sin and cos of one angle together, inline: the cart-pole's only transcendental call, on the
/// critical path of every rollout. The profile showed libm's sincos call at a fifth of a pass.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "sasc/types.hpp"

namespace sasc {

/// Below this magnitude sin_cos reduces the argument itself; beyond it (and for inf, NaN) it calls
/// std::sin and std::cos.
inline constexpr double kSinCosFastLimit = 1e5;

namespace detail {
constexpr double kTwoOverPi = 6.36619772367581382433e-01;
constexpr double kPio2Hi = 1.57079632673412561417e+00;  // pi/2 to 33 bits
constexpr double kPio2Lo = 6.07710050650619224932e-11;  // pi/2 - kPio2Hi
constexpr double kRound = 6755399441055744.0;           // 1.5 * 2^52: adding it rounds to an integer

/// The quadrant n mod 4 from t = x * 2/pi + kRound (the integer sits in the low mantissa bits).
inline unsigned quadrant(double t) noexcept {
  std::uint64_t bits;
  std::memcpy(&bits, &t, sizeof bits);
  return static_cast<unsigned>(bits) & 3u;
}

/// fdlibm's k_sin.c / k_cos.c kernels on the reduced argument r (|r| <= pi/4), in Estrin form to
/// shorten the dependency chain. T is double or Eigen::Array2d: the same operations lane by lane.
/// Always inlined, as its callers are: left to the heuristics, gcc kept the Array2d kernel out of
/// line in the Monte Carlo unit once each solver had a unit of its own (10% of the episode's
/// instructions, callgrind).
template <class T>
SASC_ALWAYS_INLINE void sin_cos_kernel(const T& r, T& sr, T& cr) noexcept {
  const T z = r * r, z2 = z * z;
  const T ps = (-1.66666666666666324348e-01 + z * 8.33333333332248946124e-03) +
               z2 * ((-1.98412698298579493134e-04 + z * 2.75573137070700676789e-06) +
                     z2 * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10));
  const T pc = (4.16666666666666019037e-02 + z * -1.38888888888741095749e-03) +
               z2 * ((2.48015872894767294178e-05 + z * -2.75573143513906633035e-07) +
                     z2 * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11));
  sr = r + (r * z) * ps;
  const T hz = 0.5 * z, w = 1.0 - hz;
  cr = w + (((1.0 - w) - hz) + z2 * pc);
}

inline void by_quadrant(unsigned q, double sr, double cr, double& s, double& c) noexcept {
  switch (q) {
    case 0: s = sr; c = cr; break;
    case 1: s = cr; c = -sr; break;
    case 2: s = -sr; c = -cr; break;
    default: s = -cr; c = sr; break;
  }
}
}  // namespace detail

/// s = sin(x), c = cos(x). For |x| <= kSinCosFastLimit: Cody-Waite reduction by pi/2 in two parts
/// (the first with 33 significant bits, so that n * part is exact) and fdlibm's minimax kernels on
/// |r| <= pi/4; the absolute error is below 2.3e-16 (tests/cpp/test_trig.cpp compares it with libm).
SASC_ALWAYS_INLINE void sin_cos(double x, double& s, double& c) noexcept {
  if (!(std::abs(x) <= kSinCosFastLimit)) {
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  using namespace detail;
  const double t = x * kTwoOverPi + kRound;
  const double q = t - kRound;
  const double r = (x - q * kPio2Hi) - q * kPio2Lo;
  double sr, cr;
  sin_cos_kernel(r, sr, cr);
  by_quadrant(quadrant(t), sr, cr, s, c);
}

/// sin_cos of two angles at once, in SSE2 packets: the same operations lane by lane, so each lane
/// equals sin_cos of it bit for bit. For the plant and the estimator's prediction, evaluated at
/// the same step with the same control.
SASC_ALWAYS_INLINE void sin_cos(const Eigen::Array2d& x, Eigen::Array2d& s, Eigen::Array2d& c) noexcept {
  if (!(std::abs(x(0)) <= kSinCosFastLimit && std::abs(x(1)) <= kSinCosFastLimit)) {
    sin_cos(x(0), s(0), c(0));
    sin_cos(x(1), s(1), c(1));
    return;
  }
  using namespace detail;
  const Eigen::Array2d t = x * kTwoOverPi + kRound;
  const Eigen::Array2d q = t - kRound;
  const Eigen::Array2d r = (x - q * kPio2Hi) - q * kPio2Lo;
  Eigen::Array2d sr, cr;
  sin_cos_kernel(r, sr, cr);
  // Lane by lane into scalars, then one pair each: writing s(0), s(1) separately and reading s
  // back as a packet stalled store forwarding (perf annotate: a fifth of a Monte Carlo step).
  double s0, c0, s1, c1;
  by_quadrant(quadrant(t(0)), sr(0), cr(0), s0, c0);
  by_quadrant(quadrant(t(1)), sr(1), cr(1), s1, c1);
  s = Eigen::Array2d(s0, s1);
  c = Eigen::Array2d(c0, c1);
}

}  // namespace sasc
