#pragma once
/// \file lqr.hpp
/// Discrete-time LQR at an operating point: the infinite-horizon gain from the discrete algebraic
/// Riccati equation (DARE), the finite-horizon recursion, and the equilibrium LQR of a model (the
/// gain the stabilised SASC variant and iLQR's initial policy use).

#include <string>

#include "sasc/model.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// Solution of P = Q + A'PA - A'PB (r + B'PB)^-1 B'PA, with K = (r + B'PB)^-1 B'PA. The stage cost
/// is 0.5 x'Qx + 0.5 u'ru; the paper's L = 0.5 x'Qx + u'Ru has r = 2R.
template <class Model>
struct LqrSolution {
  SASC_MODEL_TYPES(Model);
  MatXX P;  ///< Riccati solution (cost-to-go 0.5 x'Px)
  MatUX K;  ///< gain (nu, nx), applied as u = -K x (about an operating point: u = u_eq - K (x - x_eq))
  int iterations = 0;
  bool converged = false;
};

/// Solves the DARE by Riccati iteration from P = Q until the relative change is below `tol`.
/// Throws std::invalid_argument when r is not symmetric positive definite, Q is not symmetric
/// positive semi-definite, A or B is not finite or of the model's shape, tol <= 0 or max_iter is
/// outside [1, kMaxIterations]. `converged` is false when (A, B) is not stabilisable enough for the
/// iteration to settle within `max_iter` or it overflows; P and K are finite either way (K is zero
/// when it overflowed).
template <class Model>
LqrSolution<Model> solve_dare(const typename Model::MatXX& A, const typename Model::MatXU& B,
                              const typename Model::MatXX& Q, const typename Model::MatUU& r, double tol = 1e-14,
                              int max_iter = 100000);

/// Time-varying LQR over a finite horizon N with terminal weight S: gains K(k), u(k) = -K(k) x(k),
/// and cost-to-go matrices P(k), k = 0..N (P(N) = S).
template <class Model>
struct FiniteHorizonLqr {
  /// Gains, N matrices (nu, nx), applied as u(k) = -K(k) x(k) (about an operating point:
  /// u(k) = u_eq - K(k) (x(k) - x_eq)).
  Trajectory<typename Model::MatUX> K;
  Trajectory<typename Model::MatXX> P;
};

/// Backward Riccati recursion; throws std::invalid_argument on N < 1, r not positive definite or
/// Q, S not PSD.
template <class Model>
FiniteHorizonLqr<Model> solve_finite_horizon(const typename Model::MatXX& A, const typename Model::MatXU& B,
                                             const typename Model::MatXX& Q, const typename Model::MatUU& r,
                                             const typename Model::MatXX& S, int N);

/// The DARE of `model` linearised at its equilibrium (x_eq, u_eq), with Q and r = 2R. Throws
/// std::invalid_argument naming the model's parameters when its Jacobians there are not finite.
/// With `require_converged`, also when the iteration did not converge (naming Q, R).
template <class Model>
LqrSolution<Model> equilibrium_lqr(const Model& model, const typename Model::MatXX& Q, const typename Model::MatUU& R,
                                   bool require_converged);

}  // namespace sasc
