#pragma once
// Definitions of ilqr.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <Eigen/Cholesky>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "sasc/box_qp.hpp"
#include "sasc/divergence.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/validate.hpp"

namespace sasc {

template <class Model>
double IlqrSolver<Model>::memory_bytes(const SascProblem<Model>& problem, const IlqrSettings& settings) noexcept {
  const int N = problem.N, nx = problem.model.nx(), nu = problem.model.nu();
  return trajectory_bytes<State>(4 * (N + 1.0), nx) +                                           // x, x_new; multipliers
         trajectory_bytes<MatXX>(2.0 * N, nx, nx) + trajectory_bytes<MatXU>(2.0 * N, nx, nu) +  // A, B and the trial's
         trajectory_bytes<MatUX>(3.0 * N, nu, nx) +                                             // Kfb, Kfb_new, K
         (settings.second_order ? 2.0 * N * sizeof(CurvatureOf<Model>) : 0.0) +                 // DDP: H, H_new
         3 * object_bytes<Eigen::VectorXd>(Eigen::Index(N) * nu) + (settings.max_iter + 1.0) * sizeof(double) +
         7 * object_bytes<MatXX>(nx, nx);  // the problem's and the cost's (counted)
}

template <class Model>
IlqrSolver<Model>::IlqrSolver(const SascProblem<Model>& problem, const IlqrSettings& settings)
    : problem_(problem), settings_(settings), objective_(problem.cost()) {
  validate_problem(problem_);
  const Model& model = problem_.model;
  const int nx = model.nx(), nu = model.nu();
  problem_.bounds.resize(nx, nu);
  validate(settings_);
  if (settings_.second_order && !model_has_curvature(model))
    throw std::invalid_argument("second_order: the second-order (DDP) pass needs the model's second derivatives, which the " +
                                model.name() + " model does not provide here" +
                                (model.name() == "cartpole" ? std::string(" (they need integrator 'euler')") : std::string()));
  require_memory("N, model", "an iLQR solver of N = " + std::to_string(problem_.N) + " steps for the " +
                                 std::to_string(nx) + "-state " + model.name() + " model",
                 memory_bytes(problem_, settings_),
                 "shorten the horizon (the solver holds about " + megabytes(memory_bytes(problem_, settings_) / problem_.N) +
                     " per time step)");
  // The LQR start needs finite Jacobians at the equilibrium; without them iLQR needs u_init (a
  // model's own error, e.g. a Python model's, propagates).
  State next = sized<State>(nx);
  MatXX A = sized<MatXX>(nx, nx);
  MatXU B = sized<MatXU>(nx, nu);
  model.step_jacobians(model.x_eq(), model.u_eq(), next, A, B);
  if (A.allFinite() && B.allFinite()) {
    const LqrSolution<Model> lqr = solve_dare<Model>(A, B, problem_.Q, MatUU(2.0 * problem_.R));
    lqr_ok_ = lqr.converged && lqr.K.allFinite();
    if (lqr_ok_) K_lqr_ = lqr.K;
    if (lqr_ok_ && problem_.S_from_dare) problem_.S = lqr.P;
    if (lqr_ok_ && problem_.bounds.has_control_bounds()) {
      // Low-gain laws for the saturated start: the LQR of R, 10 R, 100 R, 1000 R (solve() rolls
      // each out clamped and starts from the cheapest).
      K_start_.push_back(K_lqr_);
      double scale = 1.0;
      for (int j = 1; j < kStartLaws; ++j) {
        scale *= 10.0;
        const LqrSolution<Model> low = solve_dare<Model>(A, B, problem_.Q, MatUU(2.0 * scale * problem_.R));
        if (low.converged && low.K.allFinite()) K_start_.push_back(low.K);
      }
    }
  }
  if (problem_.S_from_dare && !lqr_ok_)
    throw std::invalid_argument(
        "S: S is None, which means the Riccati solution P, but the Riccati equation at the model's equilibrium did "
        "not converge for this model and Q, R; pass S explicitly");
  if (problem_.S_from_dare) require_covariance("S", problem_.S, nx, false);
  objective_ = problem_.cost();
  const int N = problem_.N;
  x_.assign(N + 1, State::Zero(nx));
  x_new_.assign(N + 1, State::Zero(nx));
  A_.assign(N, MatXX::Zero(nx, nx));
  A_new_.assign(N, MatXX::Zero(nx, nx));
  B_.assign(N, MatXU::Zero(nx, nu));
  B_new_.assign(N, MatXU::Zero(nx, nu));
  if (settings_.second_order) {
    H_.assign(N, CurvatureOf<Model>{});
    H_new_.assign(N, CurvatureOf<Model>{});
  }
  Kfb_.assign(N, MatUX::Zero(nu, nx));
  Kfb_new_.assign(N, MatUX::Zero(nu, nx));
  K_.assign(N, MatUX::Zero(nu, nx));
  u_ = u_new_ = kff_ = Eigen::VectorXd::Zero(Eigen::Index(N) * nu);
  control_bounded_ = problem_.bounds.has_control_bounds();
  state_bounded_ = problem_.bounds.has_state_bounds();
  lambda_hi_.assign(N + 1, State::Zero(nx));
  lambda_lo_.assign(N + 1, State::Zero(nx));
  rho_ = settings_.constraints.penalty;
  history_.reserve(settings_.max_iter + 1);
  message_.reserve(kMessageCapacity);
}

template <class Model>
void IlqrSolver<Model>::set_initial_state(const State& x0bar) {
  problem_.set_initial_mean(x0bar);
}

template <class Model>
double IlqrSolver<Model>::rollout(const Eigen::VectorXd& u, Trajectory<State>& x) const {
  double J = 0.0;
  x[0] = problem_.x0bar;
  for (int k = 0; k < problem_.N; ++k) {
    const Control uk = control_at(u, k);
    J += objective_.stage(x[k], uk);
    x[k + 1] = problem_.model.step(x[k], uk);
  }
  return J + objective_.terminal(x[problem_.N]);
}

template <class Model>
double IlqrSolver<Model>::state_penalty(const Trajectory<State>& x) const {
  const Bounds<Model>& b = problem_.bounds;
  const double half_inv_rho = 0.5 / rho_;
  double sum = 0.0;
  for (int k = 1; k <= problem_.N; ++k) {
    for (Eigen::Index i = 0; i < b.x_max.size(); ++i) {
      if (std::isfinite(b.x_max(i))) {
        const double lam = lambda_hi_[k](i), a = std::max(0.0, lam + rho_ * (x[k](i) - b.x_max(i)));
        sum += (a * a - lam * lam) * half_inv_rho;
      }
      if (std::isfinite(b.x_min(i))) {
        const double lam = lambda_lo_[k](i), a = std::max(0.0, lam + rho_ * (b.x_min(i) - x[k](i)));
        sum += (a * a - lam * lam) * half_inv_rho;
      }
    }
  }
  return sum;
}

template <class Model>
void IlqrSolver<Model>::add_state_penalty(int k, const State& x, State& gx, MatXX& Hxx) const {
  const Bounds<Model>& b = problem_.bounds;
  for (Eigen::Index i = 0; i < b.x_max.size(); ++i) {
    // d psi / dc = max(0, lambda + rho c), d2 psi / dc2 = rho where that is positive; dc/dx_i = +-1.
    if (std::isfinite(b.x_max(i))) {
      const double a = lambda_hi_[k](i) + rho_ * (x(i) - b.x_max(i));
      if (a > 0.0) {
        gx(i) += a;
        Hxx(i, i) += rho_;
      }
    }
    if (std::isfinite(b.x_min(i))) {
      const double a = lambda_lo_[k](i) + rho_ * (b.x_min(i) - x(i));
      if (a > 0.0) {
        gx(i) -= a;
        Hxx(i, i) += rho_;
      }
    }
  }
}

template <class Model>
void IlqrSolver<Model>::update_multipliers() {
  const Bounds<Model>& b = problem_.bounds;
  for (int k = 1; k <= problem_.N; ++k) {
    for (Eigen::Index i = 0; i < b.x_max.size(); ++i) {
      if (std::isfinite(b.x_max(i)))
        lambda_hi_[k](i) = std::max(0.0, lambda_hi_[k](i) + rho_ * (x_[k](i) - b.x_max(i)));
      if (std::isfinite(b.x_min(i)))
        lambda_lo_[k](i) = std::max(0.0, lambda_lo_[k](i) + rho_ * (b.x_min(i) - x_[k](i)));
    }
  }
}

template <class Model>
void IlqrSolver<Model>::linearize() {
  State next = x_[0];
  for (int k = 0; k < problem_.N; ++k) {
    problem_.model.step_jacobians(x_[k], control_at(u_, k), next, A_[k], B_[k]);
    if (settings_.second_order) H_[k] = model_curvature(problem_.model, x_[k], control_at(u_, k));
  }
}

template <class Model>
int IlqrSolver<Model>::backward(double mu) {
  const Model& model = problem_.model;
  const int N = problem_.N, nu = model.nu();
  const MatXX& Q = problem_.Q;
  const MatUU R2 = 2.0 * problem_.R;
  State Vx = problem_.S * (x_[N] - objective_.x_eq);
  MatXX Vxx = problem_.S;
  if (state_bounded_) add_state_penalty(N, x_[N], Vx, Vxx);
  dV1_ = dV2_ = 0.0;
  for (int k = N - 1; k >= 0; --k) {
    const MatXX& A = A_[k];
    const MatXU& B = B_[k];
    State Qx = Q * (x_[k] - objective_.x_eq);
    Qx.noalias() += A.transpose() * Vx;
    const MatXU VB = Vxx * B;
    MatXX Qxx = Q;
    Qxx.noalias() += A.transpose() * (Vxx * A);
    MatUX Qux = VB.transpose() * A;
    if (state_bounded_ && k > 0) add_state_penalty(k, x_[k], Qx, Qxx);  // x(0) is given
    if constexpr (Model::kNu == 1) {
      const double Qu = R2(0, 0) * (u_(k) - objective_.u_eq(0)) + B.col(0).dot(Vx);
      MatUU Quu;
      Quu(0, 0) = R2(0, 0) + B.col(0).dot(VB.col(0));
      // DDP: + sum_i Vx_i d2f_i, with Vx = V_x(k+1).
      if (settings_.second_order) model_add_curvature(model, H_[k], Vx, Qxx, Qux, Quu);
      const double quu = Quu(0, 0);
      const double Quu_reg = quu + mu;
      if (!(Quu_reg > 0.0) || !std::isfinite(Quu_reg)) return k;
      double kff = -Qu / Quu_reg;
      MatUX Kfb = -Qux / Quu_reg;
      bool clamped = false;
      if (control_bounded_) {
        // The one-input box QP: the clamp of the Newton step into the box; at a bound the gain is zero.
        const double lo = problem_.bounds.u_min(0) - u_(k), hi = problem_.bounds.u_max(0) - u_(k);
        clamped = kff < lo || kff > hi;
        engaged_ = engaged_ || clamped;
        if (clamped) {
          kff = kff < lo ? lo : hi;
          Kfb.setZero();
        }
      }
      kff_(k) = kff;
      Kfb_new_[k] = Kfb;
      Vx = Qx + Kfb.transpose() * (quu * kff + Qu) + Qux.transpose() * kff;
      // Qxx + K'(Quu K + Qux) + Qux'K with K = -Qux / Quu_reg: one symmetric rank-one update.
      Vxx = Qxx;
      if (!clamped) Vxx.noalias() += (quu / (Quu_reg * Quu_reg) - 2.0 / Quu_reg) * (Qux.transpose() * Qux);
      Vxx = 0.5 * (Vxx + Vxx.transpose()).eval();
      dV1_ += kff * Qu;
      dV2_ += 0.5 * kff * kff * quu;
    } else {
      const Control Qu = R2 * (control_at(u_, k) - objective_.u_eq) + B.transpose() * Vx;
      MatUU Quu = R2;
      Quu.noalias() += B.transpose() * VB;
      if (settings_.second_order) model_add_curvature(model, H_[k], Vx, Qxx, Qux, Quu);
      const MatUU Quu_reg = Quu + mu * MatUU::Identity(nu, nu);
      const Eigen::LLT<MatUU> llt(Quu_reg);
      if (llt.info() != Eigen::Success || !Quu_reg.allFinite()) return k;
      Control kff = sized<Control>(nu);
      MatUX Kfb = sized<MatUX>(nu, Qux.cols());
      const Control newton = -llt.solve(Qu);
      const Control lo = problem_.bounds.u_min - control_at(u_, k), hi = problem_.bounds.u_max - control_at(u_, k);
      if (control_bounded_ && ((newton - lo).minCoeff() < 0.0 || (hi - newton).minCoeff() < 0.0)) {
        // The box QP from the last pass's step (zero in a new solve); gains on its free inputs only.
        engaged_ = true;
        kff = kff_.segment(Eigen::Index(k) * nu, nu);
        BoxQpFace<Control, MatUU> face;
        if (!solve_box_qp<Control, MatUU>(Quu_reg, Qu, lo, hi, kff, face)) return k;
        Kfb = -face.llt.solve(Qux);
        Kfb = face.free.asDiagonal() * Kfb;
      } else {
        kff = newton;  // within the box (or no bounds): the unconstrained step
        Kfb = -llt.solve(Qux);
      }
      kff_.segment(Eigen::Index(k) * nu, nu) = kff;
      Kfb_new_[k] = Kfb;
      Vx = Qx + Kfb.transpose() * (Quu * kff + Qu) + Qux.transpose() * kff;
      Vxx = Qxx + Kfb.transpose() * Quu * Kfb + Kfb.transpose() * Qux + Qux.transpose() * Kfb;
      Vxx = 0.5 * (Vxx + Vxx.transpose()).eval();
      dV1_ += kff.dot(Qu);
      dV2_ += 0.5 * kff.dot(Quu * kff);
    }
  }
  return Vx.allFinite() && Vxx.allFinite() && kff_.allFinite() ? -1 : N;
}

template <class Model>
void IlqrSolver<Model>::iterate(double& mu) {
  const Model& model = problem_.model;
  const int N = problem_.N, nu = model.nu();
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
        bool trial_engaged = false;  // this trial meets a bound (a clamp, or a state penalty below)
        for (int k = 0; k < N; ++k) {
          Control uk = sized<Control>(nu);
          if constexpr (Model::kNu == 1) {
            uk(0) = u_(k) + alpha * kff_(k) + Kfb_[k].row(0).dot(x_new_[k] - x_[k]);
          } else {
            uk = control_at(u_, k) + alpha * kff_.segment(Eigen::Index(k) * nu, nu);
            uk.noalias() += Kfb_[k] * (x_new_[k] - x_[k]);
          }
          if (control_bounded_) {
            const Control clamped = problem_.bounds.clamp(uk);
            trial_engaged = trial_engaged || clamped != uk;
            uk = clamped;
          }
          u_new_.segment(Eigen::Index(k) * nu, nu) = uk;
          J += objective_.stage(x_new_[k], uk);
          // The Jacobians (and curvature) come with the rollout: if it is accepted they are the
          // next iteration's linearisation, so there is no separate pass.
          model.step_jacobians(x_new_[k], uk, x_new_[k + 1], A_new_[k], B_new_[k]);
          if (settings_.second_order) H_new_[k] = model_curvature(model, x_new_[k], uk);
        }
        J += objective_.terminal(x_new_[N]);
        double merit = J;  // the augmented cost with state bounds
        if (state_bounded_) {
          const double penalty = state_penalty(x_new_);
          trial_engaged = trial_engaged || penalty != 0.0;
          merit += penalty;
        }
        const double expected = -(alpha * dV1_ + alpha * alpha * dV2_);
        // Late in the iteration the predicted decrease falls below what double precision resolves
        // in J (about 1e-13 of it here); such a step is accepted when J did not rise beyond that
        // level, instead of halving it twenty times and raising mu on rounding noise.
        const double resolution = 1e-12 * std::abs(merit_);
        const bool decreased = merit <= merit_ && merit_ - merit >= 1e-4 * expected;
        // Once a bound is met, no rise at all: along a saturated optimum Gauss-Newton can overshoot
        // a mode (measured: each full step 1.13 times the last on the force-limited cart-pole), and
        // rises below the resolution, accepted, let that grow until max_iter. Before that (and with
        // bounds never met) the unbounded rule, so that such bounds change nothing.
        const bool strict = engaged_ || trial_engaged;
        const bool below_resolution = expected <= resolution && merit <= merit_ + (strict ? 0.0 : resolution);
        if (std::isfinite(merit) && (decreased || below_resolution)) {
          cost_ = J;
          merit_ = merit;
          engaged_ = strict;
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
}

template <class Model>
bool IlqrSolver<Model>::start_saturates(const MatUX& K) {
  start_rollout(K);
  const Bounds<Model>& b = problem_.bounds;
  const int nu = problem_.model.nu();
  for (Eigen::Index o = 0; o < u_.size(); ++o)
    if (u_(o) == b.u_min(o % nu) || u_(o) == b.u_max(o % nu)) return true;  // clamped onto a bound
  return false;
}

template <class Model>
double IlqrSolver<Model>::start_rollout(const MatUX& K) {
  const Model& model = problem_.model;
  const int N = problem_.N, nu = model.nu();
  x_[0] = problem_.x0bar;
  double J = 0.0;
  for (int k = 0; k < N; ++k) {
    Control uk = model.u_eq();
    if constexpr (Model::kNu == 1) {
      uk(0) = -K.row(0).dot(x_[k] - objective_.x_eq) + objective_.u_eq(0);
    } else {
      uk.noalias() -= K * (x_[k] - objective_.x_eq);
    }
    if (control_bounded_) uk = problem_.bounds.clamp(uk);  // the saturated LQR policy
    u_.segment(Eigen::Index(k) * nu, nu) = uk;
    J += objective_.stage(x_[k], uk);
    x_[k + 1] = model.step(x_[k], uk);
  }
  return J + objective_.terminal(x_[N]);
}

template <class Model>
SascStatus IlqrSolver<Model>::solve(const Eigen::VectorXd* u_init) {
  const auto t0 = std::chrono::steady_clock::now();
  const Model& model = problem_.model;
  const int N = problem_.N, nu = model.nu();
  history_.clear();
  message_.clear();
  status_ = SascStatus::kMaxIterations;
  iterations_ = 0;
  if (u_init) {
    if (u_init->size() != Eigen::Index(N) * nu)
      throw std::invalid_argument("u_init must have shape (" + std::to_string(N) +
                                  (nu == 1 ? ",)" : ", " + std::to_string(nu) + ")") + ", got " +
                                  (nu == 1 ? "(" + std::to_string(u_init->size()) + ",)"
                                           : std::to_string(u_init->size()) + " entries"));
    require_finite("u_init", *u_init);
    u_ = *u_init;
    engaged_ = false;
    if (control_bounded_)
      for (int k = 0; k < N; ++k) {
        const Control clamped = problem_.bounds.clamp(control_at(u_, k));
        engaged_ = engaged_ || clamped != control_at(u_, k);
        u_.segment(Eigen::Index(k) * nu, nu) = clamped;
      }
  } else {
    if (!lqr_ok_)
      throw std::invalid_argument(
          "u_init: none given, and the equilibrium LQR policy that would start iLQR is not available (the Riccati "
          "equation for this model and Q, R did not converge); pass u_init");
    // Without control bounds the LQR law; with them the cheapest of the clamped laws K_start_.
    // When the LQR law itself never saturates, it is the start (as without bounds).
    std::size_t best = 0;
    engaged_ = false;
    if (control_bounded_ && K_start_.size() > 1 && start_saturates(K_start_[0])) {
      engaged_ = true;
      double best_J = std::numeric_limits<double>::infinity();
      for (std::size_t j = 0; j < K_start_.size(); ++j) {
        const double J = start_rollout(K_start_[j]);
        if (J < best_J) {  // a non-finite J is never chosen; all non-finite: the first law
          best_J = J;
          best = j;
        }
      }
    }
    start_rollout(control_bounded_ ? K_start_[best] : K_lqr_);
  }
  for (auto& K : Kfb_) K.setZero();
  if (control_bounded_) kff_.setZero();  // the box QPs' first warm start: the same in every solve
  if (state_bounded_) {
    for (auto& l : lambda_hi_) l.setZero();
    for (auto& l : lambda_lo_) l.setZero();
  }
  rho_ = settings_.constraints.penalty;
  outer_ = state_bounded_ ? 1 : 0;
  cost_ = u_.allFinite() ? rollout(u_, x_) : NAN;
  merit_ = cost_;
  if (state_bounded_ && std::isfinite(cost_)) merit_ += state_penalty(x_);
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
               (u_init ? "from u_init" : "of the equilibrium LQR policy") + ") overflows: " + where +
               "; no finite iterate to report: x, u and K are zeros and the cost is inf";
    for (auto& x : x_) x.setZero();
    u_.setZero();
    cost_ = merit_ = std::numeric_limits<double>::infinity();  // no iterate: no cost, rather than a zero
  } else {
    history_.push_back(cost_);
    linearize();  // later linearisations come with the accepted line-search rollout
  }
  // The state bounds' outer loop: an inner solve, then a multiplier update while the violation is
  // above tol. Without state bounds one pass, the unconstrained solve.
  const ConstraintSettings& al = settings_.constraints;
  double violation = state_bounded_ && !history_.empty() ? problem_.bounds.state_violation(x_) : 0.0;
  double violation_ref = violation;  // at the last multiplier update (at the start, the first time)
  bool out_of_outer = false;
  for (;;) {
    iterate(mu);
    if (!state_bounded_ || status_ != SascStatus::kConverged) break;
    violation = problem_.bounds.state_violation(x_);
    if (violation <= al.tol) break;
    status_ = SascStatus::kMaxIterations;  // the inner solve converged, the bounds are not met yet
    if (outer_ >= al.max_outer) {
      out_of_outer = true;
      break;
    }
    if (iterations_ >= settings_.max_iter) break;
    update_multipliers();
    if (!(violation <= 0.25 * violation_ref)) rho_ = std::min(al.penalty_growth * rho_, al.penalty_max);
    violation_ref = violation;
    merit_ = cost_ + state_penalty(x_);  // the current iterate under the new lambda, rho
    ++outer_;
  }
  if (state_bounded_ && !history_.empty()) violation = problem_.bounds.state_violation(x_);
  // The one place the sign changes: the exposed gains follow u = u(k) - K(k) (x - x(k)), the
  // textbook DDP gain Kfb_ (du = kff + Kfb dx) negated (exactly: the closed loops are unchanged).
  for (int k = 0; k < N; ++k) K_[k] = -Kfb_[k];
  if (status_ == SascStatus::kConverged && state_bounded_)
    write_message(message_,
                  "converged in %d iterations (%d augmented Lagrangian solves, state-bound violation %.3g <= "
                  "constraint_tol %.3g)",
                  iterations_, outer_, violation, al.tol);
  else if (status_ == SascStatus::kConverged)
    write_message(message_, "converged in %d iterations", iterations_);
  else if (status_ == SascStatus::kMaxIterations && out_of_outer)
    write_message(message_,
                  "stopped at max_outer = %d augmented Lagrangian solves in iteration %d: the state bounds are "
                  "violated by %.3g > constraint_tol %.3g",
                  al.max_outer, iterations_, violation, al.tol);
  else if (status_ == SascStatus::kMaxIterations && state_bounded_)
    write_message(message_, "stopped at max_iter = %d; the state bounds are violated by %.3g (constraint_tol %.3g)",
                  settings_.max_iter, violation, al.tol);
  else if (status_ == SascStatus::kMaxIterations)
    write_message(message_, "stopped at max_iter = %d", settings_.max_iter);
  elapsed_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return status_;
}

}  // namespace sasc
