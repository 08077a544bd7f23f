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
#include "sasc/problem.hpp"
#include "sasc/settings.hpp"

namespace sasc {

/// Per-episode results and fixed-order sums over the finite episodes.
template <class Model>
struct MonteCarloResult {
  Eigen::VectorXd cost;      ///< realised cost of eq. (25)'s integrand on the true state; +inf if non-finite
  Eigen::VectorXd est_rmse;  ///< RMS over k and components of xhat - x; +inf if non-finite
  std::vector<std::uint8_t> fell, finite;
  /// Per episode, the largest violation of the state bounds by the true state x(0..N) (0 within
  /// them; +inf for an episode that went non-finite). Empty when the problem has no state bounds
  /// (every violation is then 0; the bindings return zeros): the default run keeps its 18 bytes per episode.
  Eigen::VectorXd state_violation;
  /// Over the finite episodes: the sums of x(k) (N+1 entries) and the sums of the squared
  /// deviations of x(k) from their mean (variance = ssd_x / finite_count, without cancellation).
  Trajectory<typename Model::State> sum_x, ssd_x;
  Eigen::VectorXd sum_u, ssd_u;  ///< the same for u(k) (N nu entries, time-major)
  long finite_count = 0;
  /// The policy's solves, inner iterations, fallbacks and time, summed over the threads (zeros for
  /// an AffinePolicy). Each episode starts from reset(), so the counts do not depend on the thread count.
  PolicyCounters policy;
  bool interrupted = false;  ///< `interrupt` returned true: the numbers are incomplete, use none of them
};

/// Bytes a run holds at its peak, besides the caller's copies of the results: the per-episode
/// results, the sums of the chunks in flight (at most 2 per thread) and each thread's buffers;
/// with `state_bounds`, also the per-episode state violation.
double monte_carlo_memory_bytes(int N, long episodes, int threads, int nx, int nu, bool state_bounds = false) noexcept;

/// The seed of episode i's noise stream.
std::uint64_t episode_seed(std::uint64_t seed, long episode) noexcept;

/// Runs `settings.episodes` episodes of N steps with policy(k, xhat) in the loop. `problem` gives
/// the model (the plant and the estimator's model), x0bar, N, the cost (Q, R, S), the noise and the
/// bounds: with control bounds the plant saturates, every control is clamped into them before it is
/// applied (and recorded); the state bounds are not enforced, only their violation reported. The
/// policy is an AffinePolicy or any type of its shape (policy.hpp), e.g. an MpcController: each
/// worker thread copies it once and calls reset() at the start of every episode.
/// Throws std::invalid_argument on a bad policy or settings (episodes, threads beyond the caps),
/// std::runtime_error when a worker thread cannot be started (after stopping and joining those that
/// did) and std::bad_alloc when memory runs out; an exception of a run-time model's functions
/// stops the run and propagates; it never terminates the process.
template <class Model, class Policy>
MonteCarloResult<Model> run_monte_carlo(const SascProblem<Model>& problem, const Policy& policy,
                                        const MonteCarloSettings& settings);

}  // namespace sasc
