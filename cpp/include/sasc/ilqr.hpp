#pragma once
/// \file ilqr.hpp
/// Iterative LQR (Gauss-Newton DDP) for the noise-free problem: an independent solver for the same
/// cost as SASC, with Levenberg regularisation and a backtracking line search. With
/// `second_order` it is DDP proper: the backward pass adds the dynamics' curvature weighted by the
/// value gradient, and converges quadratically instead of linearly near the optimum.
///
/// Bounds (problem.bounds, bounds.hpp). Control bounds: box-DDP (Tassa, Mansard & Todorov 2014,
/// crocoddyl's BoxDDP). The backward pass solves at each k the box QP min 0.5 du'(Q_uu + mu) du +
/// Q_u'du subject to u_min - u(k) <= du <= u_max - u(k) (a clamp for one input, box_qp.hpp's
/// projected Newton for several); the feedforward is its solution, the feedback Kfb (textbook DDP
/// sign, du = kff + Kfb dx; K() reports -Kfb) acts on its free inputs only (clamped rows zero, free
/// rows -Q_uu,FF^-1 Q_ux,F), and V_x, V_xx are formed with those gains. The line search clamps
/// u(k) + alpha kff + Kfb (x - x(k)) into the box, and the starting controls (u_init or the LQR
/// rollout's) are clamped too, so every iterate satisfies the control bounds exactly. At a fixed
/// point (the step below tol) the first-order conditions hold for each entry of each u(k), with
/// g = dJ/du(k) along the rollout: free (u_min < u < u_max) with g = 0, or at u = u_max with
/// g <= 0, or at u = u_min with g >= 0.
/// State bounds: an augmented Lagrangian outer loop (ALTRO, Howell et al. 2019; settings in
/// IlqrSettings::constraints). Each inner iLQR minimises J + sum_{k=1..N} sum_i psi(c_i(x(k)),
/// lambda_ki, rho) with psi(c) = (max(0, lambda + rho c)^2 - lambda^2) / (2 rho) for c = x - x_max
/// and c = x_min - x (x(0) is given); the penalty's gradient and Gauss-Newton Hessian (rho on the
/// active entries, lambda + rho c > 0) enter Q_x, Q_xx (at k = N: V_x, V_xx), and the line search
/// compares the augmented cost. When an inner solve converges and the largest violation is above
/// constraints.tol, lambda <- max(0, lambda + rho c) and, unless the violation shrank fourfold since
/// the last update (since the start, the first time), rho <- min(penalty_growth rho, penalty_max);
/// then the inner iteration continues from the current iterate. Converged: an inner solve
/// converged with the violation <= constraints.tol. At most constraints.max_outer inner solves;
/// running out of them, or of max_iter, is kMaxIterations with the violation left in the message.
/// lambda and rho restart from 0 and constraints.penalty in every solve(). At the optimum x(k) is
/// within tol of the bounds, and the KKT conditions hold with the multipliers lambda.
/// With both bounds infinite (the default) none of this runs and the results are those of the
/// unconstrained solver, bit for bit.

#include <limits>
#include <string>
#include <vector>

#include "sasc/memory.hpp"
#include "sasc/model.hpp"
#include "sasc/problem.hpp"
#include "sasc/settings.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// iLQR on x(k+1) = f(x(k), u(k)) from x0bar with the quadratic cost of problem.hpp (eqs. 41-42).
/// A descent method: only steps that lower J (finite) are accepted - or, once the predicted
/// decrease is below 1e-12 of J, steps that leave J within 1e-12 of it - so every iterate it reports is
/// finite; "diverged" means no descent could be found even with the largest regularisation, or
/// the initial rollout was not finite.
template <class Model>
class IlqrSolver {
 public:
  SASC_MODEL_TYPES(Model);
  /// Uses the model, x0bar, N, Q, R and S of `problem` (the noise fields are not used). Throws
  /// std::invalid_argument naming the parameter (1 <= N <= kMaxHorizon, Q, S PSD, R positive
  /// definite, settings; second_order needs a model with second derivatives), and, before
  /// allocating them, buffers that would not fit in the memory available (memory.hpp), naming N.
  explicit IlqrSolver(const SascProblem<Model>& problem, const IlqrSettings& settings = {});

