#pragma once
/// \file ekf.hpp
/// Extended Kalman filter for the stochastic system (21)-(22), a baseline beside the SA estimator
/// of eqs. (29)-(32). With a linear model it is the plain Kalman filter.

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "sasc/model.hpp"
#include "sasc/types.hpp"
#include "sasc/validate.hpp"

namespace sasc {

template <class Model>
class Ekf {
 public:
  SASC_MODEL_TYPES(Model);
  /// Q_proc = G Q_w G' (process noise in state coordinates); M0, R_eta as in the paper, of the
  /// model's sizes. Holds a copy of the model (f, h and their Jacobians).
  Ekf(const Model& model, const MatXX& M0, const MatXX& Q_proc, const MatYY& R_eta)
      : model_(model), M0_(M0), Qp_(Q_proc), R_(R_eta) {
    require_covariance("M0", M0_, model.nx(), true);
    require_covariance("G Q_w G'", Qp_, model.nx(), false);
    require_covariance("R_eta", R_, model.ny(), true);
    P_ = M0_;
    xhat_ = State::Zero(model.nx());
  }

  /// Starts from the prior x(0) ~ N(x0bar, M0) and updates with y(0); returns xhat(0).
  State start(const State& x0bar, const Output& y0) {
    P_ = M0_;
    return update(x0bar, y0);
  }
  /// Starts from the prior x(0) ~ N(x0bar, M0) without a measurement: xhat(0) = x0bar, P = M0
  /// (the boundary condition xhat(0) = x0bar of eq. 40); returns xhat(0).
  State start_at(const State& x0bar) {
    P_ = M0_;
    xhat_ = x0bar;
    return xhat_;
  }
  /// Predicts through the model from the current estimate under u, then updates with y.
  State step(const Control& u, const Output& y) {
    State next = sized<State>(xhat_.size());
    MatXX A = sized<MatXX>(xhat_.size(), xhat_.size());
    MatXU B = sized<MatXU>(xhat_.size(), u.size());
    model_.step_jacobians(xhat_, u, next, A, B);
    return step(A, next, y);
  }
  /// The same step when the caller already has the prediction f(xhat, u) and A = df/dx at
  /// (xhat, u), the current estimate and its control (the SASC state sweep of eq. 37 forms both).
  State step(const MatXX& A, const State& prediction, const Output& y) {
    P_ = A * P_ * A.transpose() + Qp_;
    return update(prediction, y);
  }
  const MatXX& covariance() const noexcept { return P_; }
  const State& estimate() const noexcept { return xhat_; }

 private:
  State update(const State& prior, const Output& y) {
    const MatYX C = model_.output_jacobian(prior);
    const MatYY Sy = C * P_ * C.transpose() + R_;
    const MatXY L = P_ * C.transpose() * Sy.inverse();
    xhat_ = prior + L * (y - model_.output(prior));
    const MatXX IKC = MatXX::Identity(prior.size(), prior.size()) - L * C;
    P_ = IKC * P_ * IKC.transpose() + L * R_ * L.transpose();  // Joseph form: stays symmetric PSD
    return xhat_;
  }
  Model model_;
  MatXX M0_, Qp_, P_;
  MatYY R_;
  State xhat_;
};

}  // namespace sasc
