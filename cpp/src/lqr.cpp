#include "sasc/lqr.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "sasc/validate.hpp"

namespace sasc {

LqrSolution solve_dare(const MatXX& A, const State& B, const MatXX& Q, double r, double tol, int max_iter) {
  require_positive("r", r);
  require_covariance("Q", Q, kNx, false);
  require_finite("A", A);
  require_finite("B", B);
  require_positive("tol", tol);
  require_iterations("max_iter", max_iter);
  LqrSolution sol;
  MatXX P = Q;
  for (int it = 1; it <= max_iter; ++it) {
    const State PB = P * B;
    const double s = r + B.dot(PB);
    const RowX K = (PB.transpose() * A) / s;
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
  const State PB = P * B;
  sol.K = (PB.transpose() * A) / (r + B.dot(PB));
  if (!sol.K.allFinite()) {  // overflow in the gain: report it as not converged, never as NaN
    sol.K.setZero();
    sol.converged = false;
  }
  return sol;
}

FiniteHorizonLqr solve_finite_horizon(const MatXX& A, const State& B, const MatXX& Q, double r, const MatXX& S,
                                      int N) {
  if (N < 1) throw std::invalid_argument("N must be >= 1, got " + std::to_string(N));
  require_positive("r", r);
  require_covariance("Q", Q, kNx, false);
  require_covariance("S", S, kNx, false);
  require_finite("A", A);
  require_finite("B", B);
  FiniteHorizonLqr out;
  out.K.assign(N, RowX::Zero());
  out.P.assign(N + 1, MatXX::Zero());
  out.P[N] = S;
  for (int k = N - 1; k >= 0; --k) {
    const MatXX& P = out.P[k + 1];
    const State PB = P * B;
    const RowX K = (PB.transpose() * A) / (r + B.dot(PB));
    const MatXX Acl = A - B * K;
    out.K[k] = K;
    out.P[k] = Q + r * K.transpose() * K + Acl.transpose() * P * Acl;  // Joseph form
  }
  return out;
}

}  // namespace sasc
