#pragma once
// Definitions of estimator.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <Eigen/Cholesky>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "sasc/divergence.hpp"
#include "sasc/estimator.hpp"
#include "sasc/validate.hpp"

namespace sasc {

namespace detail {
/// Validates N, and that the Adam buffers fit in memory, before they are sized from it.
template <class Model>
int checked_horizon(int N, const Model& model) {
  require_horizon("N", N);
  require_memory("N, model", "an estimator of N = " + std::to_string(N) + " steps for the " + std::to_string(model.nx()) +
                                 "-state " + model.name() + " model",
                 Estimator<Model>::memory_bytes(N, model.nx()), "shorten the horizon");
  return N;
}

/// Empty when x (time step k) is finite with every entry within `limit`, otherwise what is wrong
/// with it, worded as every solver's divergence messages are (divergence.hpp).
template <class State>
std::string state_problem(const char* name, const State& x, int k, double limit) {
  std::string m = first_divergence(name, [&](int) { return inf_norm_or_nan(x); }, 1, limit);
  const std::string at_zero = " at k = 0";
  const std::size_t pos = m.find(at_zero);
  if (pos != std::string::npos) m.replace(pos, at_zero.size(), " at k = " + std::to_string(k));
  return m;
}
}  // namespace detail

template <class Model>
Estimator<Model>::Estimator(const Model& model, const MatXX& M0, const MatYY& R_eta, int N, StepRule rule,
                            const AdamParams& adam)
    : model_(model),
      linear_(model.linear_output()),
      rule_(rule),
      adam_(adam),
      m_(detail::checked_horizon(N, model) + 1, State::Zero(model.nx())),
      s_(N + 1, State::Zero(model.nx())) {
  const int nx = model.nx(), ny = model.ny();
  require_covariance("M0", M0, nx, true);
  require_covariance("R_eta", R_eta, ny, true);
  require_step_rule("estimator step rule", rule);
  require_adam(adam);
  M0inv_ = M0.llt().solve(MatXX::Identity(nx, nx));
  Rinv_ = R_eta.llt().solve(MatYY::Identity(ny, ny));
  const MatYX C = model_.output_jacobian(model_.x_eq());
  const MatXX H = M0inv_ + C.transpose() * Rinv_ * C;
  Hinv_ = H.llt().solve(MatXX::Identity(nx, nx));
  Wx_ = Hinv_ * M0inv_;
  Wy_ = Hinv_ * C.transpose() * Rinv_;
  if (!M0inv_.allFinite()) throw std::invalid_argument("M0 is too close to singular to invert in double precision");
  if (!Rinv_.allFinite()) throw std::invalid_argument("R_eta is too close to singular to invert in double precision");
  if (!Hinv_.allFinite())
    throw std::invalid_argument("M0, R_eta: the Hessian of J_sse, M0^-1 + C'R_eta^-1 C, cannot be inverted in double precision");
  if (!Wx_.allFinite() || !Wy_.allFinite())
    throw std::invalid_argument("M0, R_eta: the estimator gains H^-1 M0^-1 and H^-1 C'R_eta^-1 overflow double precision");
}

template <class Model>
double Estimator<Model>::loss(const State& xhat, const State& xbar, const Output& y) const {
  const State dx = xhat - xbar;
  const Output r = y - model_.output(xhat);
  return 0.5 * dx.dot(M0inv_ * dx) + 0.5 * r.dot(Rinv_ * r);
}

template <class Model>
typename Model::State Estimator<Model>::gradient(const State& xhat, const State& xbar, const Output& y) const {
  const Output r = Rinv_ * (y - model_.output(xhat));
  State g = M0inv_ * (xhat - xbar);
  g.noalias() -= model_.output_jacobian(xhat).transpose() * r;
  return g;
}

template <class Model>
typename Model::State Estimator<Model>::gauss_newton(const State& xbar, const Output& y) const {
  const MatYX C = model_.output_jacobian(xbar);
  const MatXX H = M0inv_ + C.transpose() * Rinv_ * C;
  const State g = C.transpose() * (Rinv_ * (y - model_.output(xbar)));
  return xbar + H.llt().solve(g);
}

template <class Model>
typename Model::State Estimator<Model>::step(int k, int i, const State& xhat, const State& xbar, const Output& y,
                                             double a1) {
  if (rule_ == StepRule::kNewton) {
    const State x_map = map_estimate(xbar, y);
    return a1 == 1.0 ? x_map : State(xhat + a1 * (x_map - xhat));
  }
  const State g = gradient(xhat, xbar, y);
  switch (rule_) {
    case StepRule::kAdam: {
      State d = sized<State>(xhat.size());
      for (int j = 0; j < xhat.size(); ++j) d(j) = adam_direction(g(j), m_[k](j), s_[k](j), i + 1, adam_);
      return xhat - a1 * d;
    }
    default:
      return xhat - a1 * g;
  }
}

template <class Model>
void Estimator<Model>::reset() noexcept {
  for (auto& v : m_) v.setZero();
  for (auto& v : s_) v.setZero();
}

template <class Model>
EstimateRun<Model> run_estimator(const Model& model, Estimator<Model>& estimator, const typename Model::State& x0bar,
                                 const Trajectory<typename Model::Output>& y, const Eigen::VectorXd& u,
                                 const GainSequence& a1, double eps, int max_iter, double explode,
                                 const InterruptCheck& interrupt, InitialEstimate initial) {
  SASC_MODEL_TYPES(Model);
  const int nu = model.nu();
  if (u.size() % nu != 0)
    throw std::invalid_argument("u must have N x " + std::to_string(nu) + " entries, got " + std::to_string(u.size()));
  require_horizon("N (the length of u)", u.size() / nu);
  const int N = static_cast<int>(u.size() / nu);
  if (N > estimator.horizon())
    throw std::invalid_argument("u has N = " + std::to_string(N) + " entries but the estimator was built for N = " +
                                std::to_string(estimator.horizon()));
  if (static_cast<int>(y.size()) != N + 1)
    throw std::invalid_argument("y must have N + 1 = " + std::to_string(N + 1) + " rows, got " + std::to_string(y.size()));
  require_positive("explode", explode);
  for (int k = 0; k <= N; ++k) require_bounded("y(" + std::to_string(k) + ")", y[k], explode);
  require_finite("x0", x0bar);
  require_finite("u", u);
  require_gain("a1", a1);
  require_positive("eps", eps);
  require_iterations("max_iter", max_iter);
  require_shape("x0", x0bar, model.nx(), 1);
  require_memory("N, model", "an estimation run of N = " + std::to_string(N) + " steps for the " +
                                 std::to_string(model.nx()) + "-state " + model.name() + " model",
                 trajectory_bytes<State>(4 * (N + 1.0), model.nx()) + double(max_iter) * sizeof(double),
                 "shorten the horizon");
  EstimateRun<Model> run;
  run.x_hat.assign(N + 1, x0bar);
  run.x_bar.assign(N + 1, x0bar);
  // The sweep writes into these; they replace x_hat, x_bar only once the whole sweep is finite.
  Trajectory<State> x_hat(N + 1, x0bar), x_bar(N + 1, x0bar);
  run.dx.reserve(max_iter);
  estimator.reset();
  for (int i = 0; i < max_iter && !run.converged; ++i) {
    if (interrupt && interrupt()) {
      run.interrupted = true;
      run.message = "interrupted before iteration " + std::to_string(i + 1) + "; the estimates are the last iterate";
      return run;
    }
    run.iterations = i + 1;  // started: a message naming "iteration i" names this one
    double dx = 0.0;
    State prediction = x0bar;
    for (int k = 0; k <= N; ++k) {
      std::string problem = detail::state_problem("the prior x_bar", prediction, k, explode);
      if (problem.empty()) {
        x_bar[k] = prediction;
        x_hat[k] = k == 0 && initial == InitialEstimate::kPrior
                       ? x0bar  // eq. (40)
                       : estimator.step(k, i, run.x_hat[k], prediction, y[k], a1.at(i));  // eq. (31)
        problem = detail::state_problem("the state estimate x_hat", x_hat[k], k, explode);
      }
      if (!problem.empty()) {
        run.diverged = true;
        run.message = "diverged at iteration " + std::to_string(i + 1) + ": " + problem +
                      (i == 0 ? "; no finite iterate to report: the estimates are x0 everywhere"
                              : "; the estimates are the last finite iterate");
        return run;
      }
      dx = std::max(dx, (x_hat[k] - run.x_hat[k]).cwiseAbs().maxCoeff());
      if (k < N) prediction = model.step(x_hat[k], Control(Eigen::Map<const Control>(u.data() + Eigen::Index(k) * nu, nu)));
    }
    std::swap(run.x_hat, x_hat);
    std::swap(run.x_bar, x_bar);
    run.dx.push_back(dx);
    run.converged = dx < eps;
  }
  run.message = run.converged ? "converged in " + std::to_string(run.iterations) + " iterations"
                              : "stopped at max_iter = " + std::to_string(max_iter) + " before the tolerance eps was met";
  return run;
}

}  // namespace sasc
