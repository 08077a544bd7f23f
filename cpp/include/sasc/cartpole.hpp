#pragma once
/// \file cartpole.hpp
/// The inverted pendulum on a cart, paper eqs. (1)-(20): continuous dynamics, its discretisation
/// (Euler as in eqs. 15-18, or classical RK4), analytic Jacobians and the output map.

#include <cmath>
#include <string>

#include "sasc/instances.hpp"
#include "sasc/model.hpp"
#include "sasc/trig.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// The cart-pole's sizes and types: x = (theta, theta_dot, x_cart, x_cart_dot), eq. (13); one
/// force u; y = (theta, x_cart), eq. (20). The names below are the cart-pole's (its tests, its
/// bindings); the solvers use their Model's own.
using CartPoleTypes = ModelTypes<4, 1, 2>;
inline constexpr int kNx = CartPoleTypes::kNx;
inline constexpr int kNy = CartPoleTypes::kNy;
using State = CartPoleTypes::State;
using Output = CartPoleTypes::Output;
using MatXX = CartPoleTypes::MatXX;
using MatYY = CartPoleTypes::MatYY;
using MatYX = CartPoleTypes::MatYX;
using RowX = CartPoleTypes::MatUX;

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

/// Cart-pole model, a model of model.hpp's concept. Validated once in the constructor; evaluation
/// neither allocates nor throws.
class CartPole : public CartPoleTypes {
 public:
  /// The paper's Table 1 and Table 2 values.
  CartPole() : CartPole(CartPoleParams{}) {}
  /// Throws std::invalid_argument naming the first parameter that is not finite and > 0 (or an
  /// integrator that is not an enumerator). Evaluation can still overflow for huge but finite
  /// states, controls or parameters: the results are then not finite, and callers check them.
  explicit CartPole(const CartPoleParams& params);

  const CartPoleParams& params() const noexcept { return p_; }

  // The model concept (model.hpp).
  static constexpr int nx() noexcept { return kNx; }
  static constexpr int nu() noexcept { return kNu; }
  static constexpr int ny() noexcept { return kNy; }
  std::string name() const { return "cartpole"; }
  std::string parameter_names() const { return "M, m, l, g, tau"; }
  static constexpr bool linear_output() noexcept { return true; }
  static State x_eq() noexcept { return State::Zero(); }  ///< upright, at rest
  static Control u_eq() noexcept { return Control::Zero(); }
  // Forced inline like the double overloads below (the solvers call these): without it GCC left
  // step_pair_jacobians and step_pair out of line in the SASC pass and the Monte Carlo episode.
  SASC_ALWAYS_INLINE State step(const State& x, const Control& u) const noexcept { return step(x, u(0)); }
  SASC_ALWAYS_INLINE void step_jacobians(const State& x, const Control& u, State& next, MatXX& A,
                                         MatXU& B) const noexcept {
    step_jacobians(x, u(0), next, A, B);
  }
  SASC_ALWAYS_INLINE void step_pair(const State& xa, const State& xb, const Control& u, State& fa,
                                    State& fb) const noexcept {
    step_pair(xa, xb, u(0), fa, fb);
  }
  SASC_ALWAYS_INLINE void step_pair_jacobians(const State& xa, const State& xb, const Control& u, State& fa,
                                              State& fb, MatXX& Ab, MatXU& Bb) const noexcept {
    step_pair_jacobians(xa, xb, u(0), fa, fb, Ab, Bb);
  }
  static MatYX output_jacobian(const State&) noexcept { return output_jacobian(); }
  /// Second derivatives for DDP: the Euler map's (euler_curvature); none for RK4.
  bool has_curvature() const noexcept { return p_.integrator == Integrator::kEuler; }
  struct EulerCurvature;
  using Curvature = EulerCurvature;
  /// euler_curvature(x, u): throws std::logic_error unless the integrator is Euler.
  Curvature curvature(const State& x, const Control& u) const;
  /// Qxx += sum_i Vx(i) d2f_i/dx2, Qux += sum_i Vx(i) d2f_i/du dx (Quu: d2f/du2 = 0), from the
  /// curvature at the point.
  void add_curvature(const Curvature& H, const State& Vx, MatXX& Qxx, MatUX& Qux, MatUU& Quu) const noexcept;
  /// Monte Carlo's "fell": |theta| beyond the limit.
  static bool fallen(const State& x, double limit) noexcept { return std::abs(x(0)) > limit; }

  /// Right-hand side of eq. (13).
  State continuous(const State& x, double u) const noexcept;
  /// Jacobians of eq. (13): Jx = d xdot / dx, Ju = d xdot / du.
  void continuous_jacobians(const State& x, double u, MatXX& Jx, State& Ju) const noexcept;

