#include "sasc/double_pendulum.hpp"

#include <Eigen/LU>  // the closed-form 3x3 inverse
#include <stdexcept>

#include "sasc/rk4.hpp"
#include "sasc/trig.hpp"
#include "sasc/validate.hpp"

// Equations of motion, from the Lagrangian L = T - V with q = (x, theta1, theta2), angles absolute
// and from the upright, the masses at
//   p1 = (x + l1 s1, l1 c1),   p2 = p1 + (l2 s2, l2 c2)      (s1 = sin theta1, c12 = cos(theta1 - theta2))
// Writing a = m1 + m2 (all the mass beyond the first joint),
//   T = 1/2 qdot' M(q) qdot,   V = a g l1 c1 + m2 g l2 c2,
//          [ M + a       a l1 c1          m2 l2 c2        ]
//   M(q) = [ a l1 c1     a l1^2           m2 l1 l2 c12    ]
//          [ m2 l2 c2    m2 l1 l2 c12     m2 l2^2         ]
// and d/dt dL/dqdot - dL/dq = (u, 0, 0) gives M(q) qddot = rhs(q, qdot, u) with
//   rhs = ( u + a l1 s1 w1^2 + m2 l2 s2 w2^2,
//           a g l1 s1 - m2 l1 l2 s12 w2^2,
//           m2 g l2 s2 + m2 l1 l2 s12 w1^2 )                 (w = theta_dot)
// the velocity terms being what is left of Mdot qdot - dT/dq. M(q) is the kinetic energy's matrix,
// symmetric positive definite for every q when all masses and lengths are > 0, so its closed-form
// 3x3 inverse always exists. Differentiating M qddot = rhs:
//   d qddot/dq = M^-1 (d rhs/dq - (dM/dq) qddot),  d qddot/dqdot = M^-1 d rhs/dqdot,  d qddot/du = M^-1 e1.

namespace sasc {

namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using DpState = DoublePendulumCart::State;
using DpMatXX = DoublePendulumCart::MatXX;
using DpMatXU = DoublePendulumCart::MatXU;

/// qddot and, when asked, its derivatives; column 0 of dq is zero (the cart's position enters
/// nothing), as are column 0 of dw (nor does its velocity: there is no friction).
struct Accelerations {
  Vec3 qdd;
  Mat3 dq, dw;
  Vec3 du;
};

template <bool kWithJacobians>
Accelerations accelerations(const DoublePendulumParams& p, const DpState& x, double u) noexcept {
  double s1, c1, s2, c2, s12, c12;
  sin_cos(x(1), s1, c1);
  sin_cos(x(2), s2, c2);
  sin_cos(x(1) - x(2), s12, c12);
  const double w1 = x(4), w2 = x(5);
  const double a = p.m1 + p.m2, al1 = a * p.l1, m2l2 = p.m2 * p.l2, m2l1l2 = m2l2 * p.l1;
  Mat3 Mq;
  Mq << p.M + a, al1 * c1, m2l2 * c2,     //
      al1 * c1, al1 * p.l1, m2l1l2 * c12,  //
      m2l2 * c2, m2l1l2 * c12, m2l2 * p.l2;
  const Vec3 rhs(u + al1 * s1 * w1 * w1 + m2l2 * s2 * w2 * w2,  //
                 al1 * p.g * s1 - m2l1l2 * s12 * w2 * w2,      //
                 m2l2 * p.g * s2 + m2l1l2 * s12 * w1 * w1);
  // One inverse serves qddot and all seven right-hand sides of the Jacobians.
  const Mat3 Minv = Mq.inverse();
  Accelerations r;
  r.qdd = Minv * rhs;
  if (!kWithJacobians) return r;
  const Vec3& q = r.qdd;
  Mat3 G;  // d rhs/dq - (dM/dq) qddot
  G.col(0).setZero();
  G.col(1) << al1 * c1 * w1 * w1 + al1 * s1 * q(1),                                      //
      al1 * p.g * c1 - m2l1l2 * c12 * w2 * w2 + al1 * s1 * q(0) + m2l1l2 * s12 * q(2),  //
      m2l1l2 * c12 * w1 * w1 + m2l1l2 * s12 * q(1);
  G.col(2) << m2l2 * c2 * w2 * w2 + m2l2 * s2 * q(2),  //
      m2l1l2 * c12 * w2 * w2 - m2l1l2 * s12 * q(2),    //
      m2l2 * p.g * c2 - m2l1l2 * c12 * w1 * w1 + m2l2 * s2 * q(0) - m2l1l2 * s12 * q(1);
  Mat3 H;  // d rhs/dqdot
  H << 0.0, 2.0 * al1 * s1 * w1, 2.0 * m2l2 * s2 * w2,  //
      0.0, 0.0, -2.0 * m2l1l2 * s12 * w2,              //
      0.0, 2.0 * m2l1l2 * s12 * w1, 0.0;
  r.dq = Minv * G;
  r.dw = Minv * H;
  r.du = Minv.col(0);
  return r;
}

DpState state_derivative(const DpState& x, const Vec3& qdd) noexcept {
  DpState xdot;
  xdot << x.tail<3>(), qdd;
  return xdot;
}

/// xdot, d xdot/dx and d xdot/du from one evaluation.
void derivatives(const DoublePendulumParams& p, const DpState& x, double u, DpState& xdot, DpMatXX& Jx,
                 DpMatXU& Ju) noexcept {
  const Accelerations r = accelerations<true>(p, x, u);
  xdot = state_derivative(x, r.qdd);
  Jx.topLeftCorner<3, 3>().setZero();
  Jx.topRightCorner<3, 3>().setIdentity();
  Jx.bottomLeftCorner<3, 3>() = r.dq;
  Jx.bottomRightCorner<3, 3>() = r.dw;
  Ju << 0.0, 0.0, 0.0, r.du;
}

}  // namespace

