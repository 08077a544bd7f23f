#pragma once
/// \file divergence.hpp
/// Divergence reporting shared by the solvers: a fast check that every entry of a trajectory is
/// finite and within a limit, and, when one is not, a message naming the first offender
/// ("the costate p exploded at k = 12 (3.2e+21 > 1e+20)").

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <sstream>
#include <string>

#include "sasc/types.hpp"

namespace sasc {

/// printf-style into `out`, in place: no allocation when `out` has the capacity (the solvers reserve
/// it), so that a solve that converges allocates nothing, also for its message (a receding-horizon
/// controller solves at every step). At most 255 characters.
inline void write_message(std::string& out, const char* format, ...) {
  char buffer[256];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof buffer, format, args);
  va_end(args);
  out.assign(buffer);
}
/// Capacity the solvers reserve for their messages.
inline constexpr std::size_t kMessageCapacity = 256;

/// "1.23e+10": three significant digits, for messages.
inline std::string format_value(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

/// Empty when seq(k) is finite and at most `limit` for k = 0..n-1; otherwise "<name> became
/// non-finite at k = ..." or "<name> exploded at k = ... (a > limit)" for the first k that is not.
template <class Seq>
std::string first_divergence(const char* name, const Seq& seq, int n, double limit) {
  for (int k = 0; k < n; ++k) {
    const double a = seq(k);
    if (!std::isfinite(a)) return std::string(name) + " became non-finite at k = " + std::to_string(k);
    if (a > limit)
      return std::string(name) + " exploded at k = " + std::to_string(k) + " (" + format_value(a) + " > " +
             format_value(limit) + ")";
  }
  return "";
}

/// max |entry| of a vector, NaN when one is not finite (so that first_divergence reports it).
template <class Vec>
double inf_norm_or_nan(const Vec& v) {
  return v.allFinite() ? v.cwiseAbs().maxCoeff() : NAN;
}

/// True when all n entries from `a` on are finite and at most `limit` in magnitude (NaN fails).
/// The sum of magnitudes (Eigen's vectorised reduction) decides the common case with one read per
/// entry; only when it exceeds the limit (or overflows) are the entries compared one by one.
inline bool all_within(const double* a, std::size_t n, double limit) noexcept {
  const double l = std::min(limit, std::numeric_limits<double>::max());  // so that an infinite entry fails
  const Eigen::Map<const Eigen::ArrayXd> v(a, Eigen::Index(n));
  if (v.abs().sum() <= l) return true;
  bool ok = true;
  for (std::size_t i = 0; i < n; ++i) ok = ok && std::abs(a[i]) <= l;
  return ok;
}

/// The same over a trajectory: one pass over contiguous memory for fixed-size entries, entry by
/// entry for run-time-sized ones.
template <class T>
bool all_within(const Trajectory<T>& t, double limit) noexcept {
  if constexpr (T::SizeAtCompileTime != Eigen::Dynamic) {
    static_assert(sizeof(T) == sizeof(double) * T::SizeAtCompileTime, "trajectory entries must be contiguous");
    return t.empty() || all_within(t.data()->data(), t.size() * T::SizeAtCompileTime, limit);
  } else {
    for (const T& e : t)
      if (!all_within(e.data(), std::size_t(e.size()), limit)) return false;
    return true;
  }
}

/// The message of a solver that stopped on divergence in iteration i (1-based): "diverged at
/// iteration i: <what>; the result is the last finite iterate", or, in the first iteration, the
/// solver's account of the initial iterate it reports instead (`no_iterate`).
inline std::string divergence_message(int iteration, const std::string& what, const char* no_iterate) {
  return "diverged at iteration " + std::to_string(iteration) + ": " + what +
         (iteration == 1 ? std::string(no_iterate) : std::string("; the result is the last finite iterate"));
}

}  // namespace sasc
