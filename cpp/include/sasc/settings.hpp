#pragma once
/// \file settings.hpp
/// The solvers' settings and choices, in one place: the defaults, option names and limits here are
/// the ones the Python layer reads (through the bound structs, cpp/bindings/bind_settings.cpp), so
/// that neither layer restates them. validate() is the one check of each struct; its messages name
/// a field by the Python Settings' name where that differs ("estimator_step (estimator_rule)").

#include <climits>
#include <cstdint>
#include <functional>
#include <string>

#include "sasc/step_rule.hpp"
#include "sasc/types.hpp"
#include "sasc/validate.hpp"

namespace sasc {

/// Largest Anderson depth accepted (the small least-squares system has this fixed maximum size).
inline constexpr int kMaxAndersonDepth = 8;
/// Largest number of line-search step lengths of iLQR (1, 1/2, ..., 2^-(steps-1)).
inline constexpr int kMaxLineSearchSteps = 60;
/// Caps on one Monte Carlo run, refused before anything is allocated: episodes (each keeps 18 bytes
/// of results, 1.8 GB at the cap, and takes about 10 us per 100 steps) and worker threads.
inline constexpr long kMaxEpisodes = 100'000'000;
inline constexpr int kMaxThreads = 256;

/// How xhat(0) is set. Names in enumerator order: kInitialEstimateNames.
enum class InitialEstimate {
  kPrior,     ///< xhat(0) = x0bar, the boundary condition of eq. (40)
  kMeasured,  ///< xhat(0) is estimated from y(0) like every other k (SA step (31) or the EKF's update)
};
inline constexpr const char* kInitialEstimateNames[] = {"prior", "measured"};
InitialEstimate parse_initial_estimate(const std::string& name, const std::string& what = "initial_estimate");

/// The control variable of the SA steps. Names in enumerator order: kVariantNames.
enum class Variant {
  kStabilized,  ///< u(k) = v(k) - K (xhat(k) - x_eq), K the DARE gain at the model's equilibrium; SA steps on v
  kOpenLoop,    ///< the paper's variable: SA steps on the force sequence u(k) itself (with the step rule set)
};
inline constexpr const char* kVariantNames[] = {"stabilized", "open_loop"};
Variant parse_variant(const std::string& name, const std::string& what = "variant");

/// Where the "real" output data y comes from in each iteration. Names in enumerator order: kNoiseModeNames.
enum class NoiseMode {
  kNone,    ///< noise-free plant: w = 0, eta = 0, x(0) = x0bar
  kCommon,  ///< one seeded realisation reused in every iteration (common random numbers)
  kFresh,   ///< a new realisation each iteration: SA on the expected cost of eq. (25)
};
inline constexpr const char* kNoiseModeNames[] = {"none", "common", "fresh"};
NoiseMode parse_noise_mode(const std::string& name, const std::string& what = "noise");

/// The state estimator: inside the SASC iteration (step 1-3 of section 3.4) and in the Monte Carlo
/// loop. Names in enumerator order: kStateEstimatorNames.
enum class StateEstimator {
  /// the paper's SA estimator, eqs. (29)-(32): in SASC one step (31) on J_sse per k and iteration;
  /// in the Monte Carlo loop at its fixed point, xhat(k) = argmin J_sse
  kSa,
  kEkf,  ///< extended Kalman filter: xhat(k) filtered from y(0..k) and the applied u(0..k-1)
};
inline constexpr const char* kStateEstimatorNames[] = {"sa", "ekf"};
StateEstimator parse_state_estimator(const std::string& name, const std::string& what = "estimator");
/// The Monte Carlo runner's name for the same choice.
using EstimatorKind = StateEstimator;

/// The integer settings' ranges (validate() and the Python bindings check with these).
inline constexpr IntRange kMaxIterRange{"max_iter", 1, kMaxIterations};
inline constexpr IntRange kAndersonDepthRange{"anderson_depth", 0, kMaxAndersonDepth};
inline constexpr IntRange kLineSearchStepsRange{"line_search_steps", 1, kMaxLineSearchSteps};
inline constexpr IntRange kEpisodesRange{"episodes", 1, kMaxEpisodes};
inline constexpr IntRange kFirstEpisodeRange{"first_episode", 0, LLONG_MAX};
inline constexpr IntRange kThreadsRange{"threads", 1, kMaxThreads};

/// The state bounds' augmented Lagrangian (ALTRO's outer loop, Howell et al. 2019): each inner
/// solve minimises J + sum_k sum_i psi(c_i(x(k)), lambda, rho) with psi = (max(0, lambda + rho c)^2 -
/// lambda^2) / (2 rho) for c = x - x_max and x_min - x; then lambda <- max(0, lambda + rho c), and
/// rho <- growth rho when the largest violation did not shrink fourfold. Not used without finite state
/// bounds (the solve is then the unconstrained one, unchanged). Control bounds are met by projection,
/// exactly, and need none of this.
struct ConstraintSettings {
  double tol = 1e-7;              ///< largest state-bound violation accepted as converged (> 0)
  double penalty = 1.0;           ///< initial rho (> 0)
  double penalty_growth = 10.0;   ///< rho's factor (> 1)
  double penalty_max = 1e8;       ///< rho's cap (>= penalty)
  int max_outer = 30;             ///< outer iterations (multiplier updates), 1 <= max_outer <= kMaxOuter
};
inline constexpr int kMaxOuter = 1000;
inline constexpr IntRange kMaxOuterRange{"max_outer", 1, kMaxOuter};

/// The SASC iteration's settings; the defaults are the package's (sasc.Settings reads them).
struct SascSettings {
  Variant variant = Variant::kStabilized;       ///< SA steps on v, u = v - K xhat ("stabilized"), or on u ("open_loop")
  StepRule step_rule = StepRule::kNewton;       ///< control update (46): "newton", "adam" or "gradient"
  StepRule estimator_rule = StepRule::kNewton;  ///< state-estimate update (31) (Python: estimator_step)
  StateEstimator estimator = StateEstimator::kSa;              ///< "sa" (eqs. 29-32) or "ekf"
  InitialEstimate initial_estimate = InitialEstimate::kPrior;  ///< xhat(0): "prior" (eq. 40) or "measured"
  /// Estimator gain, eq. (31) (Python: estimator_gain, a1, spall_A, spall_alpha).
  GainSequence a1;
  /// Control gain, eq. (46) (Python: gain, a2, spall_A, spall_alpha).
  GainSequence a2{GainSchedule::kConstant, 0.5};
  AdamParams adam;  ///< Adam's constants, for the step rule "adam"
  /// Anderson acceleration of the control iteration: the next v combines the last
  /// `anderson_depth` + 1 iterates and their steps (eq. 46) by least squares, 0 <= depth <=
  /// kMaxAndersonDepth; 0 takes the plain steps. Used where the iteration is a fixed map (noise none
  /// or common, step rule newton or gradient); with fresh noise or Adam the plain steps are taken.
  int anderson_depth = 5;
  /// Tolerance, > 0: stop when the changes of xhat, of the applied u and the step on v are all below it.
  double eps = 1e-8;
  int max_iter = 1000;  ///< iteration cap, 1 <= max_iter <= kMaxIterations
  NoiseMode noise = NoiseMode::kCommon;  ///< the real system's noise: "none", "common" or "fresh"
  bool random_x0 = false;  ///< draw x(0) from N(x0bar, M0) (eq. 24) instead of the mean
  std::uint64_t seed = 0;  ///< seed of the real system's noise
  /// A state, output, control or control-parameter entry beyond this magnitude counts as
  /// diverged; a costate or gradient entry beyond its square. > 0.
  double explode = 1e10;
  /// The state bounds' augmented Lagrangian (unused without finite state bounds).
  ConstraintSettings constraints;
  /// Polled once per iteration; when it returns true the solve stops with kInterrupted.
  InterruptCheck interrupt;
};

/// kInterrupted: the `interrupt` check asked to stop; the result is the last iterate. The Python
/// bindings turn it into KeyboardInterrupt, so a Python result never carries it.
enum class SascStatus { kConverged, kMaxIterations, kDiverged, kInterrupted };
const char* status_name(SascStatus s);

/// iLQR's settings; the defaults are sasc.ilqr's.
struct IlqrSettings {
  int max_iter = 200;      ///< iteration cap, 1 <= max_iter <= kMaxIterations
  double tol = 1e-10;      ///< stop when max_k |feedforward step| < tol (> 0)
  double mu_init = 1e-6;   ///< initial regularisation added to Q_uu (> 0)
  double mu_max = 1e10;    ///< give up when the regularisation exceeds this (>= mu_init)
  int line_search_steps = 20;  ///< step lengths 1, 1/2, ..., 2^-(steps-1); 1 <= steps <= kMaxLineSearchSteps
  /// DDP: second derivatives of f in the backward pass (analytic, Euler integrator only).
  bool second_order = false;
  /// The state bounds' augmented Lagrangian (unused without finite state bounds).
  ConstraintSettings constraints;
  /// Polled once per iteration; when it returns true the solve stops with kInterrupted.
  InterruptCheck interrupt;
};

/// The Monte Carlo runner's settings; the defaults are sasc.monte_carlo's.
struct MonteCarloSettings {
  long episodes = 10000;   ///< 1 <= episodes <= kMaxEpisodes
  long first_episode = 0;  ///< index of the first episode (for running a long study in batches), >= 0
  std::uint64_t seed = 0;  ///< episode i draws from a stream seeded by (seed, first_episode + i)
  int threads = 1;         ///< worker threads, 1 <= threads <= kMaxThreads
  bool noise = true;       ///< the process and measurement noise of eqs. (21)-(22); false: noise-free
  bool random_x0 = false;  ///< x(0) ~ N(x0bar, M0), eq. (24)
  double fall_limit = 1.5707963267948966;  ///< "fell": the model's fallen(x, limit), e.g. |theta| > limit [rad] (pi/2), > 0
  double explode = 1e10;                   ///< |state| beyond this counts as non-finite, > 0
  EstimatorKind estimator = EstimatorKind::kSa;  ///< the estimator in the loop: "sa" or "ekf"
  /// Polled by the calling thread about every 50 ms while the workers run (and then `progress` is
  /// called with the episodes finished so far). When it returns true the workers stop within a few
  /// thousand time steps and the result comes back with `interrupted` set. With neither set and
  /// threads = 1 the episodes run in the calling thread.
  InterruptCheck interrupt;
  std::function<void(long)> progress;
};

/// The optimiser a receding-horizon controller (mpc.hpp) re-solves with at every step. Names in
/// enumerator order: kMpcSolverNames.
enum class MpcSolver {
  kSasc,  ///< SASC (sasc.hpp) on the noise-free horizon problem: the SA estimator runs inside it
  kDdp,   ///< iLQR/DDP (ilqr.hpp); second order when ddp.second_order
};
inline constexpr const char* kMpcSolverNames[] = {"sasc", "ddp"};
MpcSolver parse_mpc_solver(const std::string& name, const std::string& what = "solver");
inline constexpr IntRange kMpcHorizonRange{"horizon", 1, kMaxHorizon};

namespace detail {
/// SASC re-solved every step: noise none (the inner problem is the deterministic one from the
/// current estimate, so the SA estimator inside converges to the inner model's state), eps 1e-6
/// (the applied controls then agree with the converged ones to about 1e-6 N, far below the effect
/// of the plant noise of Table 2), max_iter 50 (a warm start converges in a few; a cap keeps one
/// bad step from taking the time of a full solve).
inline SascSettings mpc_sasc_defaults() {
  SascSettings s;
  s.noise = NoiseMode::kNone;
  s.eps = 1e-6;
  s.max_iter = 50;
  return s;
}
/// iLQR re-solved every step: tol 1e-6 on the feedforward step and max_iter 20 (from a shifted
/// warm start it converges in one to three iterations).
inline IlqrSettings mpc_ddp_defaults() {
  IlqrSettings s;
  s.tol = 1e-6;
  s.max_iter = 20;
  return s;
}
}  // namespace detail

/// Receding-horizon control (MpcController, mpc.hpp): at every step the problem of `horizon` steps
/// from the current estimate, with the cost's Q, R and the DARE solution P as terminal weight, is
/// solved (warm-started from the previous solution shifted by one step) and its first control applied.
struct MpcSettings {
  int horizon = 30;                    ///< H, the inner problem's steps, 1 <= horizon <= kMaxHorizon
  MpcSolver solver = MpcSolver::kSasc;  ///< "sasc" or "ddp"
  bool warm_start = true;  ///< start each solve from the previous one shifted by a step (false: cold, from u_eq / LQR)
  SascSettings sasc = detail::mpc_sasc_defaults();  ///< the inner SASC's settings (solver "sasc")
  IlqrSettings ddp = detail::mpc_ddp_defaults();    ///< the inner iLQR's settings (solver "ddp")
};

/// The one check of each settings struct (not of the callbacks): throws std::invalid_argument
/// naming the field, by its Python Settings name first where that differs.
void validate(const ConstraintSettings& s);
void validate(const SascSettings& s);
void validate(const IlqrSettings& s);
void validate(const MonteCarloSettings& s);
/// horizon, solver and the settings of the chosen inner solver (named "sasc.<field>" / "ddp.<field>").
void validate(const MpcSettings& s);

}  // namespace sasc
