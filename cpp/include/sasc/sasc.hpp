#pragma once
/// \file sasc.hpp
/// The SASC algorithm of paper section 3.4: SA state estimation (eqs. 29-32), the state sweep
/// forward (37), the costate sweep backward (38), the stationary condition (45) and SA steps on
/// the control (46), iterated until the state estimate and the control stop moving. The boundary
/// condition xhat(0) = x0bar of eq. (40) holds by default (InitialEstimate::kPrior); an extended
/// Kalman filter can take the place of the SA estimator (StateEstimator::kEkf).

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "sasc/cartpole.hpp"
#include "sasc/ekf.hpp"
#include "sasc/estimator.hpp"
#include "sasc/lqr.hpp"
#include "sasc/noise.hpp"
#include "sasc/settings.hpp"
#include "sasc/step_rule.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// Problem (P): model, noise, horizon, initial mean and the quadratic cost of eqs. (41)-(42).
struct SascProblem {
  CartPoleParams model;
  NoiseParams noise;
  State x0bar = State(0.01, 0.0, -1.0, 0.0);
  int N = 100;
  MatXX Q = Eigen::Vector4d(10.0, 1.0, 100.0, 1.0).asDiagonal();
  double R = 0.1;
  MatXX S = Eigen::Vector4d(10.0, 1.0, 100.0, 1.0).asDiagonal();
  /// Use the DARE solution P at the upright equilibrium as S (S is then ignored): the Python
  /// layer's S = None, solved once in the solver instead of once more before it.
  bool S_from_dare = false;
};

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
};

/// The buffers of one forward/backward pass, sized once.
struct SascPass {
  Trajectory<State> x_true, x_hat, x_bar, p;
  Trajectory<Output> y, y_hat;
  Trajectory<MatXX> A;  ///< A(k) = df/dx at (xhat(k), u(k)), eq. (37)
  Trajectory<State> B;
  Trajectory<State> Q_xbar;  ///< Q xbar(k), shared by the cost (42) and the costate (38)
  Eigen::VectorXd v;  ///< the control parameters this pass was computed with
  Eigen::VectorXd u, grad;
  /// J of eq. (33) for this pass; +inf for the initial iterate, for which no pass was run.
  double cost = std::numeric_limits<double>::infinity();
  void resize(int N);
  /// The initial iterate without allocating: x_hat = x0bar, cost +inf, everything else zero.
  void reset(const State& x0bar);
};

class SascSolver {
 public:
  /// Validates everything (model, covariances, Q, S PSD, R > 0, 1 <= N <= kMaxHorizon, gains,
  /// eps, 1 <= max_iter <= kMaxIterations, enumerators, Adam constants); throws
  /// std::invalid_argument naming the parameter. Solves the DARE for K and P.
  SascSolver(const SascProblem& problem, const SascSettings& settings);

  /// Runs the iteration from v = 0 and xhat(k) = x0bar (kPrior keeps xhat(0) there); returns the status. Every array of
  /// pass() is finite afterwards, whatever the status: on divergence it is the last finite
  /// iterate (the initial one, x_hat = x0bar and zeros, when the first iteration diverged).
  /// pass().cost, mse_measured(), mse_true(), cost_mean() and cost_std() are those of that
  /// iterate (finite), or +inf when there is none (history() empty: no iteration completed).
  ///
  /// Counting: iterations() is the number of iterations started; a message naming "iteration i"
  /// (1-based) names the one the run stopped in, i == iterations(). Each iteration that does not
  /// diverge completes and adds one record to history(), so history().size() == iterations(),
  /// or iterations() - 1 when the status is kDiverged (kInterrupted: the iterations completed
  /// before the check, == iterations()).
  SascStatus solve();

  /// Noise-free cost J(v) and its costate gradient dJ/dv for a given control parameter sequence,
  /// with the estimator at its fixed point (xhat = x); for checking the sweep against differences.
  /// Throws std::invalid_argument when v has the wrong size, is not finite, or the rollout under
  /// it overflows (J is then not defined in double precision).
  double cost_and_gradient(const Eigen::VectorXd& v, Eigen::VectorXd& grad);

