#pragma once
/// \file mpc.hpp
/// Receding-horizon control (MPC) with the state estimator in the loop: at every step k the
/// controller takes the current estimate xhat(k), solves the noise-free problem of H steps from it
/// (the model, Q, R, the DARE solution P as the terminal weight S, the bounds) with SASC or iLQR/DDP,
/// and applies the first control. A policy of the Monte Carlo runner's shape (policy.hpp).

#include <optional>

#include "sasc/ilqr.hpp"
#include "sasc/model.hpp"
#include "sasc/policy.hpp"
#include "sasc/problem.hpp"
#include "sasc/sasc.hpp"
#include "sasc/settings.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// One controller per thread (it keeps its warm start and counters); copy it for another thread.
///
/// Each call: x0 = xhat projected into the state bounds [x_min, x_max] (the inner solvers refuse
/// an initial state outside them; an estimate a little outside a bound is the nearest feasible
/// state); the inner solver's initial state is set to x0 and the problem solved, warm-started
/// (settings.warm_start) from the previous step's solution shifted by one step, else cold (SASC
/// from v = u_eq, iLQR from the LQR rollout). SASC's shift is of v, last entry repeated (with the
/// stabilised variant v is the feedforward of u = v - K xhat, so the start is closed-loop already);
/// iLQR's is of its affine policy u(k) - K(k) (x - x(k)), rolled out from x0 (the open-loop shifted
/// controls took eight times the iterations from a noisy estimate; bench/README.md). The control
/// returned is the solution's first, clamped into the control bounds.
///
/// Fallback: when the inner solve diverges (status kDiverged), its first control is not finite or
/// xhat itself is not finite, the control is the equilibrium LQR law u = u_eq - K (x0 - x_eq) (K the
/// DARE gain of the model at its equilibrium with Q and r = 2R, the gain the stabilised SASC variant
/// uses), clamped; the warm start is forgotten, and the step counted in counters().fallbacks. A
/// solve stopped at max_iter is not a failure: its last iterate is used (a finite, improving one).
/// A non-finite xhat gives a non-finite control (the episode then goes non-finite and says so).
///
/// The step index k is not used: the horizon recedes with constant length H, it does not shrink
/// towards the episode's end. For a fixed-size model a call allocates nothing.
template <class Model>
class MpcController {
 public:
  SASC_MODEL_TYPES(Model);
  /// The inner problem is `problem`'s model, noise (read by SASC only with settings.sasc.noise not
  /// none), x0bar (the first initial state, checked against the bounds), Q, R and bounds, with
  /// N = settings.horizon and S_from_dare (problem.S is not used). Throws std::invalid_argument
  /// naming the field (validate(MpcSettings), the problem's checks, the DARE not converging).
  MpcController(const SascProblem<Model>& problem, const MpcSettings& settings);

  /// The check the inner solver runs before each of its iterations (none by default): when it
  /// returns true the solve stops, and the call returns the fallback law's control with
  /// last_status() kInterrupted (not counted as a fallback). The Monte Carlo runner passes its
  /// stop flag to each thread's copy, the bindings Python's signal check for a direct call: one
  /// inner solve of a long horizon is many seconds (issue 22, item 11: 31 s at H = 3e5).
  void set_interrupt(InterruptCheck check) {
    if (sasc_) sasc_->set_interrupt(std::move(check));
    else ddp_->set_interrupt(std::move(check));
  }

  /// Forgets the warm start (the next call solves cold); called at the start of every episode.
  void reset() noexcept { have_warm_ = false; }

  /// The control to apply at step k for the estimate xhat (see the class comment).
  Control operator()(int k, const State& xhat);

  /// For the Monte Carlo runner: throws std::invalid_argument unless the controller's model has
  /// nx states and nu controls (any episode length N is fine).
  void validate(int N, int nx, int nu) const;

  /// The bytes one controller holds (its inner solver's buffers and the warm start): what each
  /// copy costs, e.g. one per Monte Carlo worker thread (the runner counts them up front).
  double memory_bytes() const noexcept {
    const double solver = sasc_ ? SascSolver<Model>::memory_bytes(inner_, settings_.sasc)
                                : IlqrSolver<Model>::memory_bytes(inner_, settings_.ddp);
    const int nx = inner_.model.nx();
    return double(sizeof(*this)) + solver + object_bytes<Eigen::VectorXd>(warm_.size()) +
           5 * object_bytes<MatXX>(nx, nx);  // the inner problem's Q, S and noise (counted)
  }

  /// Solves, inner iterations, fallbacks and time in operator(), since construction.
  const PolicyCounters& counters() const noexcept { return counters_; }
  /// The status of the last inner solve, and whether the last control came from the fallback law.
  SascStatus last_status() const noexcept { return last_status_; }
  bool last_fallback() const noexcept { return last_fallback_; }
  /// The inner problem (N = horizon, S the DARE solution) and the settings.
  const SascProblem<Model>& problem() const noexcept { return inner_; }
  const MpcSettings& settings() const noexcept { return settings_; }
  /// The fallback law's gain (nu, nx), applied as u = u_eq - K (x - x_eq).
  const MatUX& fallback_gain() const noexcept { return K_lqr_; }
  /// The inner solvers (only the one of settings.solver exists).
  const SascSolver<Model>* sasc() const noexcept { return sasc_ ? &*sasc_ : nullptr; }
  const IlqrSolver<Model>* ddp() const noexcept { return ddp_ ? &*ddp_ : nullptr; }

 private:
  Control fallback(const State& x0) const;
  /// DDP's warm start: the previous solution's affine policy, shifted by one step, rolled out from x0.
  void shift_ddp_policy(const State& x0);

  SascProblem<Model> inner_;
  MpcSettings settings_;
  std::optional<SascSolver<Model>> sasc_;
  std::optional<IlqrSolver<Model>> ddp_;
  MatUX K_lqr_;
  bool control_bounds_ = false, state_bounds_ = false;
  Eigen::VectorXd warm_;  ///< the previous solution shifted by one step (H nu entries)
  bool have_warm_ = false;
  PolicyCounters counters_;
  SascStatus last_status_ = SascStatus::kMaxIterations;
  bool last_fallback_ = false;
};

}  // namespace sasc
