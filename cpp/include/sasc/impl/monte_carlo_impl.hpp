#pragma once
// Definitions of monte_carlo.hpp's templates; included by the units that compile them (instances.hpp, instantiate.hpp) only.

#include <algorithm>
#include <atomic>
#include <cxxabi.h>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <type_traits>
#include <utility>

#include "sasc/memory.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/stop.hpp"
#include "sasc/validate.hpp"

namespace sasc {

namespace detail {

constexpr long kChunk = 64;  ///< episodes per reduction chunk: sums are added chunk by chunk, in order
constexpr int kStopCheckSteps = 1024;  ///< an episode looks at the stop flag every this many steps
constexpr auto kPollInterval = std::chrono::milliseconds(50);

/// One thread's buffers, sized once.
template <class Model>
struct Workspace {
  Trajectory<typename Model::State> x;
  Eigen::VectorXd u;
  Workspace(int N, int nx, int nu)
      : x(N + 1, Model::State::Zero(nx)), u(Eigen::VectorXd::Zero(Eigen::Index(N) * nu)) {}
};

/// A chunk's finite episodes: per step, the sum of x(k) and u(k) and the sum of squared deviations
/// from their running mean (Welford's update per episode, Chan's formula to merge chunks), so that
/// the spread of states with a large offset keeps its precision (the sum of squares lost it all:
/// an offset of 1e5 with a spread of 1e-5 gave a standard deviation of 0 or 500 times too large).
template <class Model>
struct ChunkSums {
  Trajectory<typename Model::State> x, x2;  ///< x2: the squared deviations' sum
  Eigen::VectorXd u, u2;
  long finite = 0;
  ChunkSums(int N, int nx, int nu)
      : x(N + 1, Model::State::Zero(nx)),
        x2(N + 1, Model::State::Zero(nx)),
        u(Eigen::VectorXd::Zero(Eigen::Index(N) * nu)),
        u2(Eigen::VectorXd::Zero(Eigen::Index(N) * nu)) {}
  void clear() {
    for (auto& s : x) s.setZero();
    for (auto& s : x2) s.setZero();
    u.setZero();
    u2.setZero();
    finite = 0;
  }
  /// One finite episode: M2 += n/(n+1) (v - mean)^2, with mean = sum/n before v is added.
  void add_episode(const Trajectory<typename Model::State>& xs, const Eigen::VectorXd& us) {
    if (finite > 0) {
      const double n = static_cast<double>(finite), w = n / (n + 1.0);
      for (std::size_t k = 0; k < x.size(); ++k) x2[k] += w * (xs[k] - x[k] / n).cwiseAbs2();
      u2 += w * (us - u / n).cwiseAbs2();
    }
    for (std::size_t k = 0; k < x.size(); ++k) x[k] += xs[k];
    u += us;
    ++finite;
  }
  /// Another chunk (Chan et al.): M2 = M2a + M2b + (mean_b - mean_a)^2 na nb / (na + nb).
  void add(const ChunkSums& s) {
    if (s.finite == 0) return;
    if (finite > 0) {
      const double na = static_cast<double>(finite), nb = static_cast<double>(s.finite), w = na * nb / (na + nb);
      for (std::size_t k = 0; k < x.size(); ++k) x2[k] += s.x2[k] + w * (s.x[k] / nb - x[k] / na).cwiseAbs2();
      u2 += s.u2 + w * (s.u / nb - u / na).cwiseAbs2();
    } else {
      for (std::size_t k = 0; k < x.size(); ++k) x2[k] = s.x2[k];
      u2 = s.u2;
    }
    for (std::size_t k = 0; k < x.size(); ++k) x[k] += s.x[k];
    u += s.u;
    finite += s.finite;
  }
};

/// The chunks' sums, added into the total in chunk order whichever thread finishes first, with at
/// most `window` chunks in flight: memory stays bounded (a run of N = 1e6 steps holds about 80 MB
/// per slot) and the sums are bit-identical for any thread count.
template <class Model>
class OrderedSums {
 public:
  using Sums = ChunkSums<Model>;
  OrderedSums(int N, int nx, int nu, long window)
      : slots_(window, Sums(N, nx, nu)), done_(window, 0), total_(N, nx, nu) {}

