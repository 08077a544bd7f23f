#pragma once
// Definitions of sasc.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "sasc/divergence.hpp"
#include "sasc/sasc.hpp"
#include "sasc/validate.hpp"

namespace sasc {

template <class Model>
void SascPass<Model>::resize(int N, int nx, int nu, int ny, bool curvature) {
  x_true.assign(N + 1, State::Zero(nx));
  x_hat.assign(N + 1, State::Zero(nx));
  x_bar.assign(N + 1, State::Zero(nx));
  p.assign(N + 1, State::Zero(nx));
  y.assign(N + 1, Output::Zero(ny));
  y_hat.assign(N + 1, Output::Zero(ny));
  A.assign(N, MatXX::Zero(nx, nx));
  B.assign(N, MatXU::Zero(nx, nu));
  Q_xbar.assign(N + 1, State::Zero(nx));
  v = Eigen::VectorXd::Zero(Eigen::Index(N) * nu);
  u = Eigen::VectorXd::Zero(Eigen::Index(N) * nu);
  grad = Eigen::VectorXd::Zero(Eigen::Index(N) * nu);
  at_bound = Eigen::Matrix<signed char, Eigen::Dynamic, 1>::Zero(Eigen::Index(N) * nu);
  penalty_grad.assign(N + 1, State::Zero(nx));
  control_penalty_grad = Eigen::VectorXd::Zero(Eigen::Index(N) * nu);
  penalty_curvature.assign(curvature ? N + 1 : 0, MatXX::Zero(nx, nx));
  cost = std::numeric_limits<double>::infinity();
}

template <class Model>
double SascPass<Model>::memory_bytes(int N, int nx, int nu, int ny, bool curvature) noexcept {
  const double steps = N + 1.0, n = double(N) * nu;
  return trajectory_bytes<State>(6 * steps, nx) + trajectory_bytes<Output>(2 * steps, ny) +  // x_true .. penalty_grad; y, y_hat
         trajectory_bytes<MatXX>(N, nx, nx) + trajectory_bytes<MatXU>(N, nx, nu) +          // A, B
         4 * object_bytes<Eigen::VectorXd>(Eigen::Index(n)) + n +                         // v, u, grad, control_penalty_grad; at_bound
         (curvature ? trajectory_bytes<MatXX>(steps, nx, nx) : 0.0);                       // penalty_curvature
}

template <class Model>
void SascPass<Model>::reset(const State& x0bar, const Eigen::VectorXd& v0) {
  for (auto* traj : {&x_true, &x_bar, &p, &Q_xbar})
    for (auto& s : *traj) s.setZero();
  for (auto& s : x_hat) s = x0bar;
  for (auto* traj : {&y, &y_hat})
    for (auto& s : *traj) s.setZero();
  for (auto& a : A) a.setZero();
  for (auto& b : B) b.setZero();
  v = v0;
  u = v0;
  grad.setZero();
  at_bound.setZero();
  for (auto& g : penalty_grad) g.setZero();
  control_penalty_grad.setZero();
  for (auto& c : penalty_curvature) c.setZero();
  cost = std::numeric_limits<double>::infinity();  // no pass was run: there is no cost to report
}

namespace detail {
template <class Model>
const SascProblem<Model>& checked_problem(const SascProblem<Model>& problem, const SascSettings& settings) {
  validate_problem(problem);
  validate(settings);
  require_memory("N, model", "a SASC solver of N = " + std::to_string(problem.N) + " steps for the " +
                                 std::to_string(problem.model.nx()) + "-state " + problem.model.name() + " model",
                 SascSolver<Model>::memory_bytes(problem, settings),
                 "shorten the horizon (the solver holds about " +
                     megabytes(SascSolver<Model>::memory_bytes(problem, settings) / problem.N) + " per time step)");
  return problem;
}
/// G Q_w G' (symmetrised as the Python layer's `ekf` does); zero when the EKF is not used, so that
/// a problem the SA estimator can solve is not refused for a covariance it never reads.
template <class Model>
typename Model::MatXX ekf_process_noise(const SascProblem<Model>& problem, StateEstimator estimator) {
  const int nx = problem.model.nx();
  if (estimator != StateEstimator::kEkf) return Model::MatXX::Zero(nx, nx);
  const NoiseParams<Model>& noise = problem.noise;
  require_shape("G", noise.G, nx, nx);
  require_shape("Q_w", noise.Q_w, nx, nx);
  const typename Model::MatXX Qp = noise.G * noise.Q_w * noise.G.transpose();
  return 0.5 * Qp + 0.5 * Qp.transpose();
}
}  // namespace detail

template <class Model>
bool SascSolver<Model>::needs_curvature(const SascProblem<Model>& problem, const SascSettings& settings) noexcept {
  return settings.step_rule == StepRule::kNewton &&
         (problem.bounds.has_control_bounds() || problem.bounds.has_state_bounds());
}

template <class Model>
double SascSolver<Model>::memory_bytes(const SascProblem<Model>& problem, const SascSettings& settings) noexcept {
  const int N = problem.N, nx = problem.model.nx(), nu = problem.model.nu(), ny = problem.model.ny();
  const double steps = N + 1.0, n = double(N) * nu;
  const double m = std::max(settings.anderson_depth, 1);
  return 2 * SascPass<Model>::memory_bytes(N, nx, nu, ny, needs_curvature(problem, settings)) +
         Estimator<Model>::memory_bytes(N, nx) +
         trajectory_bytes<State>(N + steps + 2 * steps, nx) + trajectory_bytes<Output>(steps, ny) +  // w, G_w; multipliers; eta
         (7 + 2 * m) * object_bytes<Eigen::VectorXd>(Eigen::Index(n)) +  // v0, v, step, Adam, control multipliers; Anderson
         double(settings.max_iter) * sizeof(IterationRecord) +
         22 * object_bytes<MatXX>(nx, nx);  // the problem's, the noise model's, the estimators' and the LQR's (counted)
}

template <class Model>
SascSolver<Model>::SascSolver(const SascProblem<Model>& problem, const SascSettings& settings)
    : problem_(detail::checked_problem(problem, settings)),
      settings_(settings),
      noise_(problem.noise, problem.model.nx(), problem.model.ny()),
      estimator_(problem.model, problem.noise.M0, problem.noise.R_eta, problem.N, settings.estimator_rule,
                 settings.adam),
      ekf_(problem.model, problem.noise.M0, detail::ekf_process_noise(problem, settings.estimator),
           problem.noise.R_eta),
      lqr_(equilibrium_lqr(problem.model, problem.Q, problem.R, true)),
      cost_(problem.cost()) {
  const Model& model = problem_.model;
  const int nx = model.nx(), nu = model.nu(), ny = model.ny();
  problem_.bounds.resize(nx, nu);
  if (problem_.S_from_dare) problem_.S = lqr_.P;
  require_covariance("S", problem_.S, nx, false);
  cost_ = problem_.cost();
  validate(settings_);
  K_ = settings_.variant == Variant::kStabilized ? lqr_.K : MatUX(MatUX::Zero(nu, nx));
  R2_ = 2.0 * problem_.R;
  const int N = problem_.N;
  const Eigen::Index n = Eigen::Index(N) * nu;
  draw_.resize(N, nx, ny);
  G_w_.assign(N, State::Zero(nx));
  const bool curvature = needs_curvature(problem_, settings_);
  passes_[0].resize(N, nx, nu, ny, curvature);
  passes_[1].resize(N, nx, nu, ny, curvature);
  v0_ = model.u_eq().replicate(N, 1);
  v_ = v0_;
  step_ = Eigen::VectorXd::Zero(n);
  adam_m_ = Eigen::VectorXd::Zero(n);
  adam_s_ = Eigen::VectorXd::Zero(n);
  anderson_.resize(n, settings_.anderson_depth);
  history_.reserve(settings_.max_iter);
  message_.reserve(kMessageCapacity);
  control_bounded_ = problem_.bounds.has_control_bounds();
  state_bounded_ = problem_.bounds.has_state_bounds();
  control_al_ = control_bounded_ && settings_.variant == Variant::kStabilized;
  projected_ = control_bounded_ && !control_al_;
  active_tol_ = settings_.eps * (1.0 + (nu > 0 && nx > 0 ? K_.cwiseAbs().rowwise().sum().maxCoeff() : 0.0));
  lambda_upper_.assign(N + 1, State::Zero(nx));
  lambda_lower_.assign(N + 1, State::Zero(nx));
  lambda_u_upper_ = Eigen::VectorXd::Zero(n);
  lambda_u_lower_ = Eigen::VectorXd::Zero(n);
  K_cut_ = K_;
  shift_ = Control::Zero(nu);
}

template <class Model>
double SascSolver<Model>::clamp_control(double w, int j, signed char& flag) const noexcept {
  const double lo = problem_.bounds.u_min(j), hi = problem_.bounds.u_max(j);
  flag = w >= hi - active_tol_ ? 1 : (w <= lo + active_tol_ ? -1 : 0);
  return std::min(std::max(w, lo), hi);
}

template <class Model>
double SascSolver<Model>::control_penalty(double w, Eigen::Index o, int j, signed char& flag) const noexcept {
  const double up = lambda_u_upper_(o) + rho_u_ * (w - problem_.bounds.u_max(j));
  const double lo = lambda_u_lower_(o) + rho_u_ * (problem_.bounds.u_min(j) - w);
  flag = up > 0.0 ? 1 : (lo > 0.0 ? -1 : 0);
  return std::max(0.0, up) - std::max(0.0, lo);
}

template <class Model>
void SascSolver<Model>::set_noise(bool clear, Rng* rng) {
  if (clear) {
    draw_.clear(problem_.x0bar);
    for (auto& gw : G_w_) gw.setZero();
    return;
  }
  draw_.draw(noise_, problem_.x0bar, settings_.random_x0, *rng);
  for (int k = 0; k < problem_.N; ++k) G_w_[k].noalias() = problem_.noise.G * draw_.w[k];
}

template <class Model>
void SascSolver<Model>::forward(const Trajectory<State>* xhat_prev, int iter, double a1, SascPass<Model>& out) {
  const Model& model = problem_.model;
  const int N = problem_.N, nu = model.nu();
  const MatXX& Q = problem_.Q;
  const State& x_eq = cost_.x_eq;
  State x = draw_.x0;
  State prediction = problem_.x0bar;  // xbar(0) = x0bar
  State x_next = x;
  Control u = model.u_eq();
  const bool ekf = settings_.estimator == StateEstimator::kEkf;
  double cost = 0.0;
  out.v = v_;
  for (int k = 0; k <= N; ++k) {
    out.x_true[k] = x;
    out.y[k] = model.output(x) + draw_.eta[k];  // eq. (22)
    out.x_bar[k] = prediction;
    if (k == 0 && settings_.initial_estimate == InitialEstimate::kPrior) {
      out.x_hat[0] = ekf ? ekf_.start_at(prediction) : prediction;  // xhat(0) = x0bar, eq. (40)
    } else if (ekf) {
      // The filter's prediction is the state sweep (37) and its Jacobian the one the costate uses.
      out.x_hat[k] = k == 0 ? ekf_.start(prediction, out.y[0]) : ekf_.step(out.A[k - 1], prediction, out.y[k]);
    } else {
      out.x_hat[k] = xhat_prev ? estimator_.step(k, iter, (*xhat_prev)[k], prediction, out.y[k], a1)  // eq. (31)
                               : estimator_.map_estimate(prediction, out.y[k]);
    }
    out.y_hat[k] = model.output(out.x_hat[k]);  // eq. (32)
    out.Q_xbar[k].noalias() = Q * (prediction - x_eq);
    if (penalty_on_ && k > 0) {
      // d psi / d xbar = max(0, lambda + rho c) dc/dx for c = xbar - x_max (+1) and x_min - xbar (-1).
      const Bounds<Model>& b = problem_.bounds;
      for (int i = 0; i < model.nx(); ++i)
        out.penalty_grad[k](i) = std::max(0.0, lambda_upper_[k](i) + rho_ * (prediction(i) - b.x_max(i))) -
                                 std::max(0.0, lambda_lower_[k](i) + rho_ * (b.x_min(i) - prediction(i)));
    }
    if (k == N) break;
    // u = v - K (xhat - x_eq); v starts at u_eq, so the equilibrium force needs no term of its own.
    if constexpr (Model::kNu == 1) {
      u(0) = v_(k) - K_.row(0).dot(out.x_hat[k] - x_eq);
      if (projected_) u(0) = clamp_control(u(0), 0, out.at_bound(k));
      if (control_penalty_on_) out.control_penalty_grad(k) = control_penalty(u(0), k, 0, out.at_bound(k));
      out.u(k) = u(0);
    } else {
      u = v_.segment(Eigen::Index(k) * nu, nu);
      u.noalias() -= K_ * (out.x_hat[k] - x_eq);
      if (projected_)
        for (int j = 0; j < nu; ++j) u(j) = clamp_control(u(j), j, out.at_bound(Eigen::Index(k) * nu + j));
      if (control_penalty_on_)
        for (int j = 0; j < nu; ++j) {
          const Eigen::Index o = Eigen::Index(k) * nu + j;
          out.control_penalty_grad(o) = control_penalty(u(j), o, j, out.at_bound(o));
        }
      out.u.segment(Eigen::Index(k) * nu, nu) = u;
    }
    // The plant (eq. 21) and the prediction with its Jacobians (eq. 37) share u: one paired evaluation.
    model_step_pair_jacobians(model, x, out.x_hat[k], u, x_next, prediction, out.A[k], out.B[k]);
    cost += 0.5 * (out.x_bar[k] - x_eq).dot(out.Q_xbar[k]) + cost_.control(u);  // eq. (42)
    x = x_next + G_w_[k];
  }
  out.cost = cost + cost_.terminal(out.x_bar[N]);  // eqs. (33), (41)
}

template <class Model>
bool SascSolver<Model>::bounds_active(const SascPass<Model>& pass) const noexcept {
  if ((projected_ || control_penalty_on_) && (pass.at_bound.array() != 0).any()) return true;
  if (penalty_on_)
    for (const State& g : pass.penalty_grad)
      if ((g.array() != 0.0).any()) return true;
  return false;
}

template <class Model>
const typename Model::MatUX& SascSolver<Model>::feedback_at(const SascPass<Model>& pass, int k) {
  if (!projected_) return K_;
  // The feedback of the entries at a bound is cut: D K.
  const int nu = problem_.model.nu();
  for (int j = 0; j < nu; ++j) {
    if (pass.at_bound(Eigen::Index(k) * nu + j) != 0)
      K_cut_.row(j).setZero();
    else
      K_cut_.row(j) = K_.row(j);
  }
  return K_cut_;
}

template <class Model>
void SascSolver<Model>::backward(SascPass<Model>& out) {
  const int N = problem_.N, nu = problem_.model.nu();
  const Control& u_eq = cost_.u_eq;
  out.p[N].noalias() = problem_.S * (out.x_bar[N] - cost_.x_eq);  // eq. (40)
  if (penalty_on_) out.p[N] += out.penalty_grad[N];
  using RowMajorXX = Eigen::Matrix<double, Model::kNx, Model::kNx, Eigen::RowMajor>;
  if constexpr (Model::kNu == 1) {
    const double r2 = R2_(0, 0);
    const State Kt = K_.transpose();
    for (int k = N - 1; k >= 0; --k) {
      // dL/du: the control cost's 2R (u - u_eq), with control bounds by the augmented Lagrangian
      // also its penalty's mu(k); both reach the costate through u = v - K xhat.
      const double du = control_penalty_on_ ? r2 * (out.u(k) - u_eq(0)) + out.control_penalty_grad(k)
                                            : r2 * (out.u(k) - u_eq(0));
      // Stationary condition (45); with u = v - K xhat the same expression is dJ/dv.
      out.grad(k) = du + out.B[k].col(0).dot(out.p[k + 1]);
      if (projected_ && out.at_bound(k) != 0) {
        // At a bound u does not follow xhat: the costate (38) of the open loop.
        out.p[k] = out.Q_xbar[k];
        out.p[k].noalias() += out.A[k].transpose() * out.p[k + 1];
        if (penalty_on_) out.p[k] += out.penalty_grad[k];
        continue;
      }
      // Costate (38) on the closed loop: Q xbar + (A - BK)' p(k+1), with dL/dx gaining -2R u K'.
      // Equal to Q xbar + A' p(k+1) - grad(k) K', but with only one product on the chain from
      // p(k+1) to p(k); A - BK does not depend on p and overlaps with the previous step.
      // A - BK in row-major order, so that its transpose times p(k+1) is a sum of packed columns:
      // as dot products the entries of p(k) were written one by one and read back as packets one
      // step later, which stalled store forwarding (perf annotate: 40% of the sweep).
      const RowMajorXX A_cl = out.A[k] - out.B[k] * K_;
      out.p[k] = out.Q_xbar[k] - du * Kt;
      out.p[k].noalias() += A_cl.transpose() * out.p[k + 1];
      if (penalty_on_) out.p[k] += out.penalty_grad[k];
    }
  } else {
    for (int k = N - 1; k >= 0; --k) {
      Control r2du = R2_ * (out.u.segment(Eigen::Index(k) * nu, nu) - u_eq);
      if (control_penalty_on_) r2du += out.control_penalty_grad.segment(Eigen::Index(k) * nu, nu);
      out.grad.segment(Eigen::Index(k) * nu, nu) = r2du + out.B[k].transpose() * out.p[k + 1];  // eq. (45)
      const MatUX& K = feedback_at(out, k);
      const RowMajorXX A_cl = out.A[k] - out.B[k] * K;
      out.p[k] = out.Q_xbar[k] - K.transpose() * r2du;  // eq. (38) on the closed loop
      out.p[k].noalias() += A_cl.transpose() * out.p[k + 1];
      if (penalty_on_) out.p[k] += out.penalty_grad[k];
    }
  }
  if (engaged_ && settings_.step_rule == StepRule::kNewton) {
    // The Gauss-Newton curvature of J (and the penalty) in v(k) (file comment): Q (+ rho on the
    // active terms) carried back through the closed loop with the marked entries' feedback cut.
    const Bounds<Model>& b = problem_.bounds;
    const int nx = problem_.model.nx();
    for (int k = N; k >= 1; --k) {
      MatXX& C = out.penalty_curvature[k];
      if (k == N) {
        C = problem_.S;
      } else {
        const MatUX& K = feedback_at(out, k);
        const MatXX A_cl = out.A[k] - out.B[k] * K;
        C = problem_.Q;
        if (control_penalty_on_) {
          // u = v - K xhat: the control penalty's curvature rho on the active entries, through K.
          MatUU Ru = R2_;
          for (int j = 0; j < nu; ++j)
            if (out.at_bound(Eigen::Index(k) * nu + j) != 0) Ru(j, j) += rho_u_;
          C.noalias() += K.transpose() * Ru * K;
        } else {
          C.noalias() += K.transpose() * R2_ * K;
        }
        C.noalias() += A_cl.transpose() * out.penalty_curvature[k + 1] * A_cl;
      }
      for (int i = 0; i < nx && penalty_on_; ++i) {
        const double xi = out.x_bar[k](i);
        if (lambda_upper_[k](i) + rho_ * (xi - b.x_max(i)) > 0.0 || lambda_lower_[k](i) + rho_ * (b.x_min(i) - xi) > 0.0)
          C(i, i) += rho_;
      }
    }
  }
}

template <class Model>
double SascSolver<Model>::control_step(const SascPass<Model>& pass, int iter, double a2) {
  double dv = 0.0;
  const int nu = problem_.model.nu();
  const MatXX& P = lqr_.P;
  for (int k = 0; k < problem_.N; ++k) {
    if constexpr (Model::kNu == 1) {
      const double g = pass.grad(k);
      double d = g;
      if (settings_.step_rule == StepRule::kNewton) {
        const MatXX& Pk = engaged_ ? pass.penalty_curvature[k + 1] : P;
        double h = R2_(0, 0) + pass.B[k].col(0).dot(Pk * pass.B[k].col(0));
        if (control_penalty_on_ && pass.at_bound(k) != 0) h += rho_u_;
        d = g / h;
      } else if (settings_.step_rule == StepRule::kAdam) {
        d = adam_direction(g, adam_m_(k), adam_s_(k), iter + 1, settings_.adam);
      }
      step_(k) = a2 * d;
      dv = std::max(dv, std::abs(step_(k)));
    } else {
      const Eigen::Index o = Eigen::Index(k) * nu;
      Control d = pass.grad.segment(o, nu);
      if (settings_.step_rule == StepRule::kNewton) {
        // The curvature of the cost-to-go in u(k): 2R + B'PB, a small positive definite matrix.
        MatUU H = R2_;
        const MatXX& Pk = engaged_ ? pass.penalty_curvature[k + 1] : P;
        H.noalias() += pass.B[k].transpose() * Pk * pass.B[k];
        if (control_penalty_on_)
          for (int j = 0; j < nu; ++j)
            if (pass.at_bound(o + j) != 0) H(j, j) += rho_u_;
        if (projected_) {
          // Projected Newton (Bertsekas 1982): an entry at a bound whose gradient points outward is
          // held (zero step); the others take the Newton step of the reduced curvature.
          for (int j = 0; j < nu; ++j) {
            const signed char at = pass.at_bound(o + j);
            if ((at > 0 && d(j) < 0.0) || (at < 0 && d(j) > 0.0)) {
              H.row(j).setZero();
              H.col(j).setZero();
              H(j, j) = 1.0;
              d(j) = 0.0;
            }
          }
        }
        d = H.ldlt().solve(d);
      } else if (settings_.step_rule == StepRule::kAdam) {
        for (int j = 0; j < nu; ++j)
          d(j) = adam_direction(d(j), adam_m_(o + j), adam_s_(o + j), iter + 1, settings_.adam);
      }
      step_.segment(o, nu) = a2 * d;
      dv = std::max(dv, step_.segment(o, nu).cwiseAbs().maxCoeff());
    }
  }
  return dv;
}

template <class Model>
double SascSolver<Model>::project_step(const SascPass<Model>& pass) {
  const int nu = problem_.model.nu();
  const Bounds<Model>& b = problem_.bounds;
  double dv = 0.0;
  for (int k = 0; k < problem_.N; ++k) {
    shift_.noalias() = K_ * (pass.x_hat[k] - cost_.x_eq);
    for (int j = 0; j < nu; ++j) {
      const Eigen::Index o = Eigen::Index(k) * nu + j;
      // Only a step that leaves the box is changed, so that bounds never reached change no bit.
      const double lo = b.u_min(j) + shift_(j), hi = b.u_max(j) + shift_(j), next = v_(o) - step_(o);
      // Beyond the box already and pushed further out: held (u stays at the bound); otherwise
      // onto the box, at once (no dead zone when the gradient turns inward).
      if (next > hi) step_(o) = v_(o) > hi && next >= v_(o) ? 0.0 : v_(o) - hi;
      if (next < lo) step_(o) = v_(o) < lo && next <= v_(o) ? 0.0 : v_(o) - lo;
      dv = std::max(dv, std::abs(step_(o)));
    }
  }
  return dv;
}

template <class Model>
double SascSolver<Model>::worst_state_violation(const SascPass<Model>& pass, int& k_worst, int& i_worst,
                                                bool& upper) const noexcept {
  const Bounds<Model>& b = problem_.bounds;
  double worst = 0.0;
  k_worst = i_worst = 0;
  upper = true;
  for (int k = 1; k <= problem_.N; ++k)
    for (int i = 0; i < problem_.model.nx(); ++i) {
      const double above = pass.x_bar[k](i) - b.x_max(i), below = b.x_min(i) - pass.x_bar[k](i);
      if (above > worst || below > worst) {
        upper = above > below;
        worst = std::max(above, below);
        k_worst = k;
        i_worst = i;
      }
    }
  return worst;
}

template <class Model>
double SascSolver<Model>::worst_control_violation(const SascPass<Model>& pass, int& k_worst, int& j_worst,
                                                  bool& upper) const noexcept {
  const Bounds<Model>& b = problem_.bounds;
  const int nu = problem_.model.nu();
  double worst = 0.0;
  k_worst = j_worst = 0;
  upper = true;
  for (Eigen::Index o = 0; o < pass.u.size(); ++o) {
    const int j = int(o % nu);
    const double above = pass.u(o) - b.u_max(j), below = b.u_min(j) - pass.u(o);
    if (above > worst || below > worst) {
      upper = above > below;
      worst = std::max(above, below);
      k_worst = int(o / nu);
      j_worst = j;
    }
  }
  return worst;
}

template <class Model>
void SascSolver<Model>::update_multipliers(const SascPass<Model>& pass) noexcept {
  const Bounds<Model>& b = problem_.bounds;
  if (control_penalty_on_) {
    const int nu = problem_.model.nu();
    for (Eigen::Index o = 0; o < pass.u.size(); ++o) {
      const int j = int(o % nu);
      lambda_u_upper_(o) = std::max(0.0, lambda_u_upper_(o) + rho_u_ * (pass.u(o) - b.u_max(j)));
      lambda_u_lower_(o) = std::max(0.0, lambda_u_lower_(o) + rho_u_ * (b.u_min(j) - pass.u(o)));
    }
  }
  if (!penalty_on_) return;
  for (int k = 1; k <= problem_.N; ++k)
    for (int i = 0; i < problem_.model.nx(); ++i) {
      const double xi = pass.x_bar[k](i);
      lambda_upper_[k](i) = std::max(0.0, lambda_upper_[k](i) + rho_ * (xi - b.x_max(i)));
      lambda_lower_[k](i) = std::max(0.0, lambda_lower_[k](i) + rho_ * (b.x_min(i) - xi));
    }
}

template <class Model>
bool SascSolver<Model>::anderson_active() const noexcept {
  return settings_.anderson_depth > 0 && settings_.noise != NoiseMode::kFresh && settings_.step_rule != StepRule::kAdam;
}

template <class Model>
std::string SascSolver<Model>::check(const SascPass<Model>& pass, double lim) const {
  const Eigen::Index n = pass.u.size();
  const int N = problem_.N;
  if (all_within(pass.x_true, lim) && all_within(pass.x_hat, lim) && all_within(pass.x_bar, lim) &&
      all_within(pass.y, lim) && all_within(pass.u.data(), n, lim) && all_within(pass.p, lim * lim) &&
      all_within(pass.grad.data(), n, lim * lim) && std::isfinite(pass.cost))
    return "";
  // Something is wrong: find the first offender, in the order below, for the message.
  std::string m;
  const auto traj = [&](const char* name, const auto& t, int count, double limit) {
    return first_divergence(name, [&](int k) { return inf_norm_or_nan(t[k]); }, count, limit);
  };
  const int nu = problem_.model.nu();
  const auto per_step = [&](const char* name, const Eigen::VectorXd& v, double limit) {
    return first_divergence(name, [&](int k) { return inf_norm_or_nan(v.segment(Eigen::Index(k) * nu, nu)); }, N, limit);
  };
  if (!(m = traj("the true state x_true", pass.x_true, N + 1, lim)).empty()) return m;
  if (!(m = traj("the state estimate x_hat", pass.x_hat, N + 1, lim)).empty()) return m;
  if (!(m = traj("the predicted state x_bar", pass.x_bar, N + 1, lim)).empty()) return m;
  if (!(m = traj("the measured output y", pass.y, N + 1, lim)).empty()) return m;
  if (!(m = per_step("the control u", pass.u, lim)).empty()) return m;
  if (!(m = traj("the costate p", pass.p, N + 1, lim * lim)).empty()) return m;
  if (!(m = per_step("the gradient dH/du", pass.grad, lim * lim)).empty()) return m;
  if (!std::isfinite(pass.cost)) return "the cost J became non-finite";
  return "";
}

template <class Model>
void SascSolver<Model>::set_initial_mean(const State& x0bar) {
  problem_.set_initial_mean(x0bar);
}

template <class Model>
SascStatus SascSolver<Model>::solve(const Eigen::VectorXd* v_init) {
  const auto t0 = std::chrono::steady_clock::now();
  const int N = problem_.N, nu = problem_.model.nu();
  if (v_init) {
    if (v_init->size() != v0_.size())
      throw std::invalid_argument("v_init must have shape (" + std::to_string(N) +
                                  (nu == 1 ? ",)" : ", " + std::to_string(nu) + ")") + ", got " +
                                  std::to_string(v_init->size()) + " entries");
    require_finite("v_init", *v_init);
  }
  const Eigen::VectorXd& v_start = v_init ? *v_init : v0_;
  v_ = v_start;
  adam_m_.setZero();
  adam_s_.setZero();
  anderson_.reset();
  estimator_.reset();
  history_.clear();
  Rng rng(settings_.seed);
  set_noise(settings_.noise == NoiseMode::kNone, &rng);
  // xhat(k)^(0) = x0bar, v^(0) = u_eq; both buffers, so that no earlier solve shows through.
  passes_[0].reset(problem_.x0bar, v_start);
  passes_[1].reset(problem_.x0bar, v_start);
  status_ = SascStatus::kMaxIterations;
  message_.clear();
  iterations_ = 0;
  penalty_on_ = state_bounded_;
  control_penalty_on_ = control_al_;
  engaged_ = false;
  const bool outer_loop = state_bounded_ || control_al_;
  if (outer_loop) {
    for (auto& l : lambda_upper_) l.setZero();
    for (auto& l : lambda_lower_) l.setZero();
    lambda_u_upper_.setZero();
    lambda_u_lower_.setZero();
    rho_ = rho_u_ = settings_.constraints.penalty;
    outer_ = 1;
  }
  // Each kind's violation at the last multiplier update: each rho grows on its own kind's progress,
  // since the two need penalties of different size (cart position reacts weakly to the force).
  double last_state_violation = std::numeric_limits<double>::infinity();
  double last_control_violation = std::numeric_limits<double>::infinity();
  bool outer_exhausted = false;
  const char* no_iterate = "; no finite iterate to report: the result is the initial iterate (x_hat = x0, u = u_eq, the rest zeros) and the cost is inf";
  for (int i = 0; i < settings_.max_iter; ++i) {
    if (settings_.interrupt && settings_.interrupt()) {
      status_ = SascStatus::kInterrupted;
      message_ = "interrupted before iteration " + std::to_string(i + 1) + "; the result is the last iterate";
      break;
    }
    iterations_ = i + 1;  // started: a message naming "iteration i" names this one
    if (settings_.noise == NoiseMode::kFresh && i > 0) set_noise(false, &rng);
    const double a1 = settings_.a1.at(i), a2 = settings_.a2.at(i);
    forward(&last().x_hat, i, a1, work());
    if (!engaged_ && (control_bounded_ || state_bounded_) && bounds_active(work())) {
      engaged_ = true;  // the Newton step takes the trajectory's curvature from here on: another map
      anderson_.restart();
    }
    backward(work());
    const std::string problem = check(work(), settings_.explode);
    if (!problem.empty()) {
      status_ = SascStatus::kDiverged;
      message_ = divergence_message(i + 1, problem, no_iterate);
      break;
    }
    double dx = 0.0;
    for (int k = 0; k <= N; ++k) dx = std::max(dx, (work().x_hat[k] - last().x_hat[k]).cwiseAbs().maxCoeff());
    const double du = i == 0 ? std::numeric_limits<double>::infinity() : (work().u - last().u).cwiseAbs().maxCoeff();
    double grad_norm = 0.0;
    if (projected_) {
      // The projected gradient: zero exactly at a point satisfying the first-order conditions.
      const Bounds<Model>& b = problem_.bounds;
      for (Eigen::Index o = 0; o < work().u.size(); ++o) {
        const int j = int(o % nu);
        const double u = work().u(o), g = work().grad(o), next = u - g;
        grad_norm = std::max(grad_norm, next > b.u_max(j)   ? std::abs(u - b.u_max(j))
                                        : next < b.u_min(j) ? std::abs(u - b.u_min(j))
                                                            : std::abs(g));
      }
    } else {
      grad_norm = work().grad.cwiseAbs().maxCoeff();
    }
    // dv: the larger of the plain step (46) and the step taken, so that a short accelerated step
    // alone never counts as convergence. With control bounds both are the projected steps.
    double dv = control_step(work(), i, a2);
    if (projected_) dv = project_step(work());
    anderson_.clear_used();
    if (anderson_active()) {
      const double mixed = anderson_.mix(v_, step_);
      dv = std::max(dv, projected_ ? project_step(work()) : mixed);
    }
    // The step must leave v finite and within `explode`; otherwise this pass is not accepted.
    const auto v_problem = [&] {
      return first_divergence(
          "the control parameter v",
          [&](int k) { return inf_norm_or_nan(v_.segment(Eigen::Index(k) * nu, nu) - step_.segment(Eigen::Index(k) * nu, nu)); },
          N, settings_.explode);
    };
    std::string bad_v = v_problem();
    if (!bad_v.empty() && anderson_active()) {
      // An extrapolation too far: forget the history and take the plain step instead.
      anderson_.restart();
      dv = control_step(work(), i, a2);
      if (projected_) dv = project_step(work());
      bad_v = v_problem();
    }
    if (!bad_v.empty()) {
      status_ = SascStatus::kDiverged;
      message_ = divergence_message(i + 1, "after the control step (46) " + bad_v, no_iterate);
      break;
    }
    v_ -= step_;  // eq. (46)
    last_ = 1 - last_;
    history_.push_back(IterationRecord{last().cost, grad_norm, dx, du, dv, a1, a2, measured_mse(last()), anderson_.used()});
    if (control_bounded_ || state_bounded_) {
      history_.back().outer = outer_loop ? outer_ : 0;
      history_.back().violation = std::max(control_violation(), state_violation());
    }
    if (settings_.noise != NoiseMode::kFresh && dx < settings_.eps && du < settings_.eps && dv < settings_.eps) {
      if (!outer_loop) {
        status_ = SascStatus::kConverged;
        break;
      }
      // The augmented Lagrangian's outer step: stop when the bounds hold, else update.
      int kw, iw;
      bool upper;
      const double state_violation = state_bounded_ ? worst_state_violation(last(), kw, iw, upper) : 0.0;
      const double control_violation = control_al_ ? worst_control_violation(last(), kw, iw, upper) : 0.0;
      const double violation = std::max(state_violation, control_violation);
      if (violation <= settings_.constraints.tol) {
        status_ = SascStatus::kConverged;
        break;
      }
      if (outer_ >= settings_.constraints.max_outer) {
        outer_exhausted = true;
        break;
      }
      update_multipliers(last());
      const ConstraintSettings& cs = settings_.constraints;
      if (state_violation > cs.tol && state_violation > 0.25 * last_state_violation)
        rho_ = std::min(cs.penalty_growth * rho_, cs.penalty_max);
      if (control_violation > cs.tol && control_violation > 0.25 * last_control_violation)
        rho_u_ = std::min(cs.penalty_growth * rho_u_, cs.penalty_max);
      last_state_violation = state_violation;
      last_control_violation = control_violation;
      ++outer_;
      anderson_.reset();  // the objective changed: earlier iterates are of another map
    }
  }
  int kw = 0, iw = 0, kc = 0, jc = 0;
  bool upper = true, upper_c = true;
  const double state_left = state_bounded_ && !history_.empty() ? worst_state_violation(last(), kw, iw, upper) : 0.0;
  const double control_left =
      control_al_ && !history_.empty() ? worst_control_violation(last(), kc, jc, upper_c) : 0.0;
  if (status_ == SascStatus::kMaxIterations && std::max(state_left, control_left) > settings_.constraints.tol) {
    // The bound left violated the most (relative to nothing: both in their own units).
    const bool state_worse = state_left >= control_left;
    const int k_at = state_worse ? kw : kc, entry = state_worse ? iw : jc;
    const bool up = state_worse ? upper : upper_c;
    const double bound = state_worse ? (up ? problem_.bounds.x_max(entry) : problem_.bounds.x_min(entry))
                                     : (up ? problem_.bounds.u_max(entry) : problem_.bounds.u_min(entry));
    write_message(message_, "stopped at %s = %d with the %s bound %s[%d] = %.6g violated by %.3g at k = %d (tol %.3g)",
                  outer_exhausted ? "max_outer" : "max_iter",
                  outer_exhausted ? settings_.constraints.max_outer : settings_.max_iter,
                  state_worse ? "state" : "control",
                  state_worse ? (up ? "x_max" : "x_min") : (up ? "u_max" : "u_min"), entry, bound,
                  std::max(state_left, control_left), k_at, settings_.constraints.tol);
  } else if (status_ == SascStatus::kMaxIterations) {
    if (settings_.noise == NoiseMode::kFresh)
      write_message(message_, "ran %d iterations on fresh noise (no fixed point to converge to)", iterations_);
    else
      write_message(message_, "stopped at max_iter = %d before the tolerance eps was met", settings_.max_iter);
  } else if (status_ == SascStatus::kConverged && outer_loop) {
    write_message(message_, "converged in %d iterations (%d outer), state bounds within %.3g, control bounds within %.3g",
                  iterations_, outer_, state_left, control_left);
  } else if (status_ == SascStatus::kConverged) {
    write_message(message_, "converged in %d iterations", iterations_);
  }
  // Cost statistics over the second half of the iterations (the SA estimate of eq. 25 in fresh mode),
  // as a running mean and a scaled sum of squares so that costs near the double range do not overflow.
  // No completed iteration (the first one diverged): no cost to average, +inf rather than a zero.
  cost_mean_ = cost_std_ = history_.empty() ? std::numeric_limits<double>::infinity() : 0.0;
  const std::size_t n = history_.size(), first = n / 2;
  if (n > 0) {
    for (std::size_t i = first; i < n; ++i) cost_mean_ += (history_[i].cost - cost_mean_) / double(i - first + 1);
    double scale = 0.0, sum = 0.0;
    for (std::size_t i = first; i < n; ++i) scale = std::max(scale, std::abs(history_[i].cost - cost_mean_));
    if (scale > 0.0)
      for (std::size_t i = first; i < n; ++i) sum += std::pow((history_[i].cost - cost_mean_) / scale, 2);
    cost_std_ = n - first > 1 ? scale * std::sqrt(sum / double(n - first - 1)) : 0.0;
  }
  elapsed_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return status_;
}

template <class Model>
double SascSolver<Model>::cost_and_gradient(const Eigen::VectorXd& v, Eigen::VectorXd& grad) {
  const Eigen::Index n = v_.size();
  if (v.size() != n) {
    const int nu = problem_.model.nu();
    throw std::invalid_argument(
        "v must have shape (" + std::to_string(problem_.N) + (nu == 1 ? ",)" : ", " + std::to_string(nu) + ")") +
        ", got " + std::to_string(v.size()) + " entries");
  }
  require_finite("v", v);
  penalty_on_ = control_penalty_on_ = false;  // J alone
  v_ = v;
  set_noise(true, nullptr);
  forward(nullptr, 0, 1.0, work());
  backward(work());
  const std::string problem = check(work(), std::numeric_limits<double>::infinity());
  if (!problem.empty())
    throw std::invalid_argument("v: the noise-free rollout under v overflows double precision (" + problem +
                                "), so J(v) and dJ/dv are not defined");
  grad = work().grad;
  return work().cost;
}

template <class Model>
double SascSolver<Model>::measured_mse(const SascPass<Model>& pass) noexcept {
  double s = 0.0;
  for (std::size_t k = 0; k < pass.y.size(); ++k) s += (pass.y[k] - pass.y_hat[k]).squaredNorm();
  return s / double(pass.y[0].size() * pass.y.size());
}

template <class Model>
double SascSolver<Model>::mse_measured() const noexcept {
  // Without a completed iteration pass() is the initial iterate, whose y and y_hat were never formed.
  return history_.empty() ? std::numeric_limits<double>::infinity() : measured_mse(last());
}

template <class Model>
typename Model::State SascSolver<Model>::est_rmse() const {
  const int nx = problem_.model.nx();
  if (history_.empty()) return State::Constant(nx, std::numeric_limits<double>::infinity());
  // An accepted pass has every state within `explode` (<= 1e10 by default), so the squares cannot overflow.
  const SascPass<Model>& pass = last();
  State sum = State::Zero(nx);
  for (std::size_t k = 0; k < pass.x_hat.size(); ++k) sum += (pass.x_hat[k] - pass.x_true[k]).cwiseAbs2();
  return (sum / double(pass.x_hat.size())).cwiseSqrt();
}

template <class Model>
double SascSolver<Model>::mse_true() const {
  if (history_.empty()) return std::numeric_limits<double>::infinity();
  double s = 0.0;
  for (std::size_t k = 0; k < last().y.size(); ++k)
    s += (problem_.model.output(last().x_true[k]) - last().y_hat[k]).squaredNorm();
  return s / double(problem_.model.ny() * last().y.size());
}

}  // namespace sasc
