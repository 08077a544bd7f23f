#include "sasc/sasc.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "sasc/validate.hpp"

namespace sasc {

void SascPass::resize(int N) {
  x_true.assign(N + 1, State::Zero());
  x_hat.assign(N + 1, State::Zero());
  x_bar.assign(N + 1, State::Zero());
  p.assign(N + 1, State::Zero());
  y.assign(N + 1, Output::Zero());
  y_hat.assign(N + 1, Output::Zero());
  A.assign(N, MatXX::Zero());
  B.assign(N, State::Zero());
  Q_xbar.assign(N + 1, State::Zero());
  v = Eigen::VectorXd::Zero(N);
  u = Eigen::VectorXd::Zero(N);
  grad = Eigen::VectorXd::Zero(N);
  cost = std::numeric_limits<double>::infinity();
}

void SascPass::reset(const State& x0bar) {
  for (auto* traj : {&x_true, &x_bar, &p, &B, &Q_xbar})
    for (auto& s : *traj) s.setZero();
  for (auto& s : x_hat) s = x0bar;
  for (auto* traj : {&y, &y_hat})
    for (auto& s : *traj) s.setZero();
  for (auto& a : A) a.setZero();
  v.setZero();
  u.setZero();
  grad.setZero();
  cost = std::numeric_limits<double>::infinity();  // no pass was run: there is no cost to report
}

namespace {
int checked_horizon(int N) {
  require_horizon("N", N);
  return N;
}
LqrSolution upright_lqr(const CartPole& model, const MatXX& Q, double R) {
  State next, B;
  MatXX A;
  model.step_jacobians(State::Zero(), 0.0, next, A, B);
  if (!A.allFinite() || !B.allFinite())
    throw std::invalid_argument(
        "M, m, l, g, tau: the model's Jacobians at the upright equilibrium are not finite in double precision");
  require_positive("R", R);
  LqrSolution sol = solve_dare(A, B, Q, 2.0 * R);
  if (!sol.converged || !sol.K.allFinite())
    throw std::invalid_argument(
        "Q, R: the Riccati equation at the upright equilibrium did not converge for this model and Q, R");
  return sol;
}
/// G Q_w G' (symmetrised as the Python layer's `ekf` does); zero when the EKF is not used, so that
/// a problem the SA estimator can solve is not refused for a covariance it never reads.
MatXX ekf_process_noise(const NoiseParams& noise, StateEstimator estimator) {
  if (estimator != StateEstimator::kEkf) return MatXX::Zero();
  const MatXX Qp = noise.G * noise.Q_w * noise.G.transpose();
  return 0.5 * Qp + 0.5 * Qp.transpose();
}
}  // namespace

SascSolver::SascSolver(const SascProblem& problem, const SascSettings& settings)
    : problem_(problem),
      settings_(settings),
      model_(problem.model),
      noise_(problem.noise),
      estimator_(problem.noise.M0, problem.noise.R_eta, checked_horizon(problem.N), settings.estimator_rule,
                 settings.adam),
      ekf_(problem.noise.M0, ekf_process_noise(problem.noise, settings.estimator), problem.noise.R_eta),
      lqr_(upright_lqr(model_, problem.Q, problem.R)) {
  require_finite("x0", problem_.x0bar);
  require_positive("R", problem_.R);
  if (problem_.S_from_dare) problem_.S = lqr_.P;
  require_covariance("S", problem_.S, kNx, false);
  validate(settings_);
  K_ = settings_.variant == Variant::kStabilized ? lqr_.K : RowX::Zero();
  const int N = problem_.N;
  draw_.resize(N);
  G_w_.assign(N, State::Zero());
  passes_[0].resize(N);
  passes_[1].resize(N);
  v_ = Eigen::VectorXd::Zero(N);
  step_ = Eigen::VectorXd::Zero(N);
  adam_m_ = Eigen::VectorXd::Zero(N);
  adam_s_ = Eigen::VectorXd::Zero(N);
  const int m = std::max(settings_.anderson_depth, 1);
  aa_dv_ = Eigen::MatrixXd::Zero(N, m);
  aa_df_ = Eigen::MatrixXd::Zero(N, m);
  aa_v_prev_ = Eigen::VectorXd::Zero(N);
  aa_f_prev_ = Eigen::VectorXd::Zero(N);
  aa_gram_ = SmallMat::Zero(m, m);
  aa_rhs_ = SmallVec::Zero(m);
  aa_gamma_ = SmallVec::Zero(m);
  history_.reserve(settings_.max_iter);
}

void SascSolver::set_noise(bool clear, Rng* rng) {
  if (clear) {
    draw_.clear(problem_.x0bar);
    for (auto& gw : G_w_) gw.setZero();
    return;
  }
  draw_.draw(noise_, problem_.x0bar, settings_.random_x0, *rng);
  for (int k = 0; k < problem_.N; ++k) G_w_[k].noalias() = problem_.noise.G * draw_.w[k];
}

void SascSolver::forward(const Trajectory<State>* xhat_prev, int iter, double a1, SascPass& out) {
  const int N = problem_.N;
  const MatXX& Q = problem_.Q;
  const RowX K = K_;
  State x = draw_.x0;
  State prediction = problem_.x0bar;  // xbar(0) = x0bar
  const bool ekf = settings_.estimator == StateEstimator::kEkf;
  double cost = 0.0;
  out.v = v_;
  for (int k = 0; k <= N; ++k) {
    out.x_true[k] = x;
    out.y[k] = CartPole::output(x) + draw_.eta[k];  // eq. (22)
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
    out.y_hat[k] = CartPole::output(out.x_hat[k]);  // eq. (32)
    out.Q_xbar[k].noalias() = Q * prediction;
    if (k == N) break;
    const double u = v_(k) - K.dot(out.x_hat[k]);
    out.u(k) = u;
    // The plant (eq. 21) and the prediction with its Jacobians (eq. 37) share u: one paired evaluation.
    State x_next;
    model_.step_pair_jacobians(x, out.x_hat[k], u, x_next, prediction, out.A[k], out.B[k]);
    cost += 0.5 * out.x_bar[k].dot(out.Q_xbar[k]) + problem_.R * u * u;  // eq. (42)
    x = x_next + G_w_[k];
  }
  out.cost = cost + 0.5 * out.x_bar[N].dot(problem_.S * out.x_bar[N]);  // eqs. (33), (41)
}

void SascSolver::backward(SascPass& out) const {
  const int N = problem_.N;
  const double r2 = 2.0 * problem_.R;
  const State Kt = K_.transpose();
  out.p[N].noalias() = problem_.S * out.x_bar[N];  // eq. (40)
  for (int k = N - 1; k >= 0; --k) {
    // Stationary condition (45); with u = v - K xhat the same expression is dJ/dv.
    out.grad(k) = r2 * out.u(k) + out.B[k].dot(out.p[k + 1]);
    // Costate (38) on the closed loop: Q xbar + (A - BK)' p(k+1), with dL/dx gaining -2R u K'.
    // Equal to Q xbar + A' p(k+1) - grad(k) K', but with only one 4x4 product on the chain from
    // p(k+1) to p(k); A - BK does not depend on p and overlaps with the previous step.
    // A - BK in row-major order, so that its transpose times p(k+1) is a sum of packed columns:
    // as dot products the entries of p(k) were written one by one and read back as packets one
    // step later, which stalled store forwarding (perf annotate: 40% of the sweep).
    const Eigen::Matrix<double, kNx, kNx, Eigen::RowMajor> A_cl = out.A[k] - out.B[k] * K_;
    out.p[k] = out.Q_xbar[k] - (r2 * out.u(k)) * Kt;
    out.p[k].noalias() += A_cl.transpose() * out.p[k + 1];
  }
}

double SascSolver::control_step(const SascPass& pass, int iter, double a2) {
  double dv = 0.0;
  const double r2 = 2.0 * problem_.R;
  for (int k = 0; k < problem_.N; ++k) {
    const double g = pass.grad(k);
    double d = g;
    if (settings_.step_rule == StepRule::kNewton) {
      d = g / (r2 + pass.B[k].dot(lqr_.P * pass.B[k]));
    } else if (settings_.step_rule == StepRule::kAdam) {
      d = adam_direction(g, adam_m_(k), adam_s_(k), iter + 1, settings_.adam);
    }
    step_(k) = a2 * d;
    dv = std::max(dv, std::abs(step_(k)));
  }
  return dv;
}

bool SascSolver::anderson_active() const noexcept {
  return settings_.anderson_depth > 0 && settings_.noise != NoiseMode::kFresh && settings_.step_rule != StepRule::kAdam;
}

double SascSolver::anderson_step() {
  // Residual f = -step (the plain iteration is v <- v + f). Type-II Anderson (Walker & Ni 2011):
  // gamma = argmin |f - dF gamma|, v_next = v + f - (dV + dF) gamma.
  const int m = settings_.anderson_depth;
  const double f_norm = step_.norm();
  bool restart = false;
  if (aa_has_prev_) {
    if (f_norm > 2.0 * aa_f_prev_.norm()) {
      restart = true;  // the residual grew: forget the history and take the plain step
    } else {
      aa_dv_.col(aa_head_) = v_ - aa_v_prev_;
      aa_df_.col(aa_head_) = -step_ - aa_f_prev_;
      aa_head_ = (aa_head_ + 1) % m;
      aa_count_ = std::min(aa_count_ + 1, m);
    }
  }
  aa_v_prev_ = v_;
  aa_f_prev_ = -step_;
  aa_has_prev_ = true;
  if (restart) aa_count_ = aa_head_ = 0;
  const int c = aa_count_;
  aa_used_ = 0;
  if (c == 0) return step_.cwiseAbs().maxCoeff();
  // Normal equations of the least squares, with a relative ridge so that nearly parallel columns
  // (late in the iteration) stay solvable. Column dot products: no temporaries, no allocation.
  aa_gram_.resize(c, c);
  aa_rhs_.resize(c);
  for (int a = 0; a < c; ++a) {
    for (int b = 0; b <= a; ++b) aa_gram_(a, b) = aa_gram_(b, a) = aa_df_.col(a).dot(aa_df_.col(b));
    aa_rhs_(a) = -aa_df_.col(a).dot(step_);
  }
  const double ridge = 1e-12 * aa_gram_.diagonal().sum() + std::numeric_limits<double>::min();
  aa_gram_.diagonal().array() += ridge;
  aa_ldlt_.compute(aa_gram_);
  aa_gamma_.resize(c);
  aa_gamma_ = aa_ldlt_.solve(aa_rhs_);
  if (aa_ldlt_.info() != Eigen::Success || !aa_gamma_.allFinite()) {
    aa_count_ = aa_head_ = 0;
    return step_.cwiseAbs().maxCoeff();
  }
  // step = -(f - (dV + dF) gamma) = step_ + (dV + dF) gamma, accumulated column by column.
  for (int a = 0; a < c; ++a) step_ += aa_gamma_(a) * (aa_dv_.col(a) + aa_df_.col(a));
  aa_used_ = c;
  return step_.cwiseAbs().maxCoeff();
}

namespace {
std::string format_value(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}
template <class Seq>
std::string scan(const char* name, const Seq& seq, int n, double limit) {
  for (int k = 0; k < n; ++k) {
    const double a = seq(k);
    if (!std::isfinite(a)) return std::string(name) + " became non-finite at k = " + std::to_string(k);
    if (a > limit)
      return std::string(name) + " exploded at k = " + std::to_string(k) + " (" + format_value(a) + " > " +
             format_value(limit) + ")";
  }
  return "";
}
/// True when all n entries from `a` on are finite and at most `limit` in magnitude (NaN fails).
/// The sum of magnitudes (Eigen's vectorised reduction) decides the common case with one read per
/// entry; only when it exceeds the limit (or overflows) are the entries compared one by one.
bool all_within(const double* a, std::size_t n, double limit) noexcept {
  const double l = std::min(limit, std::numeric_limits<double>::max());  // so that an infinite entry fails
  const Eigen::Map<const Eigen::ArrayXd> v(a, Eigen::Index(n));
  if (v.abs().sum() <= l) return true;
  bool ok = true;
  for (std::size_t i = 0; i < n; ++i) ok = ok && std::abs(a[i]) <= l;
  return ok;
}
template <class T>
bool all_within(const Trajectory<T>& t, double limit) noexcept {
  static_assert(sizeof(T) == sizeof(double) * T::SizeAtCompileTime, "trajectory entries must be contiguous");
  return all_within(t.data()->data(), t.size() * T::SizeAtCompileTime, limit);
}
}  // namespace

std::string SascSolver::check(const SascPass& pass, double lim) const {
  const int N = problem_.N;
  if (all_within(pass.x_true, lim) && all_within(pass.x_hat, lim) && all_within(pass.x_bar, lim) &&
      all_within(pass.y, lim) && all_within(pass.u.data(), N, lim) && all_within(pass.p, lim * lim) &&
      all_within(pass.grad.data(), N, lim * lim) && std::isfinite(pass.cost))
    return "";
  // Something is wrong: find the first offender, in the order below, for the message.
  std::string m;
  auto inf_norm = [](const State& s) { return s.allFinite() ? s.cwiseAbs().maxCoeff() : NAN; };
  if (!(m = scan("the true state x_true", [&](int k) { return inf_norm(pass.x_true[k]); }, N + 1, lim)).empty()) return m;
  if (!(m = scan("the state estimate x_hat", [&](int k) { return inf_norm(pass.x_hat[k]); }, N + 1, lim)).empty()) return m;
  if (!(m = scan("the predicted state x_bar", [&](int k) { return inf_norm(pass.x_bar[k]); }, N + 1, lim)).empty()) return m;
  auto out_norm = [](const Output& y) { return y.allFinite() ? y.cwiseAbs().maxCoeff() : NAN; };
  if (!(m = scan("the measured output y", [&](int k) { return out_norm(pass.y[k]); }, N + 1, lim)).empty()) return m;
  if (!(m = scan("the control u", [&](int k) { return std::abs(pass.u(k)); }, N, lim)).empty()) return m;
  if (!(m = scan("the costate p", [&](int k) { return inf_norm(pass.p[k]); }, N + 1, lim * lim)).empty()) return m;
  if (!(m = scan("the gradient dH/du", [&](int k) { return std::abs(pass.grad(k)); }, N, lim * lim)).empty()) return m;
  if (!std::isfinite(pass.cost)) return "the cost J became non-finite";
  return "";
}

SascStatus SascSolver::solve() {
  const auto t0 = std::chrono::steady_clock::now();
  const int N = problem_.N;
  v_.setZero();
  adam_m_.setZero();
  adam_s_.setZero();
  aa_count_ = aa_head_ = 0;
  aa_has_prev_ = false;
  estimator_.reset();
  history_.clear();
  Rng rng(settings_.seed);
  set_noise(settings_.noise == NoiseMode::kNone, &rng);
  // xhat(k)^(0) = x0bar, u^(0) = 0; both buffers, so that no earlier solve shows through.
  passes_[0].reset(problem_.x0bar);
  passes_[1].reset(problem_.x0bar);
  status_ = SascStatus::kMaxIterations;
  message_.clear();
  iterations_ = 0;
  const char* no_iterate = "; no finite iterate to report: the result is the initial iterate (x_hat = x0, u = 0, the rest zeros) and the cost is inf";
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
    backward(work());
    const std::string problem = check(work(), settings_.explode);
    if (!problem.empty()) {
      status_ = SascStatus::kDiverged;
      message_ = "diverged at iteration " + std::to_string(i + 1) + ": " + problem +
                 (i == 0 ? no_iterate : "; the result is the last finite iterate");
      break;
    }
    double dx = 0.0;
    for (int k = 0; k <= N; ++k) dx = std::max(dx, (work().x_hat[k] - last().x_hat[k]).cwiseAbs().maxCoeff());
    const double du = i == 0 ? std::numeric_limits<double>::infinity() : (work().u - last().u).cwiseAbs().maxCoeff();
    const double grad_norm = work().grad.cwiseAbs().maxCoeff();
    // dv: the larger of the plain step (46) and the step taken, so that a short accelerated step
    // alone never counts as convergence.
    double dv = control_step(work(), i, a2);
    aa_used_ = 0;
    if (anderson_active()) dv = std::max(dv, anderson_step());
    // The step must leave v finite and within `explode`; otherwise this pass is not accepted.
    const auto v_problem = [&] {
      return scan("the control parameter v", [&](int k) { return std::abs(v_(k) - step_(k)); }, N, settings_.explode);
    };
    std::string bad_v = v_problem();
    if (!bad_v.empty() && anderson_active()) {
      // An extrapolation too far: forget the history and take the plain step instead.
      aa_count_ = aa_head_ = aa_used_ = 0;
      dv = control_step(work(), i, a2);
      bad_v = v_problem();
    }
    if (!bad_v.empty()) {
      status_ = SascStatus::kDiverged;
      message_ = "diverged at iteration " + std::to_string(i + 1) + ": after the control step (46) " + bad_v +
                 (i == 0 ? no_iterate : "; the result is the last finite iterate");
      break;
    }
    v_ -= step_;  // eq. (46)
    last_ = 1 - last_;
    history_.push_back(IterationRecord{last().cost, grad_norm, dx, du, dv, a1, a2, measured_mse(last()), aa_used_});
    if (settings_.noise != NoiseMode::kFresh && dx < settings_.eps && du < settings_.eps && dv < settings_.eps) {
      status_ = SascStatus::kConverged;
      break;
    }
  }
  if (status_ == SascStatus::kMaxIterations)
    message_ = settings_.noise == NoiseMode::kFresh
                   ? "ran " + std::to_string(iterations_) + " iterations on fresh noise (no fixed point to converge to)"
                   : "stopped at max_iter = " + std::to_string(settings_.max_iter) + " before the tolerance eps was met";
  else if (status_ == SascStatus::kConverged)
    message_ = "converged in " + std::to_string(iterations_) + " iterations";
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

double SascSolver::cost_and_gradient(const Eigen::VectorXd& v, Eigen::VectorXd& grad) {
  if (v.size() != problem_.N)
    throw std::invalid_argument("v must have shape (" + std::to_string(problem_.N) + ",), got (" +
                                std::to_string(v.size()) + ",)");
  require_finite("v", v);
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

double SascSolver::measured_mse(const SascPass& pass) noexcept {
  double s = 0.0;
  for (std::size_t k = 0; k < pass.y.size(); ++k) s += (pass.y[k] - pass.y_hat[k]).squaredNorm();
  return s / double(kNy * pass.y.size());
}

double SascSolver::mse_measured() const noexcept {
  // Without a completed iteration pass() is the initial iterate, whose y and y_hat were never formed.
  return history_.empty() ? std::numeric_limits<double>::infinity() : measured_mse(last());
}

State SascSolver::est_rmse() const noexcept {
  if (history_.empty()) return State::Constant(std::numeric_limits<double>::infinity());
  // An accepted pass has every state within `explode` (<= 1e10 by default), so the squares cannot overflow.
  const SascPass& pass = last();
  State sum = State::Zero();
  for (std::size_t k = 0; k < pass.x_hat.size(); ++k) sum += (pass.x_hat[k] - pass.x_true[k]).cwiseAbs2();
  return (sum / double(pass.x_hat.size())).cwiseSqrt();
}

double SascSolver::mse_true() const noexcept {
  if (history_.empty()) return std::numeric_limits<double>::infinity();
  double s = 0.0;
  for (std::size_t k = 0; k < last().y.size(); ++k)
    s += (CartPole::output(last().x_true[k]) - last().y_hat[k]).squaredNorm();
  return s / double(kNy * last().y.size());
}

}  // namespace sasc
