#pragma once
// Definitions of mpc.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "sasc/lqr.hpp"
#include "sasc/mpc.hpp"
#include "sasc/validate.hpp"

namespace sasc {

namespace detail {
/// A closed-loop warm start with a control beyond this magnitude is not used (an overflowing rollout).
constexpr double kWarmStartLimit = 1e10;

template <class Model>
SascProblem<Model> mpc_inner_problem(const SascProblem<Model>& problem, const MpcSettings& settings) {
  validate(settings);  // first: the horizon is checked with its own name before the problem's N
  SascProblem<Model> inner = problem;
  inner.N = settings.horizon;
  inner.S_from_dare = true;  // the usual receding-horizon terminal cost: the infinite-horizon cost-to-go
  inner.bounds.resize(problem.model.nx(), problem.model.nu());
  validate_problem(inner);
  return inner;
}
}  // namespace detail

template <class Model>
MpcController<Model>::MpcController(const SascProblem<Model>& problem, const MpcSettings& settings)
    : inner_(detail::mpc_inner_problem(problem, settings)), settings_(settings) {
  const Model& model = inner_.model;
  const int nx = model.nx(), nu = model.nu();
  // The interrupt checks are the caller's (the Monte Carlo runner polls its own): none inside.
  settings_.sasc.interrupt = nullptr;
  settings_.ddp.interrupt = nullptr;
  K_lqr_ = equilibrium_lqr(model, inner_.Q, inner_.R, true).K;
  if (settings_.solver == MpcSolver::kSasc)
    sasc_.emplace(inner_, settings_.sasc);
  else
    ddp_.emplace(inner_, settings_.ddp);
  inner_.S = sasc_ ? sasc_->problem().S : ddp_->problem().S;
  inner_.S_from_dare = false;
  control_bounds_ = inner_.bounds.has_control_bounds();
  state_bounds_ = inner_.bounds.has_state_bounds();
  warm_ = Eigen::VectorXd::Zero(Eigen::Index(inner_.N) * nu);
  (void)nx;
}

template <class Model>
typename Model::Control MpcController<Model>::fallback(const State& x0) const {
  const Model& model = inner_.model;
  Control u = model.u_eq();
  u.noalias() -= K_lqr_ * (x0 - model.x_eq());
  return u;
}

template <class Model>
typename Model::Control MpcController<Model>::operator()(int /*k: the horizon recedes, it does not shrink*/,
                                                         const State& xhat) {
  const auto t0 = std::chrono::steady_clock::now();
  const int nu = inner_.model.nu();
  const Eigen::Index n = warm_.size(), tail = n - nu;
  Control u = sized<Control>(nu);
  bool failed = false;
  if (!xhat.allFinite()) {
    // Nothing to solve from: the fallback law on xhat, non-finite, so the episode says it diverged.
    u = fallback(xhat);
    failed = true;
    last_status_ = SascStatus::kDiverged;
  } else {
    State x0 = xhat;
    if (state_bounds_) x0 = x0.cwiseMax(inner_.bounds.x_min).cwiseMin(inner_.bounds.x_max);
    const Eigen::VectorXd* init = settings_.warm_start && have_warm_ ? &warm_ : nullptr;
    const Eigen::VectorXd* solution = nullptr;
    if (sasc_) {
      sasc_->set_initial_mean(x0);
      last_status_ = sasc_->solve(init);
      counters_.iterations += sasc_->iterations();
      u = sasc_->pass().u.head(nu);  // u(0) = v(0) - K (xhat(0) - x_eq), xhat(0) = x0 (eq. 40)
      solution = &sasc_->v();
    } else {
      if (init) shift_ddp_policy(x0);  // from the previous solution, which the solver still holds
      ddp_->set_initial_state(x0);
      last_status_ = ddp_->solve(init);
      counters_.iterations += ddp_->iterations();
      u = ddp_->u().head(nu);
      solution = &ddp_->u();
    }
    ++counters_.solves;
    if (last_status_ == SascStatus::kInterrupted) {
      // The caller is stopping: a finite control, no warm start, nothing counted as a fallback.
      have_warm_ = false;
      last_fallback_ = true;
      u = fallback(x0);
      if (control_bounds_) u = inner_.bounds.clamp(u);
      return u;
    }
    failed = last_status_ == SascStatus::kDiverged || !u.allFinite();
    if (failed) {
      u = fallback(x0);
    } else if (settings_.warm_start && sasc_) {
      // Shifted by one step, the last entry repeated: the next problem starts one step later. (With
      // the stabilised variant v is the feedforward of u = v - K xhat: the shifted v is already a
      // closed-loop start from wherever the next estimate lands.)
      warm_.head(tail) = solution->tail(tail);
      warm_.tail(nu) = solution->tail(nu);
    }
  }
  if (failed) {
    have_warm_ = false;
    ++counters_.fallbacks;
  } else {
    have_warm_ = settings_.warm_start;
  }
  last_fallback_ = failed;
  if (control_bounds_) {
    // A finite estimate so large that the fallback law overflows (|xhat| near 1e308) gives inf or
    // NaN: inf is clamped to its bound, NaN (which would pass the clamp) is taken as 0 first.
    if (!u.allFinite() && xhat.allFinite()) u = u.unaryExpr([](double v) { return std::isnan(v) ? 0.0 : v; });
    u = inner_.bounds.clamp(u);
  }
  counters_.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return u;
}

template <class Model>
void MpcController<Model>::shift_ddp_policy(const State& x0) {
  // iLQR's solution is an affine policy u(k) - K(k) (x - x(k)) about its trajectory: rolled out one
  // step later from the new x0 it starts the next solve where the previous optimum's feedback would
  // take it, not where the open-loop shifted controls would (which the noise has moved off the
  // optimum: eight times the iterations, bench/README.md). The last entry repeats the last gain's
  // law about the last state; the controls are clamped into the control bounds. Should that rollout
  // leave the finite numbers (an estimate far off the previous trajectory), the open-loop shift
  // (last entry repeated) is the start instead: it is finite, the previous solution's.
  const Model& model = inner_.model;
  const int H = inner_.N, nu = model.nu();
  const Eigen::VectorXd& u = ddp_->u();
  const Trajectory<State>& xs = ddp_->x();
  const Trajectory<MatUX>& K = ddp_->K();
  State x = x0;
  for (int j = 0; j < H; ++j) {
    const int k = std::min(j + 1, H - 1);
    Control uj = u.segment(Eigen::Index(k) * nu, nu);
    uj.noalias() -= K[k] * (x - xs[std::min(j + 1, H)]);
    if (control_bounds_) uj = inner_.bounds.clamp(uj);
    warm_.segment(Eigen::Index(j) * nu, nu) = uj;
    if (j + 1 < H) x = model.step(x, uj);
  }
  if (!warm_.allFinite() || !(warm_.cwiseAbs().maxCoeff() <= detail::kWarmStartLimit)) {
    const Eigen::Index tail = warm_.size() - nu;
    warm_.head(tail) = u.tail(tail);
    warm_.tail(nu) = u.tail(nu);
  }
}

template <class Model>
void MpcController<Model>::validate(int /*N*/, int nx, int nu) const {
  const Model& model = inner_.model;
  if (model.nx() != nx || model.nu() != nu)
    throw std::invalid_argument("policy: the MPC controller's model has nx = " + std::to_string(model.nx()) +
                                ", nu = " + std::to_string(model.nu()) + ", the problem's nx = " + std::to_string(nx) +
                                ", nu = " + std::to_string(nu));
}

}  // namespace sasc
