#pragma once
// A plant of your own in C++: a pendulum on a motor shaft, swung to its upright position and held
// there. One header is the whole model (the concept of sasc/model.hpp); pendulum.cpp solves a
// problem with SASC and with iLQR, and the solvers are compiled for it in units of their own.
//
// State x = (phi, omega): the angle from the upright [rad] and its rate [rad/s]; control u: the
// motor torque [N m]; output y = phi (an encoder). Dynamics: m l^2 phi'' = m g l sin(phi) - b omega + u,
// Euler-discretised with step tau.

#include <cmath>
#include <string>

#include "sasc/instances.hpp"
#include "sasc/model.hpp"

struct MotorPendulum : sasc::ModelTypes<2, 1, 1> {
  double m = 0.5, l = 0.3, g = 9.81, b = 0.02, tau = 0.02;

  static constexpr int nx() { return 2; }
  static constexpr int nu() { return 1; }
  static constexpr int ny() { return 1; }
  std::string name() const { return "motor_pendulum"; }
  static constexpr bool linear_output() { return true; }
  State x_eq() const { return State::Zero(); }
  Control u_eq() const { return Control::Zero(); }

  State step(const State& x, const Control& u) const {
    const double I = m * l * l;
    const double alpha = (m * g * l * std::sin(x(0)) - b * x(1) + u(0)) / I;
    return State(x(0) + tau * x(1), x(1) + tau * alpha);
  }
  void step_jacobians(const State& x, const Control& u, State& next, MatXX& A, MatXU& B) const {
    const double I = m * l * l;
    next = step(x, u);
    A << 1.0, tau, tau * m * g * l * std::cos(x(0)) / I, 1.0 - tau * b / I;
    B << 0.0, tau / I;
  }
  Output output(const State& x) const {
    Output y;
    y(0) = x(0);
    return y;
  }
  MatYX output_jacobian(const State&) const { return MatYX(1.0, 0.0); }
};

// The solvers for MotorPendulum are compiled in their own units (sasc_add_instances), not in each
// unit that includes this header.
SASC_EXTERN_INSTANCES(MotorPendulum)