  /// Waits until chunk c has a free slot and returns it cleared; nullptr once `stop` is set.
  Sums* acquire(long c, const std::atomic<bool>& stop) {
    std::unique_lock<std::mutex> lock(mutex_);
    freed_.wait(lock, [&] { return c < reduced_ + window() || stop.load(); });
    if (stop.load()) return nullptr;
    Sums& s = slots_[c % window()];
    lock.unlock();
    s.clear();
    return &s;
  }
  /// Chunk c is complete: add every complete chunk that is next in order to the total.
  void release(long c) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_[c % window()] = 1;
      while (done_[reduced_ % window()]) {
        total_.add(slots_[reduced_ % window()]);
        done_[reduced_ % window()] = 0;
        ++reduced_;
      }
    }
    freed_.notify_all();
  }
  void wake() {
    { std::lock_guard<std::mutex> lock(mutex_); }
    freed_.notify_all();
  }
  Sums& total() { return total_; }

 private:
  long window() const { return static_cast<long>(slots_.size()); }
  std::mutex mutex_;
  std::condition_variable freed_;
  std::vector<Sums> slots_;
  std::vector<char> done_;
  long reduced_ = 0;  ///< chunks [0, reduced_) are in the total
  Sums total_;
};

/// Worker threads that are stopped and joined on every way out (return, exception), so that no
/// joinable std::thread is ever destroyed (which would call std::terminate); only an interrupted
/// run detaches, after a grace period, the workers still inside a model's function
/// (stop_or_abandon). Each thread holds the run (Run), so a detached one never outlives its state.
template <class Run>
class WorkerPool {
 public:
  explicit WorkerPool(std::shared_ptr<Run> run) : run_(std::move(run)) {}
  ~WorkerPool() {
    run_->stop.store(true);
    run_->sums.wake();
    join();
  }
  /// Starts `count` threads running run->work(), each holding a reference to the run; if one
  /// cannot be started, stops and joins the others and throws std::runtime_error naming the count.
  void start(int count) {
    threads_.reserve(count);
    for (int t = 0; t < count; ++t) {
      try {
        threads_.emplace_back([run = run_] {
          run->work();
          {
            std::lock_guard<std::mutex> lock(run->finished_mutex);
            ++run->finished;
          }
          run->finished_cv.notify_all();
        });
      } catch (const std::system_error& e) {
        run_->stop.store(true);
        run_->sums.wake();
        join();
        throw std::runtime_error("threads: could not start worker thread " + std::to_string(t + 1) + " of " +
                                 std::to_string(count) + " (" + e.what() + "); ask for fewer threads");
      }
    }
  }
  /// Waits up to `timeout` for all threads to finish; true when they have.
  bool wait_for(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(run_->finished_mutex);
    return run_->finished_cv.wait_for(lock, timeout, [&] { return run_->finished == threads_.size(); });
  }
  /// Stops the workers and waits up to `grace` for them. One still running then is inside a model's
  /// function that does not return (a Python callback that blocks): it is left to end on its own,
  /// which it does when the function returns (it sees the stop flag and drops its reference to the
  /// run); at the interpreter's exit such a thread parks (gil.hpp).
  void stop_or_abandon(std::chrono::milliseconds grace) {
    run_->stop.store(true);
    run_->sums.wake();
    if (wait_for(grace)) return;
    for (std::thread& th : threads_)
      if (th.joinable()) th.detach();
  }
  void join() {
    for (std::thread& th : threads_)
      if (th.joinable()) th.join();
  }

 private:
  std::shared_ptr<Run> run_;
  std::vector<std::thread> threads_;
};

/// How long an interrupted run waits for its workers before it leaves those still inside a
/// model's function behind.
constexpr auto kAbandonAfter = std::chrono::milliseconds(500);

