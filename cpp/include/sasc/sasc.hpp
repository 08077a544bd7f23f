#pragma once
/// \file sasc.hpp
/// The SASC algorithm of paper section 3.4: SA state estimation (eqs. 29-32), the state sweep
/// forward (37), the costate sweep backward (38), the stationary condition (45) and SA steps on
/// the control (46), iterated until the state estimate and the control stop moving. The boundary
/// condition xhat(0) = x0bar of eq. (40) holds by default (InitialEstimate::kPrior); an extended
/// Kalman filter can take the place of the SA estimator (StateEstimator::kEkf).
///
/// Bounds (bounds.hpp). Without finite bounds none of the code below runs and every result is
/// bit-identical to the unbounded solver's.
///
/// Control bounds, u_min <= u(k) <= u_max on the applied control. Stabilized variant: by the same
/// augmented Lagrangian as the state bounds. The applied u = v - K (xhat - x_eq) is not clamped;
/// psi(c, lambda_u, rho_u) on c = u - u_max and u_min - u joins the cost, and its gradient
/// mu(k) = max(0, lambda + rho (u - u_max)) - max(0, lambda + rho (u_min - u)) (SascPass::
/// control_penalty_grad) enters where 2R (u - u_eq) enters: in dH/du (grad) and, through the
/// feedback, in the costate (p(k) gets -K' mu(k)); the Newton curvature gets rho_u on the active
/// entries (SascPass::at_bound marks them). The inner problems are smooth, so the closed loop does
/// not switch. Projection (below, kept for the open loop) was measured on the paper's problem
/// (N = 100, noise none, |u| <= 6 N): it did not converge in 1000 iterations (entries flipping on and
/// off the bound under the feedback); the augmented Lagrangian converges in about 150. The bounds
/// then hold to constraints.tol, not exactly (control_violation() says by how much). At an inner
/// fixed point grad = dJ/dv + (mu, nu terms) = 0 in the closed-loop coordinates v; the open-loop
/// dJ/du(k) follows by the open-loop costate recursion but is ill-conditioned at N = 100 (the
/// unstable open loop amplifies the last grad's 1e-11 about 1e12-fold), which is why the v-coordinates
/// are the ones to check.
/// Open loop (K = 0): by projection:
/// - forward: u(k) = clamp(w(k)), w(k) = v(k) - K (xhat(k) - x_eq). SascPass::at_bound marks the
///   entries with w at or beyond a bound (+1 upper, -1 lower), within t = eps (1 + ||K||_inf).
/// - backward: at a marked entry the feedback is cut (du/dxhat = 0; a no-op for K = 0).
/// - step: v(k) <- Pi_k(v(k) - step(k)), Pi_k the projection onto [u_min + K e(k), u_max + K e(k)];
///   an entry already beyond the box whose step points further out is held instead. With nu > 1
///   and the Newton rule, a projected Newton step (Bertsekas 1982): entries at a bound whose
///   gradient points outward are held, the others take the Newton step of the reduced 2R + B'PB.
///   Anderson mixes the projected map's residuals and its result is projected again. dv
///   (convergence test and history) is the projected step.
/// - at a fixed point: every unmarked entry has grad = 0; a marked entry at u_max has grad <= 0, at
///   u_min grad >= 0: the KKT conditions of min J over the box. IterationRecord::grad_norm is the
///   projected-gradient norm max |u - clamp(u - grad)|.
///
/// State bounds, x_min <= xbar(k) <= x_max for k = 1..N on the state sweep, by an augmented
/// Lagrangian (ConstraintSettings; its outer loop also carries the control bounds' multipliers): the inner iteration runs on J + sum psi(c, lambda, rho),
/// psi = (max(0, lambda + rho c)^2 - lambda^2) / (2 rho), c = xbar - x_max and x_min - xbar, whose
/// gradient max(0, lambda + rho c) dc/dx joins Q (xbar - x_eq) in the costate (SascPass::
/// penalty_grad). Each time the inner iteration passes the eps test, the state violation is
/// measured: <= constraints.tol stops (kConverged); otherwise lambda <- max(0, lambda + rho c),
/// rho <- min(penalty_growth rho, penalty_max) unless the violation shrank fourfold since the last
/// update. The control bounds' rho_u grows the same way on the control violation alone: the two
/// need penalties of different size (on the paper's problem with both bounds a shared rho grew to
/// 1e6 for the track and the inner iteration then went chaotic; separate, it converges in ~320), and the inner iteration goes on (Anderson restarted: the objective changed). After
/// max_outer updates, or at max_iter, kMaxIterations says which bound is left violated by how
/// much. iterations() counts every inner iteration. Fresh noise has no inner convergence, so the
/// multipliers stay at zero there (a plain quadratic penalty with rho = constraints.penalty, on the
/// controls too: their bounds are then not met).
///
/// Newton curvature with finite bounds (either kind): 2R + B'P(k+1)B with the trajectory's
/// Gauss-Newton P(k) = Q + rho Act(k) + K'D 2R D K + (A - B D K)'P(k+1)(A - B D K), P(N) = S +
/// rho Act(N), Act the active penalty terms (SascPass::penalty_curvature): the exact curvature of
/// J + penalty in v(k) with the other v held. The DARE's P (used without bounds) ignores both the
/// cut feedback and rho; with it a half-force limit diverged and a large rho gives rho-fold too
/// long steps. Consequence: finite bounds that are never reached reach the same optimum but not
/// bit-identically. pass().cost is
/// J of eq. (33) without the penalty; kConverged means stationary and every bound within tolerance.

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "sasc/anderson.hpp"
#include "sasc/ekf.hpp"
#include "sasc/estimator.hpp"
#include "sasc/lqr.hpp"
#include "sasc/memory.hpp"
#include "sasc/model.hpp"
#include "sasc/noise.hpp"
#include "sasc/problem.hpp"
#include "sasc/settings.hpp"
#include "sasc/step_rule.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// One iteration's numbers.
struct IterationRecord {
  double cost;       ///< J of eq. (33)
  double grad_norm;  ///< max_k |dJ/dv(k)| (open loop: |dH/du(k)|)
  double dx;         ///< max_k |xhat(k)^(i+1) - xhat(k)^(i)|
  double du;         ///< max_k |u(k)^(i) - u(k)^(i-1)| of the applied control
  double dv;         ///< max_k |step on v(k)| (open loop: u(k)): the larger of the plain step (46) and the step taken
  double a1, a2;     ///< gains used
  double mse;        ///< mean squared error of y_hat against the measured y
  int mixing;        ///< Anderson: earlier iterates mixed into the step taken (0: the plain step of eq. 46)
  int outer = 0;           ///< state bounds: the augmented Lagrangian's outer iteration (1-based; 0 without)
  double violation = 0.0;  ///< the largest bound violation of the pass (control and state; 0 without bounds)
};

