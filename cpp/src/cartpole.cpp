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

State CartPole::continuous(const State& x, double u) const noexcept {
  const double s = std::sin(x(0)), c = std::cos(x(0)), w2 = x(1) * x(1);
  const double Mm = p_.M + p_.m, ml = p_.m * p_.l;
  State xdot;
  xdot(0) = x(1);
  xdot(1) = (u * c - Mm * p_.g * s + ml * w2 * c * s) / (ml * c * c - Mm * p_.l);
  xdot(2) = x(3);
  xdot(3) = (u + ml * w2 * s - p_.m * p_.g * c * s) / (Mm - p_.m * c * c);
  return xdot;
}

void CartPole::continuous_jacobians(const State& x, double u, MatXX& Jx, State& Ju) const noexcept {
  const double s = std::sin(x(0)), c = std::cos(x(0)), w = x(1), w2 = w * w;
  const double Mm = p_.M + p_.m, ml = p_.m * p_.l, c2s2 = c * c - s * s;
  // theta_ddot = N2 / D2
  const double N2 = u * c - Mm * p_.g * s + ml * w2 * c * s;
  const double D2 = ml * c * c - Mm * p_.l;
  const double dN2 = -u * s - Mm * p_.g * c + ml * w2 * c2s2;
  const double dD2 = -2.0 * ml * c * s;
  // x_ddot = N4 / D4
  const double N4 = u + ml * w2 * s - p_.m * p_.g * c * s;
  const double D4 = Mm - p_.m * c * c;
  const double dN4 = ml * w2 * c - p_.m * p_.g * c2s2;
  const double dD4 = 2.0 * p_.m * c * s;
  Jx.setZero();
  Jx(0, 1) = 1.0;
  Jx(1, 0) = (dN2 * D2 - N2 * dD2) / (D2 * D2);
  Jx(1, 1) = 2.0 * ml * w * c * s / D2;
  Jx(2, 3) = 1.0;
  Jx(3, 0) = (dN4 * D4 - N4 * dD4) / (D4 * D4);
  Jx(3, 1) = 2.0 * ml * w * s / D4;
  Ju << 0.0, c / D2, 0.0, 1.0 / D4;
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
  MatXX J;
  State Jb;
  if (p_.integrator == Integrator::kEuler) {
    continuous_jacobians(x, u, J, Jb);
    next = x + h * continuous(x, u);
    A = MatXX::Identity() + h * J;
    B = h * Jb;
    return;
  }
  // RK4 by the chain rule through the stages: dk_i = J_i (I + c_i h dk_{i-1}) and likewise for u.
  const MatXX I = MatXX::Identity();
  const State k1 = continuous(x, u);
  continuous_jacobians(x, u, J, Jb);
  const MatXX K1x = J;
  const State K1u = Jb;
  const State x2 = x + 0.5 * h * k1;
  const State k2 = continuous(x2, u);
  continuous_jacobians(x2, u, J, Jb);
  const MatXX K2x = J * (I + 0.5 * h * K1x);
  const State K2u = J * (0.5 * h * K1u) + Jb;
  const State x3 = x + 0.5 * h * k2;
  const State k3 = continuous(x3, u);
  continuous_jacobians(x3, u, J, Jb);
  const MatXX K3x = J * (I + 0.5 * h * K2x);
  const State K3u = J * (0.5 * h * K2u) + Jb;
  const State x4 = x + h * k3;
  const State k4 = continuous(x4, u);
  continuous_jacobians(x4, u, J, Jb);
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