template <class P, class = void>
struct HasCounters : std::false_type {};
template <class P>
struct HasCounters<P, std::void_t<decltype(std::declval<const P&>().counters())>> : std::true_type {};

/// The policy's counters, zeros for one without (AffinePolicy).
template <class Policy>
PolicyCounters counters_of(const Policy& policy) {
  if constexpr (HasCounters<Policy>::value) {
    return policy.counters();
  } else {
    return {};
  }
}

/// The bytes a copy of the policy holds, for one that says (MpcController::memory_bytes); 0 otherwise.
template <class P, class = void>
struct HasMemoryBytes : std::false_type {};
template <class P>
struct HasMemoryBytes<P, std::void_t<decltype(std::declval<const P&>().memory_bytes())>> : std::true_type {};
template <class Policy>
double policy_copy_bytes(const Policy& policy) noexcept {
  if constexpr (HasMemoryBytes<Policy>::value) {
    return policy.memory_bytes();
  } else {
    return 0.0;
  }
}

/// Points a policy's own interrupt check (MpcController::set_interrupt) at the run's stop flag, so
/// that a long inner solve stops with the run; nothing for a policy without one.
template <class P, class = void>
struct HasInterrupt : std::false_type {};
template <class P>
struct HasInterrupt<P, std::void_t<decltype(std::declval<P&>().set_interrupt(InterruptCheck()))>> : std::true_type {};
template <class Policy>
void stop_with(Policy& policy, const std::atomic<bool>& stop) {
  if constexpr (HasInterrupt<Policy>::value) policy.set_interrupt([&stop] { return stop.load(std::memory_order_relaxed); });
}

template <class P, class = void>
struct IsStateless : std::false_type {};
template <class P>
struct IsStateless<P, std::enable_if_t<P::kStateless>> : std::true_type {};

/// A worker thread's policy: a copy of the prototype, or the prototype itself for a policy that
/// keeps no state (AffinePolicy: its N gains are not duplicated per thread, and the run's memory stays
/// what monte_carlo_memory_bytes counts).
template <class Policy, bool kShared = IsStateless<Policy>::value>
struct ThreadPolicy {
  Policy own;
  explicit ThreadPolicy(const Policy& prototype) : own(prototype) {}
};
template <class Policy>
struct ThreadPolicy<Policy, true> {
  const Policy& own;
  explicit ThreadPolicy(const Policy& prototype) : own(prototype) {}
};

template <class Model>
struct Runner {
  SASC_MODEL_TYPES(Model);
  const Model& model;
  const SascProblem<Model>& problem;
  const QuadraticCost<Model>& cost_fn;
  const MonteCarloSettings& settings;
  const NoiseModel<Model>& noise;
  const Estimator<Model>& sa;
  const bool clamp_u;  ///< the plant saturates: controls are clamped into problem.bounds' control bounds

