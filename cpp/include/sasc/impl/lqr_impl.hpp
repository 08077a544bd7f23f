#pragma once
// Definitions of lqr.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <Eigen/Cholesky>
#include <algorithm>
#include <stdexcept>
#include <string>

#include "sasc/lqr.hpp"
#include "sasc/validate.hpp"

namespace sasc {

namespace detail {
/// A (nx, nx) and B (nx, nu) finite, r positive (definite), Q PSD; std::invalid_argument naming them.
template <class Model>
void check_lqr_inputs(const typename Model::MatXX& A, const typename Model::MatXU& B, const typename Model::MatXX& Q,
                      const typename Model::MatUU& r) {
  const Eigen::Index nx = A.rows(), nu = B.cols();
  require_shape("A", A, nx, nx);
  require_shape("B", B, nx, nu);
  if (nu == 1)
    require_positive("r", r(0, 0));
  else
    require_covariance("r", r, nu, true);
  require_covariance("Q", Q, nx, false);
  require_finite("A", A);
  require_finite("B", B);
}

/// (r + B'PB)^-1 B'PA for the gain, from PB = P B (the Riccati update needs PB too: formed once).
/// One input: a division, as the scalar formula was written.
template <class Model>
SASC_ALWAYS_INLINE typename Model::MatUX lqr_gain(const typename Model::MatXU& PB, const typename Model::MatXU& B,
                                                  const typename Model::MatXX& A, const typename Model::MatUU& r) {
  if constexpr (Model::kNu == 1) {
    return (PB.transpose() * A) / (r(0, 0) + B.col(0).dot(PB.col(0)));
  } else {
    typename Model::MatUU s = r;
    s.noalias() += B.transpose() * PB;
    return s.ldlt().solve(PB.transpose() * A);
  }
}
}  // namespace detail

template <class Model>
LqrSolution<Model> solve_dare(const typename Model::MatXX& A, const typename Model::MatXU& B,
                              const typename Model::MatXX& Q, const typename Model::MatUU& r, double tol,
                              int max_iter) {
  SASC_MODEL_TYPES(Model);
  detail::check_lqr_inputs<Model>(A, B, Q, r);
  require_positive("tol", tol);
  require_iterations("max_iter", max_iter);
  LqrSolution<Model> sol;
  MatXX P = Q;
  for (int it = 1; it <= max_iter; ++it) {
    const MatXU PB = P * B;
    const MatUX K = detail::lqr_gain<Model>(PB, B, A, r);
    MatXX Pn = Q + A.transpose() * P * A - (A.transpose() * PB) * K;
    Pn = 0.5 * (Pn + Pn.transpose());
    if (!Pn.allFinite()) break;
    const double change = (Pn - P).cwiseAbs().maxCoeff();
    P = Pn;
    sol.iterations = it;
    if (change <= tol * std::max(1.0, P.cwiseAbs().maxCoeff())) {
      sol.converged = true;
      break;
    }
  }
  sol.P = P;
  const MatXU PB = P * B;
  sol.K = detail::lqr_gain<Model>(PB, B, A, r);
  if (!sol.K.allFinite()) {  // overflow in the gain: report it as not converged, never as NaN
    sol.K.setZero();
    sol.converged = false;
  }
  return sol;
}

template <class Model>
FiniteHorizonLqr<Model> solve_finite_horizon(const typename Model::MatXX& A, const typename Model::MatXU& B,
                                             const typename Model::MatXX& Q, const typename Model::MatUU& r,
                                             const typename Model::MatXX& S, int N) {
  SASC_MODEL_TYPES(Model);
  if (N < 1) throw std::invalid_argument("N must be >= 1, got " + std::to_string(N));
  detail::check_lqr_inputs<Model>(A, B, Q, r);
  const Eigen::Index nx = A.rows(), nu = B.cols();
  require_covariance("S", S, nx, false);
  FiniteHorizonLqr<Model> out;
  out.K.assign(N, MatUX::Zero(nu, nx));
  out.P.assign(N + 1, MatXX::Zero(nx, nx));
  out.P[N] = S;
  for (int k = N - 1; k >= 0; --k) {
    const MatXX& P = out.P[k + 1];
    const MatXU PB = P * B;
    const MatUX K = detail::lqr_gain<Model>(PB, B, A, r);
    const MatXX Acl = A - B * K;
    out.K[k] = K;
    out.P[k] = Q + K.transpose() * r * K + Acl.transpose() * P * Acl;  // Joseph form
  }
  return out;
}

template <class Model>
LqrSolution<Model> equilibrium_lqr(const Model& model, const typename Model::MatXX& Q, const typename Model::MatUU& R,
                                   bool require_converged) {
  SASC_MODEL_TYPES(Model);
  State next = sized<State>(model.nx());
  MatXX A = sized<MatXX>(model.nx(), model.nx());
  MatXU B = sized<MatXU>(model.nx(), model.nu());
  model.step_jacobians(model.x_eq(), model.u_eq(), next, A, B);
  if (!A.allFinite() || !B.allFinite())
    throw std::invalid_argument(model_parameter_names(model) +
                                ": the model's Jacobians at its equilibrium are not finite in double precision");
  const MatUU r = 2.0 * R;
  LqrSolution<Model> sol = solve_dare<Model>(A, B, Q, r);
  if (require_converged && (!sol.converged || !sol.K.allFinite()))
    throw std::invalid_argument("Q, R, " + model_parameter_names(model) + ": the Riccati equation at the " +
                                model.name() +
                                " model's equilibrium did not converge for this model and Q, R (a time step too "
                                "large for the plant can make its discretisation impossible to stabilise)");
  return sol;
}

}  // namespace sasc
