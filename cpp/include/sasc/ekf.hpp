#pragma once
/// \file ekf.hpp
/// Extended Kalman filter for the stochastic system (21)-(22), a baseline beside the SA estimator
/// of eqs. (29)-(32). With a LinearModel it is the plain Kalman filter.

#include "sasc/noise.hpp"
#include "sasc/types.hpp"

namespace sasc {

class Ekf {
 public:
  /// Q_proc = G Q_w G' (process noise in state coordinates); M0, R_eta as in the paper.
  Ekf(const MatXX& M0, const MatXX& Q_proc, const MatYY& R_eta);

  /// Starts from the prior x(0) ~ N(x0bar, M0) and updates with y(0); returns xhat(0).
  State start(const State& x0bar, const Output& y0) noexcept;
  /// Starts from the prior x(0) ~ N(x0bar, M0) without a measurement: xhat(0) = x0bar, P = M0
  /// (the boundary condition xhat(0) = x0bar of eq. 40); returns xhat(0).
  State start_at(const State& x0bar) noexcept;
  /// Predicts through the model from the current estimate under u, then updates with y.
  template <class Model>
  State step(const Model& model, double u, const Output& y) noexcept {
    State next, B;
    MatXX A;
    model.step_jacobians(xhat_, u, next, A, B);
    return step(A, next, y);
  }
  /// The same step when the caller already has the prediction f(xhat, u) and A = df/dx at
  /// (xhat, u), the current estimate and its control (the SASC state sweep of eq. 37 forms both).
  State step(const MatXX& A, const State& prediction, const Output& y) noexcept {
    P_ = A * P_ * A.transpose() + Qp_;
    return update(prediction, y);
  }
  const MatXX& covariance() const noexcept { return P_; }
  const State& estimate() const noexcept { return xhat_; }

 private:
  State update(const State& prior, const Output& y) noexcept;
  MatXX M0_, Qp_, P_;
  MatYY R_;
  State xhat_ = State::Zero();
};

}  // namespace sasc
