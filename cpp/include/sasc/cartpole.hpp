#pragma once
/// \file cartpole.hpp
/// The inverted pendulum on a cart, paper eqs. (1)-(20): continuous dynamics, its discretisation
/// (Euler as in eqs. 15-18, or classical RK4), analytic Jacobians and the output map.

#include <string>

#include "sasc/types.hpp"

namespace sasc {

enum class Integrator { kEuler, kRk4 };

/// Parses "euler" / "rk4"; throws std::invalid_argument naming `integrator` otherwise.
Integrator parse_integrator(const std::string& name);
const char* integrator_name(Integrator integrator);

/// Physical parameters (paper Table 1) and the sampling time tau (Table 2).
struct CartPoleParams {
  double M = 0.6;     ///< cart mass [kg]
  double m = 0.3;     ///< pendulum point mass [kg]
  double l = 0.35;    ///< rod length [m]
  double g = 9.81;    ///< gravity [m/s^2]
  double tau = 0.05;  ///< sampling time [s]
  Integrator integrator = Integrator::kEuler;
};

/// Cart-pole model. Validated once in the constructor; evaluation neither allocates nor throws.
class CartPole {
 public:
  /// Throws std::invalid_argument naming the first parameter that is not finite and > 0 (or an
  /// integrator that is not an enumerator). Evaluation can still overflow for huge but finite
  /// states, controls or parameters: the results are then not finite, and callers check them.
  explicit CartPole(const CartPoleParams& params);

  const CartPoleParams& params() const noexcept { return p_; }

  /// Right-hand side of eq. (13).
  State continuous(const State& x, double u) const noexcept;
  /// Jacobians of eq. (13): Jx = d xdot / dx, Ju = d xdot / du.
  void continuous_jacobians(const State& x, double u, MatXX& Jx, State& Ju) const noexcept;

  /// One step of the discrete map f (eq. 14) with the chosen integrator.
  State step(const State& x, double u) const noexcept;
  /// f and its Jacobians A = df/dx, B = df/du at (x, u).
  void step_jacobians(const State& x, double u, State& next, MatXX& A, State& B) const noexcept;

  /// Output map h(x) = (theta, x_cart), eq. (20).
  static Output output(const State& x) noexcept { return Output(x(0), x(2)); }
  /// C = dh/dx, constant for this output map.
  static MatYX output_jacobian() noexcept;

  /// Total energy T + V, eqs. (4)-(5). Conserved by eq. (13) with u = 0.
  double energy(const State& x) const noexcept;

 private:
  CartPoleParams p_;
};

}  // namespace sasc
