#include "sasc/anderson.hpp"

#include <algorithm>
#include <limits>

namespace sasc {

void AndersonAccelerator::resize(Eigen::Index n, int depth) {
  depth_ = depth;
  const int m = std::max(depth, 1);
  dv_ = Eigen::MatrixXd::Zero(n, m);
  df_ = Eigen::MatrixXd::Zero(n, m);
  v_prev_ = Eigen::VectorXd::Zero(n);
  f_prev_ = Eigen::VectorXd::Zero(n);
  gram_ = SmallMat::Zero(m, m);
  rhs_ = SmallVec::Zero(m);
  gamma_ = SmallVec::Zero(m);
  // A factorisation of something, so that every member is initialised: an Eigen::LDLT that has
  // computed nothing holds an indeterminate ComputationInfo, and copying the accelerator (a
  // receding-horizon controller per Monte Carlo thread) read it (UndefinedBehaviorSanitizer).
  ldlt_.compute(SmallMat::Identity(m, m));
  reset();
}

void AndersonAccelerator::reset() noexcept {
  count_ = head_ = used_ = 0;
  has_prev_ = false;
}

double AndersonAccelerator::mix(const Eigen::VectorXd& v, Eigen::VectorXd& step) {
  // Residual f = -step (the plain iteration is v <- v + f):
  // gamma = argmin |f - dF gamma|, v_next = v + f - (dV + dF) gamma.
  const int m = depth_;
  const double f_norm = step.norm();
  bool restart = false;
  if (has_prev_) {
    if (f_norm > 2.0 * f_prev_.norm()) {
      restart = true;  // the residual grew: forget the history and take the plain step
    } else {
      dv_.col(head_) = v - v_prev_;
      df_.col(head_) = -step - f_prev_;
      head_ = (head_ + 1) % m;
      count_ = std::min(count_ + 1, m);
    }
  }
  v_prev_ = v;
  f_prev_ = -step;
  has_prev_ = true;
  if (restart) count_ = head_ = 0;
  const int c = count_;
  used_ = 0;
  if (c == 0) return step.cwiseAbs().maxCoeff();
  // Normal equations of the least squares, with a relative ridge so that nearly parallel columns
  // (late in the iteration) stay solvable. Column dot products: no temporaries, no allocation.
  gram_.resize(c, c);
  rhs_.resize(c);
  for (int a = 0; a < c; ++a) {
    for (int b = 0; b <= a; ++b) gram_(a, b) = gram_(b, a) = df_.col(a).dot(df_.col(b));
    rhs_(a) = -df_.col(a).dot(step);
  }
  const double ridge = 1e-12 * gram_.diagonal().sum() + std::numeric_limits<double>::min();
  gram_.diagonal().array() += ridge;
  ldlt_.compute(gram_);
  gamma_.resize(c);
  gamma_ = ldlt_.solve(rhs_);
  if (ldlt_.info() != Eigen::Success || !gamma_.allFinite()) {
    count_ = head_ = 0;
    return step.cwiseAbs().maxCoeff();
  }
  // step = -(f - (dV + dF) gamma) = step + (dV + dF) gamma, accumulated column by column.
  for (int a = 0; a < c; ++a) step += gamma_(a) * (dv_.col(a) + df_.col(a));
  used_ = c;
  return step.cwiseAbs().maxCoeff();
}

}  // namespace sasc
