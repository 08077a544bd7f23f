#pragma once
/// \file bounds.hpp
/// Box bounds of a problem: on the applied control, u_min <= u(k) <= u_max (an actuator that
/// saturates), and on the state, x_min <= x(k) <= x_max (a track that ends). Infinite entries are
/// no bound; a default-constructed Bounds bounds nothing. iLQR/DDP meets the control bounds exactly
/// (box-constrained DDP); SASC's stabilised variant meets them to ConstraintSettings::tol by an
/// augmented Lagrangian (its open-loop variant by projection); both meet the state bounds by an
/// augmented Lagrangian outer loop (settings.hpp, ConstraintSettings). Every result reports the
/// largest violation of each; the Monte Carlo plant saturates at the control bounds.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "sasc/model.hpp"
#include "sasc/types.hpp"
#include "sasc/validate.hpp"

namespace sasc {

namespace detail {
/// A vector of +-inf for a fixed-size type, empty (filled by Bounds::resize) for a run-time one.
template <class Vec>
Vec unbounded(double sign) {
  if constexpr (Vec::SizeAtCompileTime == Eigen::Dynamic) {
    return Vec();
  } else {
    return Vec::Constant(sign * std::numeric_limits<double>::infinity());
  }
}
}  // namespace detail

template <class Model>
struct Bounds {
  SASC_MODEL_TYPES(Model);
  Control u_min = detail::unbounded<Control>(-1.0);
  Control u_max = detail::unbounded<Control>(1.0);
  State x_min = detail::unbounded<State>(-1.0);
  State x_max = detail::unbounded<State>(1.0);

  /// Fills empty (run-time-sized) bounds with +-inf of the model's sizes; sized ones are kept.
  void resize(int nx, int nu) {
    const double inf = std::numeric_limits<double>::infinity();
    if (u_min.size() == 0) u_min = Control::Constant(nu, -inf);
    if (u_max.size() == 0) u_max = Control::Constant(nu, inf);
    if (x_min.size() == 0) x_min = State::Constant(nx, -inf);
    if (x_max.size() == 0) x_max = State::Constant(nx, inf);
  }

  /// Some control entry has a finite bound.
  bool has_control_bounds() const noexcept { return finite_any(u_min) || finite_any(u_max); }
  /// Some state entry has a finite bound.
  bool has_state_bounds() const noexcept { return finite_any(x_min) || finite_any(x_max); }

  /// u clamped into [u_min, u_max], entry by entry.
  Control clamp(const Control& u) const { return u.cwiseMax(u_min).cwiseMin(u_max); }

  /// max over the entries of max(0, u - u_max, u_min - u) of a flat, time-major control sequence.
  double control_violation(const Eigen::VectorXd& u_flat) const noexcept {
    const Eigen::Index nu = u_min.size();
    double worst = 0.0;
    for (Eigen::Index i = 0; i < u_flat.size(); ++i) {
      const Eigen::Index j = i % nu;
      worst = std::max({worst, u_flat(i) - u_max(j), u_min(j) - u_flat(i)});
    }
    return worst;
  }
  /// The same for the states of a trajectory (every entry, k = 0..N).
  double state_violation(const Trajectory<State>& x) const noexcept {
    double worst = 0.0;
    for (const State& s : x) worst = std::max({worst, (s - x_max).maxCoeff(), (x_min - s).maxCoeff()});
    return worst;
  }

  /// Throws std::invalid_argument naming the bound: sizes nu and nx (empty is unbounded), no NaN,
  /// min < max entry by entry, and x0 inside the state bounds (the first state cannot be moved).
  void validate(int nx, int nu, const State& x0) const {
    if (u_min.size() == 0 || u_max.size() == 0 || x_min.size() == 0 || x_max.size() == 0) {
      Bounds sized = *this;  // a run-time model's empty bounds: none
      sized.resize(nx, nu);
      sized.validate(nx, nu, x0);
      return;
    }
    check_pair("u_min", "u_max", u_min, u_max, nu);
    check_pair("x_min", "x_max", x_min, x_max, nx);
    for (int i = 0; i < nx; ++i)
      if (!(x0(i) >= x_min(i) && x0(i) <= x_max(i)))
        throw std::invalid_argument("x0: entry " + std::to_string(i) + " = " + format_exact(x0(i)) +
                                    " is outside the state bounds [x_min, x_max] = [" + format_exact(x_min(i)) + ", " +
                                    format_exact(x_max(i)) + "]; the initial state must satisfy them");
  }

 private:
  template <class Vec>
  static bool finite_any(const Vec& v) noexcept {
    for (Eigen::Index i = 0; i < v.size(); ++i)
      if (std::isfinite(v(i))) return true;
    return false;
  }
  template <class Vec>
  static void check_pair(const char* lo_name, const char* hi_name, const Vec& lo, const Vec& hi, int n) {
    require_shape(lo_name, lo, n, 1);
    require_shape(hi_name, hi, n, 1);
    for (int i = 0; i < n; ++i) {
      if (std::isnan(lo(i)) || std::isnan(hi(i)))
        throw std::invalid_argument(std::string(std::isnan(lo(i)) ? lo_name : hi_name) + ": entry " +
                                    std::to_string(i) + " is NaN (use -inf or inf for no bound)");
      if (!(lo(i) < hi(i)) || lo(i) == std::numeric_limits<double>::infinity() ||
          hi(i) == -std::numeric_limits<double>::infinity())
        throw std::invalid_argument(std::string(lo_name) + ", " + hi_name + ": entry " + std::to_string(i) +
                                    " must satisfy " + lo_name + " < " + hi_name + " (with " + lo_name +
                                    " < inf and " + hi_name + " > -inf), got [" + format_exact(lo(i)) + ", " +
                                    format_exact(hi(i)) + "]");
    }
  }
};

}  // namespace sasc
