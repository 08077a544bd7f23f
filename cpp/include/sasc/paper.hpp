#pragma once
/// \file paper.hpp
/// The paper's example: the cart-pole of Table 1 with the estimation and control values of Table 2,
/// plus the choices the paper leaves open (G = I, S = Q here; the Python layer's default S is the
/// Riccati solution, S = None).

#include "sasc/cartpole.hpp"
#include "sasc/problem.hpp"

namespace sasc {

/// Tables 1-2: x0bar = (0.01, 0, -1, 0), N = 100, Q = diag(10, 1, 100, 1), R = 0.1, S = Q, the
/// noise of Table 2 (NoiseParams' defaults), the model with `params` (Table 1 by default).
inline SascProblem<CartPole> paper_problem(const CartPoleParams& params = {}) {
  SascProblem<CartPole> p;
  p.model = CartPole(params);
  p.x0bar = State(0.01, 0.0, -1.0, 0.0);
  p.N = 100;
  p.Q = Eigen::Vector4d(10.0, 1.0, 100.0, 1.0).asDiagonal();
  p.R(0, 0) = 0.1;
  p.S = p.Q;
  return p;
}

}  // namespace sasc