  /// One episode under the thread's own `policy` (reset here); returns false if it went non-finite.
  /// Fills ws.x, ws.u (the applied, clamped controls); writes cost, rmse, fell. Returns false early,
  /// with nothing written, when `stop` is set (checked every kStopCheckSteps).
  template <class Policy>
  bool episode(long index, Policy& policy, Workspace<Model>& ws, Ekf<Model>& ekf, double& cost, double& rmse,
               bool& fell, const std::atomic<bool>& stop) const {
    policy.reset();
    const int N = problem.N, nx = model.nx(), nu = model.nu(), ny = model.ny();
    Rng rng(episode_seed(settings.seed, index));
    State x = settings.random_x0 ? noise.sample_x0(problem.x0bar, rng) : problem.x0bar;
    const auto measure = [&](const State& xs) {
      return settings.noise ? Output(model.output(xs) + noise.sample_eta(rng)) : model.output(xs);
    };
    Output y = measure(x);
    State xhat = settings.estimator == EstimatorKind::kSa ? sa.map_estimate(problem.x0bar, y) : ekf.start(problem.x0bar, y);
    double J = 0.0, err2 = 0.0;
    bool down = false;
    // Blocks of kStopCheckSteps steps with the stop flag read between them: the step loop itself
    // stays as it was (a check inside it cost 2% more instructions per episode, callgrind).
    for (int k0 = 0; k0 < N; k0 += kStopCheckSteps) {
     if (k0 > 0 && stop.load(std::memory_order_relaxed)) return false;
     const int k_end = std::min(N, k0 + kStopCheckSteps);
     for (int k = k0; k < k_end; ++k) {
      Control u = policy(k, xhat);
      if (clamp_u) u = problem.bounds.clamp(u);  // the actuator saturates ("LQR clipped" for an affine policy)
      ws.x[k] = x;
      if constexpr (Model::kNu == 1) {
        ws.u(k) = u(0);
      } else {
        ws.u.segment(Eigen::Index(k) * nu, nu) = u;
      }
      J += cost_fn.stage(x, u);  // eq. (42) on the true state
      err2 += (xhat - x).squaredNorm();
      down = down || model_fallen(model, x, settings.fall_limit);
      // The plant and the SA estimator's prediction f(xhat, u) share u: one paired evaluation.
      State prediction = sized<State>(nx);
      if (settings.estimator == EstimatorKind::kSa)
        model_step_pair(model, x, xhat, u, x, prediction);
      else
        x = model.step(x, u);
      Output eta = Output::Zero(ny);
      if (settings.noise) {
        State Gw = sized<State>(nx);
        noise.sample_Gw_eta(rng, Gw, eta);  // w(k), then eta(k+1): the order of the draws is unchanged
        x += Gw;                            // eq. (21)
      }
      if (!(x.cwiseAbs().maxCoeff() <= settings.explode)) {  // also catches NaN
        fell = down;
        return false;
      }
      y = model.output(x) + eta;  // eq. (22)
      xhat = settings.estimator == EstimatorKind::kSa ? sa.map_estimate(prediction, y) : ekf.step(u, y);
     }
    }
    ws.x[N] = x;
    J += cost_fn.terminal(x);  // eq. (41)
    err2 += (xhat - x).squaredNorm();
    down = down || model_fallen(model, x, settings.fall_limit);
    cost = J;
    rmse = std::sqrt(err2 / double(nx * (N + 1)));
    fell = down;
    return std::isfinite(J) && std::isfinite(rmse);
  }
};

/// One Monte Carlo run's state: copies of the problem, the settings (without the calling thread's
/// callbacks) and the policy's prototype, the shared read-only parts (noise model, estimator, EKF
/// prototype, cost), the results and the reduction, the counters and the first error. Each worker
/// holds a reference (WorkerPool), so that the run outlives a worker the caller left behind.
template <class Model, class Policy>
struct Run {
  SASC_MODEL_TYPES(Model);
  SascProblem<Model> problem;
  MonteCarloSettings settings;
  Policy policy;
  NoiseModel<Model> noise;
  Estimator<Model> sa;
  Ekf<Model> ekf_prototype;
  QuadraticCost<Model> cost_fn;
  Runner<Model> runner;
  int N, nx, nu, threads;
  long n, chunks;
  bool state_bounds;
  MonteCarloResult<Model> out;
  OrderedSums<Model> sums;
  std::atomic<long> next_chunk{0}, episodes_done{0};
  std::atomic<bool> stop{false};
  std::mutex error_mutex;
  std::exception_ptr error;
  std::mutex counters_mutex;
  PolicyCounters counters;  // integer sums: exact in any order
  std::mutex finished_mutex;  // WorkerPool's: the workers that have returned
  std::condition_variable finished_cv;
  std::size_t finished = 0;

