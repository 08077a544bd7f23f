#include "sasc/monte_carlo.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include "sasc/linear_model.hpp"
#include "sasc/validate.hpp"

namespace sasc {

EstimatorKind parse_estimator_kind(const std::string& name) {
  if (name == "sa") return EstimatorKind::kSa;
  if (name == "ekf") return EstimatorKind::kEkf;
  throw std::invalid_argument("estimator must be 'sa' or 'ekf', got '" + name + "'");
}

std::uint64_t episode_seed(std::uint64_t seed, long episode) noexcept {
  // Rng's constructor runs splitmix64 over this, so neighbouring episodes get unrelated streams.
  return seed ^ (0xD1B54A32D192ED03ULL * (static_cast<std::uint64_t>(episode) + 1));
}

namespace {

constexpr long kChunk = 64;  ///< episodes per reduction chunk: sums are added chunk by chunk, in order

/// One thread's buffers, sized once.
struct Workspace {
  Trajectory<State> x;
  Eigen::VectorXd u;
  explicit Workspace(int N) : x(N + 1, State::Zero()), u(Eigen::VectorXd::Zero(N)) {}
};

struct ChunkSums {
  Trajectory<State> x, x2;
  Eigen::VectorXd u, u2;
  long finite = 0;
  explicit ChunkSums(int N)
      : x(N + 1, State::Zero()), x2(N + 1, State::Zero()), u(Eigen::VectorXd::Zero(N)), u2(Eigen::VectorXd::Zero(N)) {}
};

template <class Model>
struct Runner {
  const Model& model;
  const SascProblem& problem;
  const AffinePolicy& policy;
  const MonteCarloSettings& settings;
  const NoiseModel& noise;
  const Estimator& sa;