DoublePendulumCart::DoublePendulumCart(const Params& params) : p_(params) {
  require_positive("M", p_.M);
  require_positive("m1", p_.m1);
  require_positive("m2", p_.m2);
  require_positive("l1", p_.l1);
  require_positive("l2", p_.l2);
  require_positive("g", p_.g);
  require_positive("tau", p_.tau);
  if (p_.integrator != Integrator::kEuler && p_.integrator != Integrator::kRk4)
    throw std::invalid_argument("integrator must be euler or rk4, got the value " +
                                std::to_string(static_cast<int>(p_.integrator)));
}

DoublePendulumCart::State DoublePendulumCart::continuous(const State& x, const Control& u) const noexcept {
  return state_derivative(x, accelerations<false>(p_, x, u(0)).qdd);
}

void DoublePendulumCart::continuous_jacobians(const State& x, const Control& u, MatXX& Jx,
                                              MatXU& Ju) const noexcept {
  State xdot;
  derivatives(p_, x, u(0), xdot, Jx, Ju);
}

DoublePendulumCart::State DoublePendulumCart::step(const State& x, const Control& u) const noexcept {
  if (p_.integrator != Integrator::kEuler) return step_rk4(x, u(0));
  return x + p_.tau * state_derivative(x, accelerations<false>(p_, x, u(0)).qdd);
}

void DoublePendulumCart::step_jacobians(const State& x, const Control& u, State& next, MatXX& A,
                                        MatXU& B) const noexcept {
  if (p_.integrator != Integrator::kEuler) return step_jacobians_rk4(x, u(0), next, A, B);
  State xdot;
  MatXX Jx;
  MatXU Ju;
  derivatives(p_, x, u(0), xdot, Jx, Ju);
  next = x + p_.tau * xdot;
  A = MatXX::Identity() + p_.tau * Jx;
  B = p_.tau * Ju;
}

DoublePendulumCart::State DoublePendulumCart::step_rk4(const State& x, double u) const noexcept {
  return rk4_step([&](const State& z) { return state_derivative(z, accelerations<false>(p_, z, u).qdd); }, x, p_.tau);
}

void DoublePendulumCart::step_jacobians_rk4(const State& x, double u, State& next, MatXX& A,
                                            MatXU& B) const noexcept {
  rk4_step_jacobians<MatXX, MatXU>(
      [&](const State& z, State& xdot, MatXX& J, MatXU& Ju) { derivatives(p_, z, u, xdot, J, Ju); }, x, p_.tau, next,
      A, B);
}

double DoublePendulumCart::energy(const State& x) const noexcept {
  double s1, c1, s2, c2, s12, c12;
  sin_cos(x(1), s1, c1);
  sin_cos(x(2), s2, c2);
  sin_cos(x(1) - x(2), s12, c12);
  const double v = x(3), w1 = x(4), w2 = x(5);
  const double a = p_.m1 + p_.m2;
  const double T = 0.5 * (p_.M + a) * v * v + 0.5 * a * p_.l1 * p_.l1 * w1 * w1 +
                   0.5 * p_.m2 * p_.l2 * p_.l2 * w2 * w2 + a * p_.l1 * c1 * v * w1 + p_.m2 * p_.l2 * c2 * v * w2 +
                   p_.m2 * p_.l1 * p_.l2 * c12 * w1 * w2;
  const double V = a * p_.g * p_.l1 * c1 + p_.m2 * p_.g * p_.l2 * c2;
  return T + V;
}

}  // namespace sasc