  /// One step of the discrete map f (eq. 14) with the chosen integrator.
  State step(const State& x, double u) const noexcept;
  /// f and its Jacobians A = df/dx, B = df/du at (x, u).
  void step_jacobians(const State& x, double u, State& next, MatXX& A, State& B) const noexcept;
  /// f at two states under the same control: the plant and the estimator's prediction of one time
  /// step. Each result equals step() of it bit for bit; Euler evaluates the pair in SSE2 packets
  /// (one sin_cos and one division pair for both). The outputs may alias the inputs.
  void step_pair(const State& xa, const State& xb, double u, State& fa, State& fb) const noexcept;
  /// f at xa, and f with its Jacobians at xb, under the same control; equal to step(xa) and
  /// step_jacobians(xb) bit for bit. The outputs may alias the inputs.
  void step_pair_jacobians(const State& xa, const State& xb, double u, State& fa, State& fb, MatXX& Ab,
                           State& Bb) const noexcept;

  /// Second derivatives of the Euler map f (eqs. 15-18) at (x, u): only rows 1 and 3 (theta_dot
  /// and x_cart_dot) are curved, and only in theta, theta_dot and u. Entry [0] is row 1, [1] row 3;
  /// d2/du2 and d2/(dtheta_dot du) are zero. Used by the second-order (DDP) backward pass.
  struct EulerCurvature {
    double tt[2], tw[2], ww[2], tu[2];  ///< d2/dtheta2, d2/dtheta dtheta_dot, d2/dtheta_dot2, d2/dtheta du
  };
  /// Throws std::logic_error unless the integrator is Euler.
  EulerCurvature euler_curvature(const State& x, double u) const;

  /// Output map h(x) = (theta, x_cart), eq. (20).
  static Output output(const State& x) noexcept { return Output(x(0), x(2)); }
  /// C = dh/dx, constant for this output map.
  static MatYX output_jacobian() noexcept;

  /// Total energy T + V, eqs. (4)-(5). Conserved by eq. (13) with u = 0.
  double energy(const State& x) const noexcept;

 private:
  State step_rk4(const State& x, double u) const noexcept;
  void step_jacobians_rk4(const State& x, double u, State& next, MatXX& A, State& B) const noexcept;
  CartPoleParams p_;
};

// The Euler evaluation is inline and forced so (defined below): the solvers' loops then schedule
// it with their own work. The profile showed the calls themselves, not just their arithmetic, in
// every hot loop; GCC left them out of line even with link-time optimisation. RK4 stays a call.

namespace detail {

/// The nonzero entries of eq. (13) and of its Jacobians at one point, sharing one sin_cos and the
/// two reciprocal denominators. T is double, or Eigen::Array2d for two points at once (the same
/// operations lane by lane, so each lane equals the scalar evaluation bit for bit).
template <class T>
struct Derivatives {
  T theta_ddot, x_ddot;  ///< rows 1 and 3 of xdot (rows 0 and 2 are the velocities)
  T j10, j11, j30, j31;  ///< the nonzero entries of d xdot / dx besides J(0,1) = J(2,3) = 1
  T b1, b3;              ///< the nonzero entries of d xdot / du
};

template <bool kWithJacobians, class T>
SASC_ALWAYS_INLINE Derivatives<T> evaluate(const CartPoleParams& p, const T& theta, const T& w, double u) noexcept {
  T s, c;
  sin_cos(theta, s, c);
  const T w2 = w * w;
  const double Mm = p.M + p.m, ml = p.m * p.l;
  const T cs = c * s;
  // theta_ddot = N2 / D2, x_ddot = N4 / D4
  const T N2 = u * c - Mm * p.g * s + ml * w2 * cs;
  const T inv_D2 = 1.0 / (ml * c * c - Mm * p.l);
  const T N4 = u + ml * w2 * s - p.m * p.g * cs;
  const T inv_D4 = 1.0 / (Mm - p.m * c * c);
  Derivatives<T> d{};
  d.theta_ddot = N2 * inv_D2;
  d.x_ddot = N4 * inv_D4;
  if (!kWithJacobians) return d;
  const T c2s2 = c * c - s * s;
  const T dN2 = -u * s - Mm * p.g * c + ml * w2 * c2s2;
  const T dD2 = -2.0 * ml * cs;
  const T dN4 = ml * w2 * c - p.m * p.g * c2s2;
  const T dD4 = 2.0 * p.m * cs;
  d.j10 = (dN2 - d.theta_ddot * dD2) * inv_D2;  // quotient rule: (N' D - N D') / D^2
  d.j11 = 2.0 * ml * w * cs * inv_D2;
  d.j30 = (dN4 - d.x_ddot * dD4) * inv_D4;
  d.j31 = 2.0 * ml * w * s * inv_D4;
  d.b1 = c * inv_D2;
  d.b3 = inv_D4;
  return d;
}

template <bool kWithJacobians>
SASC_ALWAYS_INLINE Derivatives<double> evaluate(const CartPoleParams& p, const State& x, double u) noexcept {
  return evaluate<kWithJacobians, double>(p, x(0), x(1), u);
}

/// One Euler step, eqs. (15)-(18), from the accelerations at x.
SASC_ALWAYS_INLINE State euler_next(const State& x, double h, double theta_ddot, double x_ddot) noexcept {
  return State(x(0) + h * x(1), x(1) + h * theta_ddot, x(2) + h * x(3), x(3) + h * x_ddot);
}

/// A = I + h d xdot/dx and B = h d xdot/du of the Euler step, from the nonzero entries.
SASC_ALWAYS_INLINE void euler_jacobians(double h, double j10, double j11, double j30, double j31, double b1, double b3,
                                        MatXX& A, State& B) noexcept {
  A << 1.0, h, 0.0, 0.0,                  //
      h * j10, 1.0 + h * j11, 0.0, 0.0,   //
      0.0, 0.0, 1.0, h,                   //
      h * j30, h * j31, 0.0, 1.0;
  B = State(0.0, h * b1, 0.0, h * b3);
}

}  // namespace detail