  /// The bytes a solver for `problem` and `settings` holds: 2 (nx, nx) matrices per time step
  /// and vectors.
  static double memory_bytes(const SascProblem<Model>& problem, const IlqrSettings& settings) noexcept;

  /// Starts from u_init (N nu entries, time-major, finite) or, when null, from the rollout of the
  /// equilibrium LQR policy u = u_eq - K (x - x_eq) (std::invalid_argument if that Riccati
  /// equation did not converge). When the initial rollout is not finite the status is kDiverged
  /// with no iterate: x, u, K are zeros, cost +inf, iterations 0 and cost_history empty. Otherwise
  /// x, u, K and cost are the last accepted, finite iterate, and cost == cost_history().back().
  ///
  /// Counting: an iteration is the search for one accepted step (the backward pass and the line
  /// search, retried with a tenfold regularisation until a step is accepted, none above tol is
  /// left, or mu exceeds mu_max). iterations() is the number of iterations started; a message
  /// naming "iteration i" (1-based) names the one the run stopped in, i == iterations(). Each
  /// iteration that does not diverge completes and appends J to cost_history(), after the initial
  /// rollout's J: cost_history().size() == iterations() + 1, or iterations() when the status is
  /// kDiverged (kInterrupted: the completed iterations, iterations() + 1 or iterations()).
  /// With state bounds the inner solves of the augmented Lagrangian share this count and this
  /// history (a multiplier update is not an iteration); the history holds J without the penalty,
  /// and the line search compares the augmented cost, so J need not fall between iterations.
  /// With control bounds u_init is clamped into them before the first rollout, and without u_init
  /// the start is the cheapest (in J) of the clamped laws u = clamp(u_eq - K_j (x - x_eq)), K_j the
  /// LQR gains of R, 10 R, 100 R and 1000 R: the clamped law of R alone can fall over (|u| <= 6 N on
  /// the paper's problem: J = 1.7e6, then a local optimum at J = 5265), a low-gain one stays upright.
  SascStatus solve(const Eigen::VectorXd* u_init = nullptr);

  /// Moves the initial state x0bar without allocating (a receding-horizon controller re-solves
  /// from each new estimate). Throws std::invalid_argument (x0: shape, finite, within the state bounds).
  void set_initial_state(const State& x0bar);

  /// Replaces settings.interrupt, checked before each iteration and line-search retry.
  void set_interrupt(InterruptCheck check) { settings_.interrupt = std::move(check); }

  const SascProblem<Model>& problem() const noexcept { return problem_; }
  /// The largest violation of the control bounds by u() and of the state bounds by x(); 0 within them.
  double control_violation() const noexcept { return problem_.bounds.control_violation(u_); }
  double state_violation() const noexcept { return problem_.bounds.state_violation(x_); }
  const Trajectory<State>& x() const noexcept { return x_; }
  /// The controls, N nu entries, time-major.
  const Eigen::VectorXd& u() const noexcept { return u_; }
  /// Time-varying feedback gains, N matrices (nu, nx), applied as u = u(k) - K(k) (x - x(k)) about
  /// the returned trajectory x(k), u(k) (sasc's one sign convention; the negative of the textbook
  /// DDP gain the backward pass computes, negated once at the end of solve()).
  const Trajectory<MatUX>& K() const noexcept { return K_; }
  /// J of the returned iterate (without the state bounds' penalty); +inf when there is none (the
  /// initial rollout overflowed).
  double cost() const noexcept { return cost_; }
  /// State bounds: the inner solves of the last solve() (0 without finite state bounds), the
  /// multipliers of the bounds x(k) <= x_max and x(k) >= x_min (N + 1 states each, entry 0 unused,
  /// zero without a bound), and the penalty rho in use when it stopped.
  int outer_iterations() const noexcept { return outer_; }
  const Trajectory<State>& multipliers_upper() const noexcept { return lambda_hi_; }
  const Trajectory<State>& multipliers_lower() const noexcept { return lambda_lo_; }
  double penalty() const noexcept { return rho_; }
  /// Iterations started (see solve() for the counting rule).
  int iterations() const noexcept { return iterations_; }
  const std::vector<double>& cost_history() const noexcept { return history_; }
  SascStatus status() const noexcept { return status_; }
  const std::string& message() const noexcept { return message_; }
  double elapsed_s() const noexcept { return elapsed_s_; }