  /// One episode; returns false if it went non-finite. Fills ws.x, ws.u; writes cost, rmse, fell.
  bool episode(long index, Workspace& ws, Ekf& ekf, double& cost, double& rmse, bool& fell) const {
    const int N = problem.N;
    Rng rng(episode_seed(settings.seed, index));
    State x = settings.random_x0 ? noise.sample_x0(problem.x0bar, rng) : problem.x0bar;
    const auto measure = [&](const State& xs) {
      return settings.noise ? Output(CartPole::output(xs) + noise.sample_eta(rng)) : CartPole::output(xs);
    };
    Output y = measure(x);
    State xhat = settings.estimator == EstimatorKind::kSa ? sa.map_estimate(problem.x0bar, y) : ekf.start(problem.x0bar, y);
    double J = 0.0, err2 = 0.0;
    bool down = false;
    for (int k = 0; k < N; ++k) {
      const double u = policy(k, xhat);
      ws.x[k] = x;
      ws.u(k) = u;
      J += 0.5 * x.dot(problem.Q * x) + problem.R * u * u;  // eq. (42) on the true state
      err2 += (xhat - x).squaredNorm();
      down = down || std::abs(x(0)) > settings.fall_limit;
      // The plant and the SA estimator's prediction f(xhat, u) share u: one paired evaluation.
      State prediction;
      if (settings.estimator == EstimatorKind::kSa)
        model.step_pair(x, xhat, u, x, prediction);
      else
        x = model.step(x, u);
      Output eta = Output::Zero();
      if (settings.noise) {
        State Gw;
        noise.sample_Gw_eta(rng, Gw, eta);  // w(k), then eta(k+1): the order of the draws is unchanged
        x += Gw;                            // eq. (21)
      }
      if (!(x.cwiseAbs().maxCoeff() <= settings.explode)) {  // also catches NaN
        fell = down;
        return false;
      }
      y = CartPole::output(x) + eta;  // eq. (22)
      xhat = settings.estimator == EstimatorKind::kSa ? sa.map_estimate(prediction, y) : ekf.step(model, u, y);
    }
    ws.x[N] = x;
    J += 0.5 * x.dot(problem.S * x);  // eq. (41)
    err2 += (xhat - x).squaredNorm();
    down = down || std::abs(x(0)) > settings.fall_limit;
    cost = J;
    rmse = std::sqrt(err2 / double(kNx * (N + 1)));
    fell = down;
    return std::isfinite(J) && std::isfinite(rmse);
  }
};

}  // namespace

template <class Model>
MonteCarloResult run_monte_carlo(const Model& model, const SascProblem& problem, const AffinePolicy& policy,
                                 const MonteCarloSettings& settings) {
  const int N = problem.N;
  if (N < 1) throw std::invalid_argument("N must be >= 1, got " + std::to_string(N));
  if (settings.episodes < 1) throw std::invalid_argument("episodes must be >= 1, got " + std::to_string(settings.episodes));
  if (settings.first_episode < 0) throw std::invalid_argument("first_episode must be >= 0");
  if (settings.threads < 1) throw std::invalid_argument("threads must be >= 1, got " + std::to_string(settings.threads));
  require_positive("fall_limit", settings.fall_limit);
  require_positive("explode", settings.explode);
  require_finite("x0", problem.x0bar);
  require_positive("R", problem.R);
  require_covariance("Q", problem.Q, kNx, false);
  if (problem.S_from_dare)
    throw std::invalid_argument("S: the Monte Carlo runner needs the terminal weight itself (S_from_dare is not supported)");
  require_covariance("S", problem.S, kNx, false);
  policy.validate(N);
  const NoiseModel noise(problem.noise);
  const Estimator sa(problem.noise.M0, problem.noise.R_eta, N, StepRule::kNewton);
  const MatXX Qp = problem.noise.G * problem.noise.Q_w * problem.noise.G.transpose();
  const Ekf ekf_prototype(problem.noise.M0, 0.5 * (Qp + Qp.transpose()), problem.noise.R_eta);

  const long n = settings.episodes;
  MonteCarloResult out;
  out.cost = Eigen::VectorXd::Zero(n);
  out.est_rmse = Eigen::VectorXd::Zero(n);
  out.fell.assign(n, 0);
  out.finite.assign(n, 0);
  const long chunks = (n + kChunk - 1) / kChunk;
  std::vector<ChunkSums> sums(chunks, ChunkSums(N));
  const Runner<Model> runner{model, problem, policy, settings, noise, sa};
  std::atomic<long> next_chunk{0};

  const auto work = [&]() {
    Workspace ws(N);
    Ekf ekf = ekf_prototype;
    for (long c = next_chunk++; c < chunks; c = next_chunk++) {
      ChunkSums& s = sums[c];
      for (long i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) {
        double cost = 0.0, rmse = 0.0;
        bool fell = false;
        const bool ok = runner.episode(settings.first_episode + i, ws, ekf, cost, rmse, fell);
        out.finite[i] = ok;
        out.fell[i] = fell;
        out.cost(i) = ok ? cost : std::numeric_limits<double>::infinity();
        out.est_rmse(i) = ok ? rmse : std::numeric_limits<double>::infinity();
        if (!ok) continue;
        ++s.finite;
        for (int k = 0; k <= N; ++k) {
          s.x[k] += ws.x[k];
          s.x2[k] += ws.x[k].cwiseAbs2();
        }
        s.u += ws.u;
        s.u2 += ws.u.cwiseAbs2();
      }
    }
  };
  const int threads = static_cast<int>(std::min<long>(settings.threads, chunks));
  if (threads <= 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    pool.reserve(threads);
    for (int t = 0; t < threads; ++t) pool.emplace_back(work);
    for (auto& th : pool) th.join();
  }

  ChunkSums total(N);
  for (const ChunkSums& s : sums) {  // fixed order: independent of which thread ran which chunk
    for (int k = 0; k <= N; ++k) {
      total.x[k] += s.x[k];
      total.x2[k] += s.x2[k];
    }
    total.u += s.u;
    total.u2 += s.u2;
    total.finite += s.finite;
  }
  out.sum_x = std::move(total.x);
  out.sum_x2 = std::move(total.x2);
  out.sum_u = std::move(total.u);
  out.sum_u2 = std::move(total.u2);
  out.finite_count = total.finite;
  return out;
}

template MonteCarloResult run_monte_carlo<CartPole>(const CartPole&, const SascProblem&, const AffinePolicy&,
                                                    const MonteCarloSettings&);
template MonteCarloResult run_monte_carlo<LinearModel>(const LinearModel&, const SascProblem&, const AffinePolicy&,
                                                       const MonteCarloSettings&);

}  // namespace sasc
