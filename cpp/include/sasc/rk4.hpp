#pragma once
/// \file rk4.hpp
/// One classical Runge-Kutta step of a model's continuous dynamics, and the same step with its
/// Jacobians by the chain rule through the stages; the built-in models' RK4 integrators.

namespace sasc {

/// x + h/6 (k1 + 2 k2 + 2 k3 + k4) for xdot = rhs(x) (the control held over the step).
template <class State, class Rhs>
State rk4_step(const Rhs& rhs, const State& x, double h) {
  const State k1 = rhs(x);
  const State k2 = rhs(State(x + 0.5 * h * k1));
  const State k3 = rhs(State(x + 0.5 * h * k2));
  const State k4 = rhs(State(x + h * k3));
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

/// The RK4 step with A = d next/dx and B = d next/du: dk_i = J_i (I + c_i h dk_{i-1}) and likewise
/// for u. `derivatives(x, xdot, J, Ju)` writes the right-hand side and its Jacobians at x.
template <class MatXX, class MatXU, class State, class Derivatives>
void rk4_step_jacobians(const Derivatives& derivatives, const State& x, double h, State& next, MatXX& A, MatXU& B) {
  const MatXX I = MatXX::Identity();
  MatXX J;
  MatXU Jb;
  State k1, k2, k3, k4;
  derivatives(x, k1, J, Jb);
  const MatXX K1x = J;
  const MatXU K1u = Jb;
  derivatives(State(x + 0.5 * h * k1), k2, J, Jb);
  const MatXX K2x = J * (I + 0.5 * h * K1x);
  const MatXU K2u = J * (0.5 * h * K1u) + Jb;
  derivatives(State(x + 0.5 * h * k2), k3, J, Jb);
  const MatXX K3x = J * (I + 0.5 * h * K2x);
  const MatXU K3u = J * (0.5 * h * K2u) + Jb;
  derivatives(State(x + h * k3), k4, J, Jb);
  const MatXX K4x = J * (I + h * K3x);
  const MatXU K4u = J * (h * K3u) + Jb;
  next = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  A = I + (h / 6.0) * (K1x + 2.0 * K2x + 2.0 * K3x + K4x);
  B = (h / 6.0) * (K1u + 2.0 * K2u + 2.0 * K3u + K4u);
}

}  // namespace sasc
