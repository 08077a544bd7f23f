#include "sasc/ilqr.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "sasc/lqr.hpp"
#include "sasc/validate.hpp"

namespace sasc {

IlqrSolver::IlqrSolver(const SascProblem& problem, const IlqrSettings& settings)
    : problem_(problem), settings_(settings), model_(problem.model) {
  require_horizon("N", problem_.N);
  require_finite("x0", problem_.x0bar);
  require_positive("R", problem_.R);
  require_covariance("Q", problem_.Q, kNx, false);
  if (!problem_.S_from_dare) require_covariance("S", problem_.S, kNx, false);
  validate(settings_);
  if (settings_.second_order && problem_.model.integrator != Integrator::kEuler)
    throw std::invalid_argument("second_order: the second-order (DDP) pass needs integrator 'euler'");
  State next, B;
  MatXX A;
  model_.step_jacobians(State::Zero(), 0.0, next, A, B);
  if (A.allFinite() && B.allFinite()) {
    const LqrSolution lqr = solve_dare(A, B, problem_.Q, 2.0 * problem_.R);
    lqr_ok_ = lqr.converged && lqr.K.allFinite();
    if (lqr_ok_) K_lqr_ = lqr.K;
    if (lqr_ok_ && problem_.S_from_dare) problem_.S = lqr.P;
  }
  if (problem_.S_from_dare && !lqr_ok_)
    throw std::invalid_argument(
        "S: S is None, which means the Riccati solution P, but the Riccati equation at the upright equilibrium did "
        "not converge for this model and Q, R; pass S explicitly");
  if (problem_.S_from_dare) require_covariance("S", problem_.S, kNx, false);
  const int N = problem_.N;
  x_.assign(N + 1, State::Zero());
  x_new_.assign(N + 1, State::Zero());
  A_.assign(N, MatXX::Zero());
  A_new_.assign(N, MatXX::Zero());
  B_.assign(N, State::Zero());
  B_new_.assign(N, State::Zero());
  if (settings_.second_order) {
    H_.assign(N, CartPole::EulerCurvature{});
    H_new_.assign(N, CartPole::EulerCurvature{});
  }
  Kfb_.assign(N, RowX::Zero());
  Kfb_new_.assign(N, RowX::Zero());
  u_ = u_new_ = kff_ = Eigen::VectorXd::Zero(N);
  history_.reserve(settings_.max_iter + 1);
}

double IlqrSolver::rollout(const Eigen::VectorXd& u, Trajectory<State>& x) const {
  double J = 0.0;
  x[0] = problem_.x0bar;
  for (int k = 0; k < problem_.N; ++k) {
    J += 0.5 * x[k].dot(problem_.Q * x[k]) + problem_.R * u(k) * u(k);
    x[k + 1] = model_.step(x[k], u(k));
  }
  return J + 0.5 * x[problem_.N].dot(problem_.S * x[problem_.N]);
}

void IlqrSolver::linearize() {
  State next;
  for (int k = 0; k < problem_.N; ++k) {
    model_.step_jacobians(x_[k], u_(k), next, A_[k], B_[k]);
    if (settings_.second_order) H_[k] = model_.euler_curvature(x_[k], u_(k));
  }
}

int IlqrSolver::backward(double mu) {
  const int N = problem_.N;
  const MatXX& Q = problem_.Q;
  const double r2 = 2.0 * problem_.R;
  State Vx = problem_.S * x_[N];
  MatXX Vxx = problem_.S;
  dV1_ = dV2_ = 0.0;
  for (int k = N - 1; k >= 0; --k) {
    const MatXX& A = A_[k];
    const State& B = B_[k];
    State Qx = Q * x_[k];
    Qx.noalias() += A.transpose() * Vx;
    const double Qu = r2 * u_(k) + B.dot(Vx);
    const State VB = Vxx * B;
    MatXX Qxx = Q;
    Qxx.noalias() += A.transpose() * (Vxx * A);
    const double Quu = r2 + B.dot(VB);
    RowX Qux = VB.transpose() * A;
    if (settings_.second_order) {
      // DDP: + sum_i Vx_i d2f_i, with Vx = V_x(k+1); only rows 1 and 3 of f are curved.
      const CartPole::EulerCurvature& H = H_[k];
      const double v1 = Vx(1), v3 = Vx(3);
      Qxx(0, 0) += v1 * H.tt[0] + v3 * H.tt[1];
      const double tw = v1 * H.tw[0] + v3 * H.tw[1];
      Qxx(0, 1) += tw;
      Qxx(1, 0) += tw;
      Qxx(1, 1) += v1 * H.ww[0] + v3 * H.ww[1];
      Qux(0) += v1 * H.tu[0] + v3 * H.tu[1];
    }
    const double Quu_reg = Quu + mu;
    if (!(Quu_reg > 0.0) || !std::isfinite(Quu_reg)) return k;
    const double kff = -Qu / Quu_reg;
    const RowX Kfb = -Qux / Quu_reg;
    kff_(k) = kff;
    Kfb_new_[k] = Kfb;
    Vx = Qx + Kfb.transpose() * (Quu * kff + Qu) + Qux.transpose() * kff;
    // Qxx + K'(Quu K + Qux) + Qux'K with K = -Qux / Quu_reg: one symmetric rank-one update.
    Vxx = Qxx;
    Vxx.noalias() += (Quu / (Quu_reg * Quu_reg) - 2.0 / Quu_reg) * (Qux.transpose() * Qux);
    Vxx = 0.5 * (Vxx + Vxx.transpose()).eval();
    dV1_ += kff * Qu;
    dV2_ += 0.5 * kff * kff * Quu;
  }
  return Vx.allFinite() && Vxx.allFinite() && kff_.allFinite() ? -1 : N;
}

SascStatus IlqrSolver::solve(const Eigen::VectorXd* u_init) {
  const auto t0 = std::chrono::steady_clock::now();
  const int N = problem_.N;
  history_.clear();
  message_.clear();
  status_ = SascStatus::kMaxIterations;
  iterations_ = 0;
  if (u_init) {
    if (u_init->size() != N)
      throw std::invalid_argument("u_init must have shape (" + std::to_string(N) + ",), got (" +
                                  std::to_string(u_init->size()) + ",)");
    require_finite("u_init", *u_init);
    u_ = *u_init;
  } else {
    if (!lqr_ok_)
      throw std::invalid_argument(
          "u_init: none given, and the upright LQR policy that would start iLQR is not available (the Riccati "
          "equation for this model and Q, R did not converge); pass u_init");
    State x = problem_.x0bar;
    for (int k = 0; k < N; ++k) {
      u_(k) = -K_lqr_.dot(x);
      x = model_.step(x, u_(k));
    }
  }
  for (auto& K : Kfb_) K.setZero();
  cost_ = u_.allFinite() ? rollout(u_, x_) : NAN;
  double mu = settings_.mu_init;
  if (!std::isfinite(cost_)) {
    // Find where, for the message, then report no iterate rather than a non-finite one.
    std::string where = "the cost J overflows";
    for (int k = 0; k <= N; ++k) {
      if (k < N && !std::isfinite(u_(k))) {
        where = "the control u is not finite at k = " + std::to_string(k);
        break;
      }
      if (!x_[k].allFinite()) {
        where = "the state x is not finite at k = " + std::to_string(k);
        break;
      }
    }
    status_ = SascStatus::kDiverged;
    message_ = std::string("diverged before the first iteration: the initial rollout (") +
               (u_init ? "from u_init" : "of the upright LQR policy") + ") overflows: " + where +
               "; no finite iterate to report: x, u and K are zeros and the cost is inf";
    for (auto& x : x_) x.setZero();
    u_.setZero();
    cost_ = std::numeric_limits<double>::infinity();  // no iterate: no cost, rather than a zero
  } else {
    history_.push_back(cost_);
    linearize();  // later linearisations come with the accepted line-search rollout
  }
  // One iteration is the search for one accepted step: the backward pass and the line search,
  // repeated with a tenfold regularisation until a step lowers J, no step above tol is left, or
  // mu exceeds mu_max (diverged in this iteration, which then adds nothing to the history).
  while (status_ == SascStatus::kMaxIterations && iterations_ < settings_.max_iter) {
    if (settings_.interrupt && settings_.interrupt()) {
      status_ = SascStatus::kInterrupted;
      message_ = "interrupted before iteration " + std::to_string(iterations_ + 1) + "; the result is the last iterate";
      break;
    }
    ++iterations_;  // started: a message naming "iteration i" names this one
    bool completed = false;
    for (bool retry = false; !completed && status_ == SascStatus::kMaxIterations; retry = true) {
      if (retry && settings_.interrupt && settings_.interrupt()) {
        status_ = SascStatus::kInterrupted;
        message_ = "interrupted in iteration " + std::to_string(iterations_) +
                   " before it accepted a step; the result is the last iterate";
        break;
      }
      const int failed_at = backward(mu);
      if (failed_at >= 0) {
        mu *= 10.0;
        if (mu > settings_.mu_max) {
          status_ = SascStatus::kDiverged;
          message_ = "diverged at iteration " + std::to_string(iterations_) + ": the backward pass failed (" +
                     (failed_at < N ? "Q_uu + mu was not positive and finite at k = " + std::to_string(failed_at)
                                    : std::string("the value function became non-finite")) +
                     ") even with regularisation mu = " + std::to_string(mu) +
                     "; the result is the last accepted iterate";
        }
        continue;
      }
      std::swap(Kfb_, Kfb_new_);
      bool accepted = false;
      double alpha = 1.0;
      for (int ls = 0; ls < settings_.line_search_steps; ++ls, alpha *= 0.5) {
        x_new_[0] = problem_.x0bar;
        double J = 0.0;
        for (int k = 0; k < N; ++k) {
          u_new_(k) = u_(k) + alpha * kff_(k) + Kfb_[k].dot(x_new_[k] - x_[k]);
          J += 0.5 * x_new_[k].dot(problem_.Q * x_new_[k]) + problem_.R * u_new_(k) * u_new_(k);
          // The Jacobians (and curvature) come with the rollout: if it is accepted they are the
          // next iteration's linearisation, so there is no separate pass.
          model_.step_jacobians(x_new_[k], u_new_(k), x_new_[k + 1], A_new_[k], B_new_[k]);
          if (settings_.second_order) H_new_[k] = model_.euler_curvature(x_new_[k], u_new_(k));
        }
        J += 0.5 * x_new_[N].dot(problem_.S * x_new_[N]);
        const double expected = -(alpha * dV1_ + alpha * alpha * dV2_);
        // Late in the iteration the predicted decrease falls below what double precision resolves
        // in J (about 1e-13 of it here); such a step is accepted when J did not rise beyond that
        // level, instead of halving it twenty times and raising mu on rounding noise.
        const double resolution = 1e-12 * std::abs(cost_);
        const bool decreased = J <= cost_ && cost_ - J >= 1e-4 * expected;
        const bool below_resolution = expected <= resolution && J <= cost_ + resolution;
        if (std::isfinite(J) && (decreased || below_resolution)) {
          cost_ = J;
          accepted = true;
          break;
        }
      }
      const double step = alpha * kff_.cwiseAbs().maxCoeff();
      if (accepted) {
        std::swap(x_, x_new_);
        std::swap(u_, u_new_);
        std::swap(A_, A_new_);
        std::swap(B_, B_new_);
        std::swap(H_, H_new_);
        mu = std::max(settings_.mu_init, mu / 10.0);
        if (step < settings_.tol) status_ = SascStatus::kConverged;
        completed = true;
      } else if (kff_.cwiseAbs().maxCoeff() < settings_.tol) {
        status_ = SascStatus::kConverged;  // no descent left to find at this precision; the iterate stays
        completed = true;
      } else {
        mu *= 10.0;
        if (mu > settings_.mu_max) {
          status_ = SascStatus::kDiverged;
          message_ = "diverged at iteration " + std::to_string(iterations_) +
                     ": the line search found no decrease of the cost J even with regularisation mu = " +
                     std::to_string(mu) + "; the result is the last accepted iterate";
        }
      }
    }
    if (completed) history_.push_back(cost_);  // J after this iteration
  }
  if (status_ == SascStatus::kConverged)
    message_ = "converged in " + std::to_string(iterations_) + " iterations";
  else if (status_ == SascStatus::kMaxIterations)
    message_ = "stopped at max_iter = " + std::to_string(settings_.max_iter);
  elapsed_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return status_;
}

}  // namespace sasc
