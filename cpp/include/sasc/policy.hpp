#pragma once
/// \file policy.hpp
/// A control policy on the state estimate: u(k) = u_ff(k) + K(k) (xhat(k) - x_ref(k)). It covers
/// every solver's result: LQR (u_ff = 0, K = -K_lqr, x_ref = 0), SASC stabilized (u_ff = v,
/// K = -K_lqr), SASC open loop (u_ff = u, K = 0) and iLQR (u_ff = u_nom, K = K(k), x_ref = x_nom).

#include <Eigen/Core>

#include "sasc/types.hpp"

namespace sasc {

struct AffinePolicy {
  Eigen::VectorXd u_ff;     ///< feedforward, N entries
  Trajectory<RowX> K;       ///< feedback gains, N rows
  Trajectory<State> x_ref;  ///< reference states, N entries

  int horizon() const noexcept { return static_cast<int>(u_ff.size()); }
  double operator()(int k, const State& xhat) const noexcept { return u_ff(k) + K[k].dot(xhat - x_ref[k]); }
  /// Throws std::invalid_argument unless all parts have N entries and are finite.
  void validate(int N) const;
};

}  // namespace sasc