  const SascPass& pass() const noexcept { return last(); }
  /// The control parameters of pass() (open loop: pass().u).
  const Eigen::VectorXd& v() const noexcept { return last().v; }
  const std::vector<IterationRecord>& history() const noexcept { return history_; }
  const LqrSolution& lqr() const noexcept { return lqr_; }
  RowX K() const noexcept { return K_; }
  /// Iterations started (see solve() for the counting rule).
  int iterations() const noexcept { return iterations_; }
  double elapsed_s() const noexcept { return elapsed_s_; }
  SascStatus status() const noexcept { return status_; }
  const std::string& message() const noexcept { return message_; }
  /// Mean squared error of y_hat against the measured y and against the noise-free output h(x_true),
  /// at pass(); +inf when no iteration completed.
  double mse_measured() const noexcept;
  double mse_true() const noexcept;
  /// Root mean square of x_hat - x_true over k = 0..N, per state component, at pass(); the
  /// estimation error against the true state, which the output MSEs do not show for the
  /// unmeasured velocities. +inf when no iteration completed.
  State est_rmse() const noexcept;
  /// The same over all 4 (N + 1) entries: sqrt(mean of est_rmse()^2).
  double est_rmse_total() const noexcept { return std::sqrt(est_rmse().squaredNorm() / kNx); }
  /// Noise mode "fresh": mean and standard deviation of J over the second half of the completed
  /// iterations (std 0 when that half holds one); both +inf when no iteration completed.
  double cost_mean() const noexcept { return cost_mean_; }
  double cost_std() const noexcept { return cost_std_; }

 private:
  /// xhat_prev == nullptr: each SA estimate is the exact minimiser of J_sse (used by cost_and_gradient).
  void forward(const Trajectory<State>* xhat_prev, int iter, double a1, SascPass& out);
  void backward(SascPass& out) const;
  /// Writes the step of eq. (46) into step_ (v_ is not changed); returns max_k |step|.
  double control_step(const SascPass& pass, int iter, double a2);
  /// Anderson mixing: replaces step_ so that v_ - step_ is the accelerated iterate; returns
  /// max_k |step_|. Restarts (plain step) when the residual grew or the mixing is not finite.
  double anderson_step();
  bool anderson_active() const noexcept;
  static double measured_mse(const SascPass& pass) noexcept;
  /// Empty when every entry is finite and within `limit`, otherwise what went wrong.
  std::string check(const SascPass& pass, double limit) const;
  /// Redraws the noise (or clears it) and forms G_w_.
  void set_noise(bool clear, Rng* rng);

  SascProblem problem_;
  SascSettings settings_;
  CartPole model_;
  NoiseModel noise_;
  Estimator estimator_;
  Ekf ekf_;  ///< used when settings_.estimator is kEkf; restarted at k = 0 of every pass
  LqrSolution lqr_;
  RowX K_;
  NoiseDraw draw_;
  Trajectory<State> G_w_;  ///< G w(k) of the current draw, formed once per draw (zeros without noise)
  SascPass passes_[2];
  int last_ = 0;  ///< index of the pass holding the latest accepted iterate; the other is the workspace
  SascPass& last() noexcept { return passes_[last_]; }
  const SascPass& last() const noexcept { return passes_[last_]; }
  SascPass& work() noexcept { return passes_[1 - last_]; }
  Eigen::VectorXd v_, step_, adam_m_, adam_s_;
  /// Anderson history: columns of differences of iterates and of residuals (residual = -step of
  /// eq. 46), a ring of anderson_depth columns; the small normal equations have a fixed maximum size.
  static constexpr int kMaxAndersonDepth = sasc::kMaxAndersonDepth;
  using SmallMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxAndersonDepth, kMaxAndersonDepth>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxAndersonDepth, 1>;
  Eigen::MatrixXd aa_dv_, aa_df_;
  Eigen::VectorXd aa_v_prev_, aa_f_prev_;
  SmallMat aa_gram_;
  SmallVec aa_rhs_, aa_gamma_;
  Eigen::LDLT<SmallMat> aa_ldlt_;
  int aa_count_ = 0, aa_head_ = 0;
  int aa_used_ = 0;  ///< columns mixed into the last step (0: plain)
  bool aa_has_prev_ = false;
  std::vector<IterationRecord> history_;
  int iterations_ = 0;
  double elapsed_s_ = 0.0;
  double cost_mean_ = std::numeric_limits<double>::infinity(), cost_std_ = std::numeric_limits<double>::infinity();
  SascStatus status_ = SascStatus::kMaxIterations;
  std::string message_;
};

}  // namespace sasc