/// The buffers of one forward/backward pass, sized once. Controls, control parameters and the
/// gradient are flat, time-major: entry (k, j) at k nu + j.
template <class Model>
struct SascPass {
  SASC_MODEL_TYPES(Model);
  Trajectory<State> x_true, x_hat, x_bar, p;
  Trajectory<Output> y, y_hat;
  Trajectory<MatXX> A;  ///< A(k) = df/dx at (xhat(k), u(k)), eq. (37)
  Trajectory<MatXU> B;
  Trajectory<State> Q_xbar;  ///< Q (xbar(k) - x_eq), shared by the cost (42) and the costate (38)
  Eigen::VectorXd v;  ///< the control parameters this pass was computed with
  Eigen::VectorXd u, grad;
  /// Control bounds: +1 where w = v - K (xhat - x_eq) is at or above u_max, -1 at or below u_min,
  /// 0 inside (flat like u); the feedback of the marked entries is cut in the costate.
  Eigen::Matrix<signed char, Eigen::Dynamic, 1> at_bound;
  /// State bounds: the augmented Lagrangian's gradient in xbar(k), added to the costate (zero at k = 0).
  Trajectory<State> penalty_grad;
  /// Control bounds, stabilized variant: the augmented Lagrangian's gradient mu(k) in u(k) (flat
  /// like u), added to dH/du and, through the feedback, to the costate.
  Eigen::VectorXd control_penalty_grad;
  /// Finite bounds, Newton rule: the Gauss-Newton P(k) of the Newton step (k = 1..N; file comment).
  Trajectory<MatXX> penalty_curvature;
  /// J of eq. (33) for this pass; +inf for the initial iterate, for which no pass was run.
  double cost = std::numeric_limits<double>::infinity();
  /// Sizes every buffer; penalty_curvature only with `curvature` (finite bounds and the Newton rule).
  void resize(int N, int nx, int nu, int ny, bool curvature);
  /// The bytes resize() allocates.
  static double memory_bytes(int N, int nx, int nu, int ny, bool curvature) noexcept;
  /// The initial iterate without allocating: x_hat = x0bar, v = u = v0, cost +inf, everything else zero.
  void reset(const State& x0bar, const Eigen::VectorXd& v0);
};