  Run(const SascProblem<Model>& p, const Policy& prototype, const MonteCarloSettings& s, int thread_count, bool clamp_u,
      bool bounded_states)
      : problem(p),
        settings(without_callbacks(s)),
        policy(prototype),
        noise(p.noise, p.model.nx(), p.model.ny()),
        sa(p.model, p.noise.M0, p.noise.R_eta, p.N, StepRule::kNewton),
        ekf_prototype(p.model, p.noise.M0, process_noise(p), p.noise.R_eta),
        cost_fn(p.cost()),
        runner{problem.model, problem, cost_fn, settings, noise, sa, clamp_u},
        N(p.N),
        nx(p.model.nx()),
        nu(p.model.nu()),
        threads(thread_count),
        n(s.episodes),
        chunks((s.episodes + kChunk - 1) / kChunk),
        state_bounds(bounded_states),
        sums(p.N, p.model.nx(), p.model.nu(), 2L * thread_count) {
    out.cost = Eigen::VectorXd::Zero(n);
    out.est_rmse = Eigen::VectorXd::Zero(n);
    out.fell.assign(n, 0);
    out.finite.assign(n, 0);
    if (state_bounds) out.state_violation = Eigen::VectorXd::Zero(n);
  }

  static MonteCarloSettings without_callbacks(MonteCarloSettings s) {
    s.interrupt = nullptr;  // the calling thread's (they may hold Python objects)
    s.progress = nullptr;
    return s;
  }
  static MatXX process_noise(const SascProblem<Model>& p) {
    const MatXX Qp = p.noise.G * p.noise.Q_w * p.noise.G.transpose();
    return 0.5 * (Qp + Qp.transpose());
  }

  /// A worker: takes chunks of episodes until none is left or the run stops.
  void work() {
    const Bounds<Model>& bounds = problem.bounds;
    const RunStopScope stop_scope(&stop);  // a run-time model's functions are not called once the run stops
    try {
      detail::Workspace<Model> ws(N, nx, nu);
      Ekf<Model> ekf = ekf_prototype;
      detail::ThreadPolicy<Policy> thread_policy(policy);  // a policy may keep state (a warm start, counters)
      auto& own = thread_policy.own;
      if constexpr (!detail::IsStateless<Policy>::value) detail::stop_with(own, stop);
      const PolicyCounters before = detail::counters_of(own);
      struct AddCounters {  // on every way out, so that an early return still counts what it ran
        const Policy& own;
        const PolicyCounters& before;
        std::mutex& mutex;
        PolicyCounters& total;
        ~AddCounters() {
          PolicyCounters c = detail::counters_of(own);
          c.solves -= before.solves;
          c.iterations -= before.iterations;
          c.fallbacks -= before.fallbacks;
          c.seconds -= before.seconds;
          std::lock_guard<std::mutex> lock(mutex);
          total += c;
        }
      } add_counters{own, before, counters_mutex, counters};
      for (long c = next_chunk++; c < chunks && !stop.load(); c = next_chunk++) {
        auto* s = sums.acquire(c, stop);
        if (s == nullptr) return;
        const long last = std::min(n, (c + 1) * detail::kChunk);
        for (long i = c * detail::kChunk; i < last; ++i) {
          double cost = 0.0, rmse = 0.0;
          bool fell = false;
          const bool ok = runner.episode(settings.first_episode + i, own, ws, ekf, cost, rmse, fell, stop);
          if (stop.load(std::memory_order_relaxed)) return;  // the run is abandoned: its numbers are not used
          out.finite[i] = ok;
          out.fell[i] = fell;
          out.cost(i) = ok ? cost : std::numeric_limits<double>::infinity();
          out.est_rmse(i) = ok ? rmse : std::numeric_limits<double>::infinity();
          if (state_bounds)  // of the true states x(0..N); an episode that went non-finite: +inf
            out.state_violation(i) = ok ? bounds.state_violation(ws.x) : std::numeric_limits<double>::infinity();
          if (!ok) continue;
          s->add_episode(ws.x, ws.u);
        }
        sums.release(c);
        episodes_done.fetch_add(last - c * detail::kChunk, std::memory_order_relaxed);
      }
    } catch (abi::__forced_unwind&) {
      throw;  // a thread ended by the runtime (CPython 3.11 at exit, waiting for the GIL) must unwind
    } catch (const RunStopped&) {
      // The run was stopped (an interrupt, or another worker's error, which is the one reported).
    } catch (...) {
      {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
      stop.store(true);
      sums.wake();
    }
  }
};

}  // namespace detail

