#pragma once
/// \file settings.hpp
/// The solvers' settings and choices, in one place: the defaults, option names and limits here are
/// the ones the Python layer reads (through the bound structs), so that neither layer restates them.

#include <cstdint>
#include <functional>
#include <cstddef>
#include <stdexcept>
#include <string>

#include "sasc/step_rule.hpp"
#include "sasc/types.hpp"

namespace sasc {

/// Throws std::invalid_argument naming `what` unless `value` is one of the n enumerators named by `names`.
template <class Enum, std::size_t n>
inline void require_enum(const char* what, const char* const (&names)[n], Enum value) {
  if (static_cast<std::size_t>(value) < n) return;
  std::string choices;
  for (std::size_t i = 0; i < n; ++i) choices += std::string(i ? ", " : "") + names[i];
  throw std::invalid_argument(std::string(what) + " must be one of " + choices + ", got the value " +
                              std::to_string(static_cast<int>(value)));
}

/// How xhat(0) is set. Names in enumerator order: kInitialEstimateNames.
enum class InitialEstimate {
  kPrior,     ///< xhat(0) = x0bar, the boundary condition of eq. (40)
  kMeasured,  ///< xhat(0) is estimated from y(0) like every other k (SA step (31) or the EKF's update)
};
inline constexpr const char* kInitialEstimateNames[] = {"prior", "measured"};

enum class Variant {
  kStabilized,  ///< u(k) = v(k) - K xhat(k), K the DARE gain at the upright equilibrium; SA steps on v
  kOpenLoop,    ///< the paper's variable: SA steps on the force sequence u(k) itself (with the step rule set)
};
Variant parse_variant(const std::string& name);

/// Where the "real" output data y comes from in each iteration.
enum class NoiseMode {
  kNone,    ///< noise-free plant: w = 0, eta = 0, x(0) = x0bar
  kCommon,  ///< one seeded realisation reused in every iteration (common random numbers)
  kFresh,   ///< a new realisation each iteration: SA on the expected cost of eq. (25)
};
NoiseMode parse_noise_mode(const std::string& name);

/// The state estimator inside the iteration (step 1-3 of section 3.4). The names, in enumerator
/// order, are kStateEstimatorNames: the Python layer reads its choices from there.
enum class StateEstimator {
  kSa,   ///< the paper's SA estimator, eqs. (29)-(32): one step (31) on J_sse per k and iteration
  kEkf,  ///< extended Kalman filter: xhat(k) filtered from y(0..k) and the applied u(0..k-1)
};
inline constexpr const char* kStateEstimatorNames[] = {"sa", "ekf"};
StateEstimator parse_state_estimator(const std::string& name);

InitialEstimate parse_initial_estimate(const std::string& name);

/// Largest Anderson depth accepted (the small normal equations have this fixed maximum size).
inline constexpr int kMaxAndersonDepth = 8;

struct SascSettings {
  Variant variant = Variant::kStabilized;
  StepRule step_rule = StepRule::kNewton;       ///< control update (46)
  StepRule estimator_rule = StepRule::kNewton;  ///< state-estimate update (31)
  StateEstimator estimator = StateEstimator::kSa;
  InitialEstimate initial_estimate = InitialEstimate::kPrior;  ///< eq. (40)
  GainSequence a1;  ///< estimator gain, eq. (31)
  GainSequence a2;  ///< control gain, eq. (46)
  AdamParams adam;
  /// Anderson acceleration of the control iteration: the next v combines the last
  /// `anderson_depth` + 1 iterates and their steps (eq. 46) by least squares, 0 <= depth <= 8;
  /// 0 takes the plain steps. Used where the iteration is a fixed map (noise none or common,
  /// step rule newton or gradient); with fresh noise or Adam the plain steps are taken.
  int anderson_depth = 5;
  double eps = 1e-8;
  int max_iter = 500;
  NoiseMode noise = NoiseMode::kCommon;
  bool random_x0 = false;  ///< draw x(0) from N(x0bar, M0) (eq. 24) instead of the mean
  std::uint64_t seed = 0;
  /// A state, output, control or control-parameter entry beyond this magnitude counts as
  /// diverged; a costate or gradient entry beyond its square.
  double explode = 1e10;
  /// Polled once per iteration; when it returns true the solve stops with kInterrupted.
  InterruptCheck interrupt;
};

/// kInterrupted: the `interrupt` check asked to stop; the result is the last iterate. The Python
/// bindings turn it into KeyboardInterrupt, so a Python result never carries it.
enum class SascStatus { kConverged, kMaxIterations, kDiverged, kInterrupted };
const char* status_name(SascStatus s);

struct IlqrSettings {
  int max_iter = 200;      ///< 1 <= max_iter <= kMaxIterations
  double tol = 1e-10;      ///< stop when max_k |feedforward step| < tol
  double mu_init = 1e-6;   ///< initial regularisation added to Q_uu
  double mu_max = 1e10;    ///< give up when the regularisation exceeds this (>= mu_init)
  int line_search_steps = 20;  ///< step lengths 1, 1/2, ..., 2^-(steps-1); 1 <= steps <= 60
  /// DDP: second derivatives of f in the backward pass (analytic, Euler integrator only).
  bool second_order = false;
  /// Polled once per iteration; when it returns true the solve stops with kInterrupted.
  InterruptCheck interrupt;
};

enum class EstimatorKind {
  kSa,   ///< the SA estimator of eqs. (29)-(32) at its fixed point: xhat(k) = argmin J_sse
  kEkf,  ///< extended Kalman filter
};
EstimatorKind parse_estimator_kind(const std::string& name);

/// Caps on one run, refused before anything is allocated: episodes (each keeps 18 bytes of results,
/// 1.8 GB at the cap, and takes about 10 us per 100 steps) and worker threads.
inline constexpr long kMaxEpisodes = 100'000'000;
inline constexpr int kMaxThreads = 256;

struct MonteCarloSettings {
  long episodes = 10000;
  long first_episode = 0;  ///< index of the first episode (for running a long study in batches)
  std::uint64_t seed = 0;
  int threads = 1;
  bool noise = true;
  bool random_x0 = false;               ///< x(0) ~ N(x0bar, M0), eq. (24)
  double fall_limit = 1.5707963267948966;  ///< an episode "fell" if |theta| exceeds this [rad]
  double explode = 1e10;                ///< |state| beyond this counts as non-finite
  EstimatorKind estimator = EstimatorKind::kSa;
  /// Polled by the calling thread about every 50 ms while the workers run (and then `progress` is
  /// called with the episodes finished so far). When it returns true the workers stop within a few
  /// thousand time steps and the result comes back with `interrupted` set. With neither set and
  /// threads = 1 the episodes run in the calling thread.
  InterruptCheck interrupt;
  std::function<void(long)> progress;
};

}  // namespace sasc
