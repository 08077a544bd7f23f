#include "sasc/estimator.hpp"

#include <Eigen/Cholesky>
#include <stdexcept>

#include "sasc/validate.hpp"

namespace sasc {

Estimator::Estimator(const MatXX& M0, const MatYY& R_eta, int N, StepRule rule, const AdamParams& adam)
    : rule_(rule), adam_(adam), m_(N + 1, State::Zero()), s_(N + 1, State::Zero()) {
  require_covariance("M0", M0, kNx, true);
  require_covariance("R_eta", R_eta, kNy, true);
  M0inv_ = M0.llt().solve(MatXX::Identity());
  Rinv_ = R_eta.llt().solve(MatYY::Identity());
  const MatYX C = CartPole::output_jacobian();
  const MatXX H = M0inv_ + C.transpose() * Rinv_ * C;
  Hinv_ = H.llt().solve(MatXX::Identity());
}

double Estimator::loss(const State& xhat, const State& xbar, const Output& y) const noexcept {
  const State dx = xhat - xbar;
  const Output r = y - CartPole::output(xhat);
  return 0.5 * dx.dot(M0inv_ * dx) + 0.5 * r.dot(Rinv_ * r);
}

State Estimator::gradient(const State& xhat, const State& xbar, const Output& y) const noexcept {
  const Output r = Rinv_ * (y - CartPole::output(xhat));
  State g = M0inv_ * (xhat - xbar);
  g(0) -= r(0);  // C' r with C selecting theta and x_cart
  g(2) -= r(1);
  return g;
}

State Estimator::step(int k, int i, const State& xhat, const State& xbar, const Output& y, double a1) noexcept {
  const State g = gradient(xhat, xbar, y);
  switch (rule_) {
    case StepRule::kNewton:
      return xhat - a1 * (Hinv_ * g);
    case StepRule::kAdam: {
      State d;
      for (int j = 0; j < kNx; ++j) d(j) = adam_direction(g(j), m_[k](j), s_[k](j), i + 1, adam_);
      return xhat - a1 * d;
    }
    default:
      return xhat - a1 * g;
  }
}

State Estimator::map_estimate(const State& xbar, const Output& y) const noexcept {
  return xbar - Hinv_ * gradient(xbar, xbar, y);
}

void Estimator::reset() noexcept {
  for (auto& v : m_) v.setZero();
  for (auto& v : s_) v.setZero();
}

EstimateRun run_estimator(const CartPole& model, Estimator& estimator, const State& x0bar,
                          const Trajectory<Output>& y, const Eigen::VectorXd& u, const GainSequence& a1, double eps,
                          int max_iter) {
  const int N = static_cast<int>(u.size());
  if (static_cast<int>(y.size()) != N + 1)
    throw std::invalid_argument("y must have N + 1 = " + std::to_string(N + 1) + " rows, got " + std::to_string(y.size()));
  require_positive("eps", eps);
  if (max_iter < 1) throw std::invalid_argument("max_iter must be >= 1, got " + std::to_string(max_iter));
  EstimateRun run;
  run.x_hat.assign(N + 1, x0bar);
  run.x_bar.assign(N + 1, x0bar);
  run.dx.reserve(max_iter);
  estimator.reset();
  for (int i = 0; i < max_iter && !run.converged; ++i) {
    double dx = 0.0;
    State prediction = x0bar;
    for (int k = 0; k <= N; ++k) {
      run.x_bar[k] = prediction;
      const State next = estimator.step(k, i, run.x_hat[k], prediction, y[k], a1.at(i));
      if (!next.allFinite()) {
        run.diverged = true;
        run.message = "diverged at iteration " + std::to_string(i + 1) + ": the state estimate x_hat became non-finite at k = " +
                      std::to_string(k) + "; the estimates returned are the last finite values";
        return run;
      }
      dx = std::max(dx, (next - run.x_hat[k]).cwiseAbs().maxCoeff());
      run.x_hat[k] = next;
      if (k < N) prediction = model.step(next, u(k));
    }
    run.dx.push_back(dx);
    run.iterations = i + 1;
    run.converged = dx < eps;
  }
  run.message = run.converged ? "converged in " + std::to_string(run.iterations) + " iterations"
                              : "stopped at max_iter = " + std::to_string(max_iter) + " before the tolerance eps was met";
  return run;
}

}  // namespace sasc