template <class Model>
class SascSolver {
 public:
  SASC_MODEL_TYPES(Model);
  /// Validates everything (model sizes, covariances, Q, S PSD, R positive definite, 1 <= N <=
  /// kMaxHorizon, gains, eps, 1 <= max_iter <= kMaxIterations, enumerators, Adam constants);
  /// throws std::invalid_argument naming the parameter. Solves the DARE at the model's
  /// equilibrium for K and P.
  SascSolver(const SascProblem<Model>& problem, const SascSettings& settings);

  /// The bytes a solver for `problem` and `settings` holds (its buffers: two passes of about
  /// 2 (nx, nx) matrices per time step with bounds and the Newton rule, 1 without, and vectors).
  /// The constructor refuses, before allocating them, buffers that would not fit in the memory
  /// available (memory.hpp), naming N.
  static double memory_bytes(const SascProblem<Model>& problem, const SascSettings& settings) noexcept;

  /// Runs the iteration from v = v_init (N nu entries, time-major, finite; a warm start) or, when
  /// null, v = u_eq (zero for the built-in models), and xhat(k) = x0bar (kPrior keeps xhat(0)
  /// there); returns the status. Every array of pass() is finite afterwards, whatever
  /// the status: on divergence it is the last finite iterate (the initial one, x_hat = x0bar and
  /// zeros, when the first iteration diverged). pass().cost, mse_measured(), mse_true(),
  /// cost_mean() and cost_std() are those of that iterate (finite), or +inf when there is none
  /// (history() empty: no iteration completed).
  ///
  /// Counting: iterations() is the number of iterations started; a message naming "iteration i"
  /// (1-based) names the one the run stopped in, i == iterations(). Each iteration that does not
  /// diverge completes and adds one record to history(), so history().size() == iterations(),
  /// or iterations() - 1 when the status is kDiverged (kInterrupted: the iterations completed
  /// before the check, == iterations()).
  /// With bounds: see the file comment (the augmented Lagrangian's outer loop; projection in the open loop).
  SascStatus solve(const Eigen::VectorXd* v_init = nullptr);

  /// Moves the initial mean x0bar (eq. 24) without allocating, for a receding-horizon controller
  /// that re-solves from each new estimate. Throws std::invalid_argument (x0: shape, finite, within
  /// the state bounds).
  void set_initial_mean(const State& x0bar);

  /// Replaces settings.interrupt, checked before each iteration (a receding-horizon controller
  /// passes its caller's check on: its inner solves are the long computation).
  void set_interrupt(InterruptCheck check) { settings_.interrupt = std::move(check); }

  /// Noise-free cost J(v) and its costate gradient dJ/dv for a given control parameter sequence
  /// (N nu entries), with the estimator at its fixed point (xhat = x); for checking the sweep
  /// against differences. Throws std::invalid_argument when v has the wrong size, is not finite,
  /// or the rollout under it overflows (J is then not defined in double precision). With control
  /// bounds, open loop: u is clamped and grad is dH/du of the clamped rollout; stabilized: u is
  /// not clamped and grad is dJ/dv. No penalty is included (J alone).
  double cost_and_gradient(const Eigen::VectorXd& v, Eigen::VectorXd& grad);

