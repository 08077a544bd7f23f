#include "sasc/cartpole.hpp"

#include <cmath>
#include <stdexcept>

#include "sasc/validate.hpp"

namespace sasc {

Integrator parse_integrator(const std::string& name) {
  if (name == "euler") return Integrator::kEuler;
  if (name == "rk4") return Integrator::kRk4;
  throw std::invalid_argument("integrator must be 'euler' or 'rk4', got '" + name + "'");
}

const char* integrator_name(Integrator integrator) {
  return integrator == Integrator::kEuler ? "euler" : "rk4";
}

CartPole::CartPole(const CartPoleParams& params) : p_(params) {
  require_positive("M", p_.M);
  require_positive("m", p_.m);
  require_positive("l", p_.l);
  require_positive("g", p_.g);
  require_positive("tau", p_.tau);
  if (p_.integrator != Integrator::kEuler && p_.integrator != Integrator::kRk4)
    throw std::invalid_argument("integrator must be euler or rk4, got the value " +
                                std::to_string(static_cast<int>(p_.integrator)));
}

namespace {

/// Eq. (13) and, when Jx is not null, its Jacobians, sharing one sincos and the two reciprocal
/// denominators (the profile showed the separate evaluations' transcendental calls and divisions
/// dominating a pass).
inline void evaluate(const CartPoleParams& p, const State& x, double u, State& xdot, MatXX* Jx, State* Ju) noexcept {
  const double s = std::sin(x(0)), c = std::cos(x(0)), w = x(1), w2 = w * w;
  const double Mm = p.M + p.m, ml = p.m * p.l, cs = c * s;
  // theta_ddot = N2 / D2, x_ddot = N4 / D4
  const double N2 = u * c - Mm * p.g * s + ml * w2 * cs;
  const double inv_D2 = 1.0 / (ml * c * c - Mm * p.l);
  const double N4 = u + ml * w2 * s - p.m * p.g * cs;
  const double inv_D4 = 1.0 / (Mm - p.m * c * c);
  const double a2 = N2 * inv_D2, a4 = N4 * inv_D4;
  xdot << w, a2, x(3), a4;
  if (!Jx) return;
  const double c2s2 = c * c - s * s;
  const double dN2 = -u * s - Mm * p.g * c + ml * w2 * c2s2;
  const double dD2 = -2.0 * ml * cs;
  const double dN4 = ml * w2 * c - p.m * p.g * c2s2;
  const double dD4 = 2.0 * p.m * cs;
  MatXX& J = *Jx;
  J.setZero();
  J(0, 1) = 1.0;
  J(1, 0) = (dN2 - a2 * dD2) * inv_D2;  // quotient rule: (N' D - N D') / D^2
  J(1, 1) = 2.0 * ml * w * cs * inv_D2;
  J(2, 3) = 1.0;
  J(3, 0) = (dN4 - a4 * dD4) * inv_D4;
  J(3, 1) = 2.0 * ml * w * s * inv_D4;
  *Ju << 0.0, c * inv_D2, 0.0, inv_D4;
}

}  // namespace

State CartPole::continuous(const State& x, double u) const noexcept {
  State xdot;
  evaluate(p_, x, u, xdot, nullptr, nullptr);
  return xdot;
}

void CartPole::continuous_jacobians(const State& x, double u, MatXX& Jx, State& Ju) const noexcept {
  State xdot;
  evaluate(p_, x, u, xdot, &Jx, &Ju);
}

State CartPole::step(const State& x, double u) const noexcept {
  const double h = p_.tau;
  if (p_.integrator == Integrator::kEuler) return x + h * continuous(x, u);  // eqs. (15)-(18)
  const State k1 = continuous(x, u);
  const State k2 = continuous(x + 0.5 * h * k1, u);
  const State k3 = continuous(x + 0.5 * h * k2, u);
  const State k4 = continuous(x + h * k3, u);
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

void CartPole::step_jacobians(const State& x, double u, State& next, MatXX& A, State& B) const noexcept {
  const double h = p_.tau;
  State k1, Jb;
  MatXX J;
  evaluate(p_, x, u, k1, &J, &Jb);
  if (p_.integrator == Integrator::kEuler) {
    next = x + h * k1;
    A = MatXX::Identity() + h * J;
    B = h * Jb;
    return;
  }
  // RK4 by the chain rule through the stages: dk_i = J_i (I + c_i h dk_{i-1}) and likewise for u.
  const MatXX I = MatXX::Identity();
  const MatXX K1x = J;
  const State K1u = Jb;
  State k2, k3, k4;
  evaluate(p_, x + 0.5 * h * k1, u, k2, &J, &Jb);
  const MatXX K2x = J * (I + 0.5 * h * K1x);
  const State K2u = J * (0.5 * h * K1u) + Jb;
  evaluate(p_, x + 0.5 * h * k2, u, k3, &J, &Jb);
  const MatXX K3x = J * (I + 0.5 * h * K2x);
  const State K3u = J * (0.5 * h * K2u) + Jb;
  evaluate(p_, x + h * k3, u, k4, &J, &Jb);
  const MatXX K4x = J * (I + h * K3x);
  const State K4u = J * (h * K3u) + Jb;
  next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  A = I + (h / 6.0) * (K1x + 2.0 * K2x + 2.0 * K3x + K4x);
  B = (h / 6.0) * (K1u + 2.0 * K2u + 2.0 * K3u + K4u);
}

MatYX CartPole::output_jacobian() noexcept {
  MatYX C = MatYX::Zero();
  C(0, 0) = 1.0;
  C(1, 2) = 1.0;
  return C;
}

double CartPole::energy(const State& x) const noexcept {
  const double Mm = p_.M + p_.m, ml = p_.m * p_.l;
  const double T = 0.5 * Mm * x(3) * x(3) + 0.5 * ml * p_.l * x(1) * x(1) + ml * x(1) * x(3) * std::cos(x(0));
  const double V = p_.m * p_.g * p_.l * std::cos(x(0));
  return T + V;
}

}  // namespace sasc
