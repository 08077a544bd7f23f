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
    AP_ = sized<MatXX>(model.nx(), model.nx());
    IKC_ = sized<MatXX>(model.nx(), model.nx());
    PC_ = sized<MatXY>(model.nx(), model.ny());
    L_ = sized<MatXY>(model.nx(), model.ny());
    LR_ = sized<MatXY>(model.nx(), model.ny());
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
    AP_.noalias() = A * P_;
    P_.noalias() = AP_ * A.transpose();
    P_ += Qp_;
    return update(prediction, y);
  }
  const MatXX& covariance() const noexcept { return P_; }
  const State& estimate() const noexcept { return xhat_; }

 private:
  // The products are written one at a time, each into a workspace member: a nested product such
  // as A * P * A' made Eigen call its assignment loop out of line (5% more instructions in a Monte
  // Carlo run with the EKF), and run-time-sized models allocate nothing per step.
  State update(const State& prior, const Output& y) {
    const MatYX C = model_.output_jacobian(prior);
    PC_.noalias() = P_ * C.transpose();
    MatYY Sy = R_;
    Sy.noalias() += C * PC_;
    L_.noalias() = PC_ * Sy.inverse();
    xhat_ = prior;
    xhat_.noalias() += L_ * (y - model_.output(prior));
    IKC_.setIdentity(prior.size(), prior.size());
    IKC_.noalias() -= L_ * C;
    // Joseph form, (I - L C) P (I - L C)' + L R L': stays symmetric positive semi-definite.
    AP_.noalias() = IKC_ * P_;
    P_.noalias() = AP_ * IKC_.transpose();
    LR_.noalias() = L_ * R_;
    P_.noalias() += LR_ * L_.transpose();
    return xhat_;
  }
  Model model_;
  MatXX M0_, Qp_, P_;
  MatYY R_;
  State xhat_;
  // Workspace of step and update, sized once.
  MatXX AP_, IKC_;
  MatXY PC_, L_, LR_;
};

}  // namespace sasc
