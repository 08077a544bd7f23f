#pragma once
/// \file lqr.hpp
/// Discrete-time LQR at an operating point: the infinite-horizon gain from the discrete algebraic
/// Riccati equation (DARE).

#include "sasc/types.hpp"

namespace sasc {

/// Solution of P = Q + A'PA - A'PB (r + B'PB)^-1 B'PA, with K = (r + B'PB)^-1 B'PA.
/// The stage cost is 0.5 x'Qx + 0.5 r u^2; the paper's L = 0.5 x'Qx + R u^2 has r = 2R.
struct LqrSolution {
  MatXX P = MatXX::Zero();  ///< Riccati solution (cost-to-go 0.5 x'Px)
  RowX K = RowX::Zero();    ///< gain: u = -K x
  int iterations = 0;
  bool converged = false;
};

/// Solves the DARE by Riccati iteration from P = Q until the relative change is below `tol`.
/// Throws std::invalid_argument when r <= 0, Q is not symmetric positive semi-definite, A or B is not
/// finite, tol <= 0 or max_iter is outside [1, kMaxIterations]. `converged` is false when (A, B) is
/// not stabilisable enough for the iteration to settle within `max_iter` or it overflows; P and K
/// are finite either way (K is zero when it overflowed).
LqrSolution solve_dare(const MatXX& A, const State& B, const MatXX& Q, double r, double tol = 1e-14,
                       int max_iter = 100000);

/// Time-varying LQR over a finite horizon N with terminal weight S: gains K(k), u(k) = -K(k) x(k),
/// and cost-to-go matrices P(k), k = 0..N (P(N) = S).
struct FiniteHorizonLqr {
  Trajectory<RowX> K;
  Trajectory<MatXX> P;
};

/// Backward Riccati recursion; throws std::invalid_argument on N < 1, r <= 0 or Q, S not PSD.
FiniteHorizonLqr solve_finite_horizon(const MatXX& A, const State& B, const MatXX& Q, double r, const MatXX& S, int N);

}  // namespace sasc
