#pragma once
/// \file monte_carlo.hpp
/// Closed-loop Monte Carlo evaluation of a policy on the stochastic plant (21)-(22), with the SA
/// estimator or the EKF in the loop, on several threads. Episode i draws its noise from a stream
/// seeded by (seed, i) and sums are reduced in a fixed order, so the result does not depend on the
/// thread count.

#include <cstdint>
#include <functional>
#include <vector>

#include "sasc/ekf.hpp"
#include "sasc/estimator.hpp"
#include "sasc/noise.hpp"
#include "sasc/policy.hpp"
#include "sasc/sasc.hpp"

namespace sasc {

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

/// Per-episode results and fixed-order sums over the finite episodes.
struct MonteCarloResult {
  Eigen::VectorXd cost;      ///< realised cost of eq. (25)'s integrand on the true state; +inf if non-finite
  Eigen::VectorXd est_rmse;  ///< RMS over k and components of xhat - x; +inf if non-finite
  std::vector<std::uint8_t> fell, finite;
  Trajectory<State> sum_x, sum_x2;  ///< sums over finite episodes of x(k) and x(k)^2 (N+1 entries)
  Eigen::VectorXd sum_u, sum_u2;    ///< sums of u(k) and u(k)^2 (N entries)
  long finite_count = 0;
  bool interrupted = false;  ///< `interrupt` returned true: the numbers are incomplete, use none of them
};

/// Bytes a run holds at its peak, besides the caller's copies of the results: the per-episode
/// results, the sums of the chunks in flight (at most 2 per thread) and each thread's buffers.
double monte_carlo_memory_bytes(int N, long episodes, int threads) noexcept;

/// The seed of episode i's noise stream.
std::uint64_t episode_seed(std::uint64_t seed, long episode) noexcept;

/// Runs `settings.episodes` episodes of N steps with policy(k, xhat) in the loop. `problem` gives
/// x0bar, N, Q, R, S (the cost) and the noise; `model` is the plant and the estimator's model.
/// Throws std::invalid_argument on a bad policy or settings (episodes, threads beyond the caps),
/// std::runtime_error when a worker thread cannot be started (after stopping and joining those that
/// did) and std::bad_alloc when memory runs out; it never terminates the process.
template <class Model>
MonteCarloResult run_monte_carlo(const Model& model, const SascProblem& problem, const AffinePolicy& policy,
                                 const MonteCarloSettings& settings);

}  // namespace sasc