template <class Model, class Policy>
MonteCarloResult<Model> run_monte_carlo(const SascProblem<Model>& problem, const Policy& policy,
                                        const MonteCarloSettings& settings) {
  SASC_MODEL_TYPES(Model);
  const Model& model = problem.model;
  const int N = problem.N, nx = model.nx(), nu = model.nu();
  require_horizon("N", N);
  validate(settings);
  if (problem.S_from_dare)
    throw std::invalid_argument("S: the Monte Carlo runner needs the terminal weight itself (S_from_dare is not supported)");
  validate_problem(problem);
  Bounds<Model> bounds = problem.bounds;
  bounds.resize(nx, nu);  // a run-time model's empty bounds: none
  const bool clamp_u = bounds.has_control_bounds(), state_bounds = bounds.has_state_bounds();
  policy.validate(N, nx, nu);
  const long n = settings.episodes;
  const long chunks = (n + detail::kChunk - 1) / detail::kChunk;
  const int threads = static_cast<int>(std::min<long>(settings.threads, chunks));
  // The caller keeps a copy of the per-episode results too: count them twice. A policy with state
  // (an MpcController) is copied once per thread and once for the run; the estimator's buffers are
  // sized by N.
  const double copies = detail::IsStateless<Policy>::value ? 0.0 : (threads + 1) * detail::policy_copy_bytes(policy);
  const double need = monte_carlo_memory_bytes(N, n, threads, nx, nu, state_bounds) +
                      n * ((state_bounds ? 3 : 2) * sizeof(double) + 2) + copies +
                      Estimator<Model>::memory_bytes(N, nx);
  require_memory("episodes, N, threads",
                 "a run of " + std::to_string(n) + " episodes of N = " + std::to_string(N) + " steps on " +
                     std::to_string(threads) + " threads" +
                     (copies > 0 ? " (with a copy of the policy per thread and one for the run, " +
                                       megabytes(copies / (threads + 1)) + " each)"
                                 : std::string()),
                 need,
                 "run fewer episodes per call (36 bytes each) or fewer threads (about " +
                     megabytes(monte_carlo_memory_bytes(N, 0, 2, nx, nu, state_bounds) -
                               monte_carlo_memory_bytes(N, 0, 1, nx, nu, state_bounds) + copies / (threads + 1)) +
                     " each)");
  SascProblem<Model> bounded = problem;  // the runner reads the resized bounds
  bounded.bounds = bounds;
  // Everything the workers touch, owned by them and by this thread (detail::Run): an interrupted
  // run can return while a worker is still inside a model's function that blocks.
  auto run = std::make_shared<detail::Run<Model, Policy>>(bounded, policy, settings, threads, clamp_u, state_bounds);
  if (threads == 1 && !settings.interrupt && !settings.progress) {
    run->work();
  } else {
    // The calling thread watches: Ctrl-C (through `interrupt`) and progress, about every 50 ms.
    detail::WorkerPool<detail::Run<Model, Policy>> pool(run);
    pool.start(threads);
    if (settings.progress) settings.progress(0);
    bool finished = false;
    do {
      finished = pool.wait_for(detail::kPollInterval);
      if (!finished && settings.interrupt && settings.interrupt()) {
        pool.stop_or_abandon(detail::kAbandonAfter);
        MonteCarloResult<Model> interrupted;
        interrupted.interrupted = true;
        return interrupted;
      }
      if (settings.progress) settings.progress(run->episodes_done.load());
    } while (!finished);
  }  // the pool stops and joins its threads here, on every other way out
  if (run->error) std::rethrow_exception(run->error);

  MonteCarloResult<Model> out = std::move(run->out);
  auto& total = run->sums.total();
  out.sum_x = std::move(total.x);
  out.ssd_x = std::move(total.x2);
  out.sum_u = std::move(total.u);
  out.ssd_u = std::move(total.u2);
  out.finite_count = total.finite;
  out.policy = run->counters;
  return out;
}

}  // namespace sasc