 private:
  double rollout(const Eigen::VectorXd& u, Trajectory<State>& x) const;
  /// A, B (and the curvature for DDP) of f along x_, u_.
  void linearize();
  /// Writes the (textbook-sign) gains into Kfb_new_, kff_; returns -1 on success, else the time step k at which
  /// Q_uu + mu was not positive definite and finite (N: the value function became non-finite).
  int backward(double mu);
  /// sum_{k=1..N} sum_i psi of the state bounds at x (0 without them).
  double state_penalty(const Trajectory<State>& x) const;
  /// Adds the penalty's gradient at x(k) to gx and its Gauss-Newton Hessian to Hxx.
  void add_state_penalty(int k, const State& x, State& gx, MatXX& Hxx) const;
  /// The iterations of one inner solve from the current iterate, until the status leaves
  /// kMaxIterations or iterations_ reaches max_iter (the while loop of solve()).
  void iterate(double& mu);
  /// lambda <- max(0, lambda + rho c) along x_.
  void update_multipliers();
  /// u_, x_ of the law u = clamp(u_eq - K (x - x_eq)) (clamped with control bounds) from x0bar; returns its J.
  double start_rollout(const MatUX& K);
  /// Rolls out the clamped law K (start_rollout) and says whether a control was clamped.
  bool start_saturates(const MatUX& K);
  Control control_at(const Eigen::VectorXd& u, int k) const {
    return Eigen::Map<const Control>(u.data() + Eigen::Index(k) * problem_.model.nu(), problem_.model.nu());
  }

  SascProblem<Model> problem_;
  IlqrSettings settings_;
  QuadraticCost<Model> objective_;
  MatUX K_lqr_;
  bool lqr_ok_ = false;  ///< the DARE for K_lqr_ converged
  /// With control bounds: the LQR gains of R, 10 R, ..., 10^(kStartLaws-1) R (those whose DARE converged).
  static constexpr int kStartLaws = 4;
  std::vector<MatUX> K_start_;
  Trajectory<State> x_, x_new_;
  Trajectory<MatXX> A_, A_new_;
  Trajectory<MatXU> B_, B_new_;
  Trajectory<CurvatureOf<Model>> H_, H_new_;  ///< DDP only: the second derivatives along x_, u_
  /// The backward pass's feedback in the textbook DDP sign, du = kff + Kfb dx (private; the line
  /// search applies it so). What K() exposes is K_ = -Kfb_, filled once at the end of solve().
  Trajectory<MatUX> Kfb_, Kfb_new_;
  Trajectory<MatUX> K_;  ///< -Kfb_ of the returned iterate: u = u(k) - K_(k) (x - x(k))
  Eigen::VectorXd u_, u_new_, kff_;
  double dV1_ = 0.0, dV2_ = 0.0;
  double cost_ = std::numeric_limits<double>::infinity();
  /// The cost the line search compares: cost_ plus the state bounds' penalty (== cost_ without them).
  double merit_ = std::numeric_limits<double>::infinity();
  bool control_bounded_ = false, state_bounded_ = false;  ///< some finite control / state bound
  /// Some bound has been met in this solve (a saturated start, a clamped step or control, a state
  /// penalty): from then on no step may raise the cost at all. Until then the iteration is the
  /// unbounded one, bit for bit, so that finite bounds never reached change nothing.
  bool engaged_ = false;
  Trajectory<State> lambda_hi_, lambda_lo_;  ///< the state bounds' multipliers, k = 0..N (0 unused)
  double rho_ = 1.0;
  int outer_ = 0;
  int iterations_ = 0;
  double elapsed_s_ = 0.0;
  std::vector<double> history_;
  SascStatus status_ = SascStatus::kMaxIterations;
  std::string message_;
};

}  // namespace sasc
