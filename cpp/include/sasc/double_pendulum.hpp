#pragma once
/// \file double_pendulum.hpp
/// The double inverted pendulum on a cart, a second built-in plant for the model concept
/// (model.hpp): continuous dynamics from the Lagrangian, Euler or RK4 discretisation with analytic
/// Jacobians, and a linear output map (cart position and both angles).

#include <cmath>
#include <string>

#include "sasc/cartpole.hpp"  // Integrator, parse_integrator, integrator_name
#include "sasc/instances.hpp"
#include "sasc/model.hpp"

namespace sasc {

/// Physical parameters and the sampling time. Point masses m1 and m2 at the ends of two massless
/// rods; both angles are absolute, measured from the upright.
struct DoublePendulumParams {
  double M = 0.6;     ///< cart mass [kg] (the cart-pole's)
  double m1 = 0.2;    ///< point mass at the end of the first rod [kg]
  double m2 = 0.2;    ///< point mass at the end of the second rod [kg]
  double l1 = 0.35;   ///< first rod length [m] (the cart-pole's)
  double l2 = 0.35;   ///< second rod length [m]
  double g = 9.81;    ///< gravity [m/s^2]
  /// Sampling time [s]. The upright's fast unstable mode is lambda = 10.3 1/s with these masses
  /// and lengths (the cart-pole's is 6.5): tau = 0.01 gives lambda tau = 0.10, where Euler's growth
  /// per step 1 + lambda tau is within 0.5% of exp(lambda tau) (1.9% at tau = 0.02; the cart-pole's
  /// tau = 0.05 has lambda tau = 0.32 and 4.5%).
  double tau = 0.01;
  Integrator integrator = Integrator::kEuler;
};

/// The defaults above, for callers that want them by name.
inline DoublePendulumParams double_pendulum_defaults() noexcept { return DoublePendulumParams{}; }

/// Double inverted pendulum on a cart: x = (x_cart, theta1, theta2, x_cart_dot, theta1_dot,
/// theta2_dot), u = force on the cart [N], y = (x_cart, theta1, theta2). Validated once in the
/// constructor; evaluation neither allocates nor throws.
class DoublePendulumCart : public ModelTypes<6, 1, 3> {
 public:
  using Params = DoublePendulumParams;  ///< the parameter struct
  /// h(x) = C x with C constant (the concept's flag, in both spellings).
  static constexpr bool kLinearOutput = true;
  /// Same as kLinearOutput.
  static constexpr bool linear_output() noexcept { return true; }

  /// Throws std::invalid_argument naming the first parameter that is not finite and > 0 (or an
  /// integrator that is not an enumerator).
  explicit DoublePendulumCart(const Params& params = Params{});

  /// The validated parameters.
  const Params& params() const noexcept { return p_; }
  /// State dimension, 6.
  static constexpr int nx() noexcept { return kNx; }
  /// Control dimension, 1.
  static constexpr int nu() noexcept { return kNu; }
  /// Output dimension, 3.
  static constexpr int ny() noexcept { return kNy; }
  /// "double_pendulum", for messages.
  std::string name() const { return "double_pendulum"; }
  std::string parameter_names() const { return "M, m1, m2, l1, l2, g, tau"; }

  /// xdot = (qdot, qddot) with qddot = M(q)^-1 rhs(q, qdot, u) (the derivation is in the .cpp).
  State continuous(const State& x, const Control& u) const noexcept;
  /// Jx = d xdot / dx and Ju = d xdot / du, analytic.
  void continuous_jacobians(const State& x, const Control& u, MatXX& Jx, MatXU& Ju) const noexcept;

  /// One step of the discrete map: x + tau f(x, u) (Euler) or classical RK4.
  State step(const State& x, const Control& u) const noexcept;
  /// The step and its Jacobians A = d next / dx, B = d next / du (RK4's by the chain rule through
  /// the stages). `next` equals step(x, u) bit for bit.
  void step_jacobians(const State& x, const Control& u, State& next, MatXX& A, MatXU& B) const noexcept;

  /// y = (x_cart, theta1, theta2).
  Output output(const State& x) const noexcept { return x.head<3>(); }
  /// C = dh/dx = [I 0], constant.
  MatYX output_jacobian(const State& /*x*/ = State::Zero()) const noexcept {
    MatYX C = MatYX::Zero();
    C.leftCols<3>().setIdentity();
    return C;
  }

  /// Upright and at rest.
  State x_eq() const noexcept { return State::Zero(); }
  /// No force holds the upright.
  Control u_eq() const noexcept { return Control::Zero(); }
  /// Either rod beyond `limit` [rad] from the upright.
  bool fallen(const State& x, double limit) const noexcept {
    return std::abs(x(1)) > limit || std::abs(x(2)) > limit;
  }

  /// Total energy T + V (V = 0 at the pivot height). Conserved by continuous() with u = 0; its rate
  /// is u x_cart_dot otherwise.
  double energy(const State& x) const noexcept;

 private:
  State step_rk4(const State& x, double u) const noexcept;
  void step_jacobians_rk4(const State& x, double u, State& next, MatXX& A, MatXU& B) const noexcept;
  Params p_;
};

}  // namespace sasc

// The solvers for DoublePendulumCart are compiled in their own units (cmake/sasc_instances.cmake), not here.
SASC_EXTERN_INSTANCES(sasc::DoublePendulumCart)