  const SascPass<Model>& pass() const noexcept { return last(); }
  /// The control parameters of pass() (open loop: pass().u).
  const Eigen::VectorXd& v() const noexcept { return last().v; }
  const std::vector<IterationRecord>& history() const noexcept { return history_; }
  const LqrSolution<Model>& lqr() const noexcept { return lqr_; }
  /// The feedback gain (nu, nx) of the stabilised variant (zero for the open loop), applied as
  /// u = v - K (xhat - x_eq): the feedforward v, the reference x_eq.
  const MatUX& K() const noexcept { return K_; }
  const SascProblem<Model>& problem() const noexcept { return problem_; }
  /// The largest violation of the control bounds by pass().u and of the state bounds by
  /// pass().x_bar (the state sweep, on which the cost is evaluated); 0 when within them.
  double control_violation() const noexcept { return problem_.bounds.control_violation(last().u); }
  double state_violation() const noexcept { return problem_.bounds.state_violation(last().x_bar); }
  /// Iterations started (see solve() for the counting rule).
  int iterations() const noexcept { return iterations_; }
  double elapsed_s() const noexcept { return elapsed_s_; }
  SascStatus status() const noexcept { return status_; }
  const std::string& message() const noexcept { return message_; }
  /// Mean squared error of y_hat against the measured y and against the noise-free output h(x_true),
  /// at pass(); +inf when no iteration completed.
  double mse_measured() const noexcept;
  double mse_true() const;
  /// Root mean square of x_hat - x_true over k = 0..N, per state component, at pass(); the
  /// estimation error against the true state, which the output MSEs do not show for the
  /// unmeasured velocities. +inf when no iteration completed.
  State est_rmse() const;
  /// The same over all nx (N + 1) entries: sqrt(mean of est_rmse()^2).
  double est_rmse_total() const { return std::sqrt(est_rmse().squaredNorm() / problem_.model.nx()); }
  /// Noise mode "fresh": mean and standard deviation of J over the second half of the completed
  /// iterations (std 0 when that half holds one); both +inf when no iteration completed.
  double cost_mean() const noexcept { return cost_mean_; }
  double cost_std() const noexcept { return cost_std_; }

 private:
  /// xhat_prev == nullptr: each SA estimate is the exact minimiser of J_sse (used by cost_and_gradient).
  void forward(const Trajectory<State>* xhat_prev, int iter, double a1, SascPass<Model>& out);
  void backward(SascPass<Model>& out);
  /// The feedback gain at step k as the costate sees it: K, or (projected open loop) K with the
  /// rows of the entries at a bound zeroed, written into K_cut_.
  const MatUX& feedback_at(const SascPass<Model>& pass, int k);
  /// True when some bound is active in `pass`: an entry at a control bound or in the control
  /// penalty, or a nonzero state-penalty gradient.
  bool bounds_active(const SascPass<Model>& pass) const noexcept;
  /// Writes the step of eq. (46) into step_ (v_ is not changed); returns max_k |step|.
  double control_step(const SascPass<Model>& pass, int iter, double a2);
  /// Control bounds: replaces step_ by v_ - Pi(v_ - step_), Pi the projection onto the box of `pass`
  /// (file comment); returns max |step|.
  double project_step(const SascPass<Model>& pass);
  /// Control bounds: u = clamp(w) for entry j, with `flag` set as SascPass::at_bound.
  double clamp_control(double w, int j, signed char& flag) const noexcept;
  /// State bounds: the violation of pass.x_bar, and in the out-arguments where the worst is.
  double worst_state_violation(const SascPass<Model>& pass, int& k, int& i, bool& upper) const noexcept;
  /// Control bounds, stabilized variant: mu of entry (k, j) at the unclamped u = w, with `flag` set
  /// as SascPass::at_bound for the active penalty terms (+1 upper, -1 lower).
  double control_penalty(double w, Eigen::Index o, int j, signed char& flag) const noexcept;
  /// Control bounds: the violation of pass.u, and in the out-arguments where the worst is.
  double worst_control_violation(const SascPass<Model>& pass, int& k, int& j, bool& upper) const noexcept;
  /// Every augmented Lagrangian multiplier: lambda <- max(0, lambda + rho c) at pass.x_bar and pass.u.
  void update_multipliers(const SascPass<Model>& pass) noexcept;
  bool anderson_active() const noexcept;
  static double measured_mse(const SascPass<Model>& pass) noexcept;
  /// The Newton step's curvature along the trajectory (SascPass::penalty_curvature) is needed.
  static bool needs_curvature(const SascProblem<Model>& problem, const SascSettings& settings) noexcept;
  /// Empty when every entry is finite and within `limit`, otherwise what went wrong.
  std::string check(const SascPass<Model>& pass, double limit) const;
  /// Redraws the noise (or clears it) and forms G_w_.
  void set_noise(bool clear, Rng* rng);

