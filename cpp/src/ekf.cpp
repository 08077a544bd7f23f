#include "sasc/ekf.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "sasc/cartpole.hpp"
#include "sasc/validate.hpp"

namespace sasc {

Ekf::Ekf(const MatXX& M0, const MatXX& Q_proc, const MatYY& R_eta) : M0_(M0), Qp_(Q_proc), R_(R_eta) {
  require_covariance("M0", M0_, kNx, true);
  require_covariance("G Q_w G'", Qp_, kNx, false);
  require_covariance("R_eta", R_, kNy, true);
  P_ = M0_;
}

State Ekf::start(const State& x0bar, const Output& y0) noexcept {
  P_ = M0_;
  return update(x0bar, y0);
}

State Ekf::start_at(const State& x0bar) noexcept {
  P_ = M0_;
  xhat_ = x0bar;
  return xhat_;
}

State Ekf::update(const State& prior, const Output& y) noexcept {
  const MatYX C = CartPole::output_jacobian();
  const MatYY Sy = C * P_ * C.transpose() + R_;
  const Eigen::Matrix<double, kNx, kNy> L = P_ * C.transpose() * Sy.inverse();
  xhat_ = prior + L * (y - CartPole::output(prior));
  const MatXX IKC = MatXX::Identity() - L * C;
  P_ = IKC * P_ * IKC.transpose() + L * R_ * L.transpose();  // Joseph form: stays symmetric PSD
  return xhat_;
}

}  // namespace sasc