inline State CartPole::continuous(const State& x, double u) const noexcept {
  const detail::Derivatives<double> d = detail::evaluate<false>(p_, x, u);
  return State(x(1), d.theta_ddot, x(3), d.x_ddot);
}

inline void CartPole::continuous_jacobians(const State& x, double u, MatXX& Jx, State& Ju) const noexcept {
  const detail::Derivatives<double> d = detail::evaluate<true>(p_, x, u);
  Jx << 0.0, 1.0, 0.0, 0.0,  //
      d.j10, d.j11, 0.0, 0.0,  //
      0.0, 0.0, 0.0, 1.0,      //
      d.j30, d.j31, 0.0, 0.0;
  Ju << 0.0, d.b1, 0.0, d.b3;
}

SASC_ALWAYS_INLINE State CartPole::step(const State& x, double u) const noexcept {
  if (p_.integrator != Integrator::kEuler) return step_rk4(x, u);
  const double h = p_.tau;
  const detail::Derivatives<double> d = detail::evaluate<false>(p_, x, u);
  return detail::euler_next(x, h, d.theta_ddot, d.x_ddot);  // eqs. (15)-(18)
}

SASC_ALWAYS_INLINE void CartPole::step_pair(const State& xa, const State& xb, double u, State& fa,
                                            State& fb) const noexcept {
  if (p_.integrator != Integrator::kEuler) {
    const State a = step_rk4(xa, u), b = step_rk4(xb, u);
    fa = a;
    fb = b;
    return;
  }
  const double h = p_.tau;
  const detail::Derivatives<Eigen::Array2d> d =
      detail::evaluate<false, Eigen::Array2d>(p_, Eigen::Array2d(xa(0), xb(0)), Eigen::Array2d(xa(1), xb(1)), u);
  const State a = detail::euler_next(xa, h, d.theta_ddot(0), d.x_ddot(0));
  const State b = detail::euler_next(xb, h, d.theta_ddot(1), d.x_ddot(1));
  fa = a;
  fb = b;
}

SASC_ALWAYS_INLINE void CartPole::step_pair_jacobians(const State& xa, const State& xb, double u, State& fa,
                                                      State& fb, MatXX& Ab, State& Bb) const noexcept {
  if (p_.integrator != Integrator::kEuler) {
    const State a = step_rk4(xa, u);
    step_jacobians_rk4(xb, u, fb, Ab, Bb);
    fa = a;
    return;
  }
  const double h = p_.tau;
  const detail::Derivatives<Eigen::Array2d> d =
      detail::evaluate<true, Eigen::Array2d>(p_, Eigen::Array2d(xa(0), xb(0)), Eigen::Array2d(xa(1), xb(1)), u);
  const State a = detail::euler_next(xa, h, d.theta_ddot(0), d.x_ddot(0));
  const State b = detail::euler_next(xb, h, d.theta_ddot(1), d.x_ddot(1));
  detail::euler_jacobians(h, d.j10(1), d.j11(1), d.j30(1), d.j31(1), d.b1(1), d.b3(1), Ab, Bb);
  fa = a;
  fb = b;
}

SASC_ALWAYS_INLINE void CartPole::step_jacobians(const State& x, double u, State& next, MatXX& A,
                                                 State& B) const noexcept {
  if (p_.integrator != Integrator::kEuler) return step_jacobians_rk4(x, u, next, A, B);
  const double h = p_.tau;
  const detail::Derivatives<double> d = detail::evaluate<true>(p_, x, u);
  next = detail::euler_next(x, h, d.theta_ddot, d.x_ddot);
  detail::euler_jacobians(h, d.j10, d.j11, d.j30, d.j31, d.b1, d.b3, A, B);
}

}  // namespace sasc

// The solvers for CartPole are compiled in their own units (cmake/sasc_instances.cmake), not here.
SASC_EXTERN_INSTANCES(sasc::CartPole)