  SascProblem<Model> problem_;
  SascSettings settings_;
  NoiseModel<Model> noise_;
  Estimator<Model> estimator_;
  Ekf<Model> ekf_;  ///< used when settings_.estimator is kEkf; restarted at k = 0 of every pass
  LqrSolution<Model> lqr_;
  QuadraticCost<Model> cost_;
  MatUX K_;
  MatUU R2_;  ///< 2R: the curvature of u'Ru, in the gradient (45) and the Newton step
  NoiseDraw<Model> draw_;
  Trajectory<State> G_w_;  ///< G w(k) of the current draw, formed once per draw (zeros without noise)
  SascPass<Model> passes_[2];
  int last_ = 0;  ///< index of the pass holding the latest accepted iterate; the other is the workspace
  SascPass<Model>& last() noexcept { return passes_[last_]; }
  const SascPass<Model>& last() const noexcept { return passes_[last_]; }
  SascPass<Model>& work() noexcept { return passes_[1 - last_]; }
  Eigen::VectorXd v0_;  ///< the initial control parameters: u_eq at every k
  Eigen::VectorXd v_, step_, adam_m_, adam_s_;
  AndersonAccelerator anderson_;
  std::vector<IterationRecord> history_;
  bool control_bounded_ = false, state_bounded_ = false;
  bool control_al_ = false;   ///< control bounds by the augmented Lagrangian (stabilized variant)
  bool projected_ = false;    ///< control bounds by projection (open loop)
  bool penalty_on_ = false;   ///< the augmented Lagrangian's terms are in the pass (solve() with state bounds)
  bool control_penalty_on_ = false;  ///< the same for the control bounds (solve() with control_al_)
  double active_tol_ = 0.0;   ///< t of the file comment
  /// Some bound has been active in this solve (a penalty term or a clamp): from then on the Newton
  /// step takes the trajectory's curvature. Until then the iteration is the unbounded one, bit for
  /// bit, so that finite bounds never reached change nothing.
  bool engaged_ = false;
  Trajectory<State> lambda_upper_, lambda_lower_;  ///< multipliers of xbar <= x_max and x_min <= xbar, k = 0..N
  Eigen::VectorXd lambda_u_upper_, lambda_u_lower_;  ///< multipliers of u <= u_max and u_min <= u (flat like u)
  double rho_ = 1.0;    ///< the state bounds' penalty
  double rho_u_ = 1.0;  ///< the control bounds' penalty
  int outer_ = 0;
  MatUX K_cut_;    ///< D K: the feedback of the unmarked entries (nu > 1)
  Control shift_;  ///< K (xhat(k) - x_eq), workspace of the projection
  int iterations_ = 0;
  double elapsed_s_ = 0.0;
  double cost_mean_ = std::numeric_limits<double>::infinity(), cost_std_ = std::numeric_limits<double>::infinity();
  SascStatus status_ = SascStatus::kMaxIterations;
  std::string message_;
};

}  // namespace sasc
