#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <atomic>
#include <chrono>
#include <cmath>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "sasc/dynamic_model.hpp"
#include "sasc/ekf.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/paper.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using Problem = SascProblem<CartPole>;
using Policy = AffinePolicy<CartPole>;
using Result = MonteCarloResult<CartPole>;

Policy lqr_policy(const Problem& p, const RowX& K) {
  Policy pol;
  pol.u_ff = Eigen::VectorXd::Zero(p.N);
  pol.K.assign(p.N, K);  // u = u_ff - K (xhat - x_ref) = -K xhat
  pol.x_ref.assign(p.N, State::Zero());
  return pol;
}

/// The DARE gain of the model linearised at the upright (its Jacobians there).
RowX upright_gain(const Problem& p) {
  State next, B;
  MatXX A;
  p.model.step_jacobians(State::Zero(), 0.0, next, A, B);
  return solve_dare<CartPole>(A, B, p.Q, 2 * p.R).K;
}

TEST(MonteCarlo, AffinePolicyAppliesUffMinusKTimesTheDeviation) {
  // The sign convention of every gain in sasc: u(k) = u_ff(k) - K(k) (xhat - x_ref(k)). Exact
  // binary numbers, so the controls are exact; the other sign would give 7.5 and 2.
  Policy pol;
  pol.u_ff = Eigen::Vector2d(0.5, 3.0);
  pol.K = {RowX(1.0, 2.0, 3.0, 4.0), RowX(-1.0, 0.5, 0.0, 2.0)};
  pol.x_ref.assign(2, State(0.5, 0.25, 0.0, -1.0));
  const State xhat(1.5, 0.25, 2.0, -1.0);  // xhat - x_ref = (1, 0, 2, 0)
  EXPECT_EQ(pol(0, xhat)(0), 0.5 - 7.0);
  EXPECT_EQ(pol(1, xhat)(0), 3.0 + 1.0);
  // Several inputs (the matrix branch): nu = 2, nx = 3, one step.
  AffinePolicy<DynamicModel> two;
  two.u_ff = Eigen::Vector2d(1.0, 2.0);
  Eigen::MatrixXd K(2, 3);
  K << 1.0, 0.0, 2.0, 0.0, -1.0, 1.0;
  two.K = {K};
  two.x_ref = {Eigen::Vector3d(0.5, 0.0, -1.0)};
  const Eigen::VectorXd u = two(0, Eigen::Vector3d(1.5, 2.0, 2.0));  // deviation (1, 2, 3): K e = (7, 1)
  EXPECT_TRUE(u == Eigen::Vector2d(1.0 - 7.0, 2.0 - 1.0)) << u.transpose();
  // And through the runner: a noise-free episode from x0 applies u(0) = u_ff(0) - K(0) (x0 - x_ref(0)).
  Problem p = paper_problem();
  p.N = 2;
  MonteCarloSettings s;
  s.episodes = 1;
  s.noise = false;
  const Result r = run_monte_carlo(p, pol, s);
  const double u0 = 0.5 - pol.K[0].dot(p.x0bar - pol.x_ref[0]);
  EXPECT_NEAR(r.sum_u(0), u0, 1e-12 * (1.0 + std::abs(u0)));
}

TEST(MonteCarlo, ResultDoesNotDependOnThreadCount) {
  Problem p = paper_problem();
  const Policy pol = lqr_policy(p, upright_gain(p));
  for (EstimatorKind est : {EstimatorKind::kSa, EstimatorKind::kEkf}) {
    MonteCarloSettings s;
    s.episodes = 1000;
    s.seed = 3;
    s.random_x0 = true;
    s.estimator = est;
    s.threads = 1;
    const Result one = run_monte_carlo(p, pol, s);
    s.threads = 4;
    const Result four = run_monte_carlo(p, pol, s);
    EXPECT_EQ(one.cost, four.cost);
    EXPECT_EQ(one.fell, four.fell);
    EXPECT_EQ(one.finite_count, four.finite_count);
    for (int k = 0; k <= p.N; ++k) EXPECT_EQ(one.sum_x[k], four.sum_x[k]);
  }
}

TEST(MonteCarlo, NoiseFreeEpisodeIsTheRollout) {
  Problem p = paper_problem();
  const RowX K = upright_gain(p);
  MonteCarloSettings s;
  s.episodes = 2;
  s.noise = false;
  const Result r = run_monte_carlo(p, lqr_policy(p, K), s);
  State x = p.x0bar;
  double J = 0.0;
  for (int k = 0; k < p.N; ++k) {
    const double u = -K.dot(x);
    J += 0.5 * x.dot(p.Q * x) + p.R(0, 0) * u * u;
    x = p.model.step(x, u);
  }
  J += 0.5 * x.dot(p.S * x);
  EXPECT_NEAR(r.cost(0), J, 1e-10 * J);
  EXPECT_EQ(r.cost(0), r.cost(1));
}

TEST(MonteCarlo, RejectsBadSettings) {
  Problem p = paper_problem();
  const Policy pol = lqr_policy(p, upright_gain(p));
  MonteCarloSettings s;
  s.episodes = 0;
  EXPECT_THROW(run_monte_carlo(p, pol, s), std::invalid_argument);
  s = {};
  s.threads = 0;
  EXPECT_THROW(run_monte_carlo(p, pol, s), std::invalid_argument);
  Policy short_pol = lqr_policy(p, upright_gain(p));
  short_pol.K.pop_back();
  EXPECT_THROW(run_monte_carlo(p, short_pol, MonteCarloSettings{}), std::invalid_argument);
}

TEST(MonteCarlo, RefusesEpisodesAndThreadsBeyondTheCaps) {
  Problem p = paper_problem();
  const Policy pol = lqr_policy(p, upright_gain(p));
  MonteCarloSettings s;
  s.episodes = kMaxEpisodes + 1;
  EXPECT_THROW(run_monte_carlo(p, pol, s), std::invalid_argument);
  s = {};
  s.threads = kMaxThreads + 1;
  EXPECT_THROW(run_monte_carlo(p, pol, s), std::invalid_argument);
}

TEST(MonteCarlo, WatchedRunsGiveTheSameNumbersAndReportProgress) {
  // With an interrupt check or a progress callback the episodes run on worker threads while the
  // calling thread watches; the numbers are those of the plain run.
  Problem p = paper_problem();
  const Policy pol = lqr_policy(p, upright_gain(p));
  MonteCarloSettings s;
  s.episodes = 1000;  // 16 chunks: the ordered reduction has work to order
  s.seed = 5;
  s.random_x0 = true;
  const Result plain = run_monte_carlo(p, pol, s);
  std::vector<long> seen;
  s.threads = 2;
  s.interrupt = [] { return false; };
  s.progress = [&](long done) { seen.push_back(done); };
  const Result watched = run_monte_carlo(p, pol, s);
  EXPECT_FALSE(watched.interrupted);
  EXPECT_EQ(plain.cost, watched.cost);
  EXPECT_EQ(plain.finite_count, watched.finite_count);
  for (int k = 0; k <= p.N; ++k) EXPECT_EQ(plain.ssd_x[k], watched.ssd_x[k]);
  ASSERT_GE(seen.size(), 2u);
  EXPECT_EQ(seen.front(), 0);
  EXPECT_EQ(seen.back(), s.episodes);
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
}

TEST(MonteCarlo, AnInterruptStopsTheWorkersInsideLongEpisodes) {
  // N = 1e6 steps: one episode alone takes seconds; the workers look at the stop flag every 1024
  // steps, so the run ends soon after the check says stop (the first poll, at about 50 ms).
  Problem p = paper_problem();
  p.N = 1'000'000;
  Policy pol{Eigen::VectorXd::Zero(p.N), Trajectory<RowX>(p.N, RowX::Zero()), Trajectory<State>(p.N, State::Zero())};
  MonteCarloSettings s;
  s.episodes = 4;
  s.threads = 2;
  int polls = 0;
  s.interrupt = [&] { return ++polls >= 1; };
  const auto start = std::chrono::steady_clock::now();
  const Result r = run_monte_carlo(p, pol, s);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_TRUE(r.interrupted);
  EXPECT_EQ(polls, 1);
  EXPECT_LT(seconds, 10.0);  // not a speed claim: without the stop flag, 2 episodes of 1e6 steps per thread
                             // take about 17 s here (Release), far longer under the sanitizers
}

TEST(MonteCarlo, AnExceptionInTheWatcherStopsAndJoinsTheWorkers) {
  Problem p = paper_problem();
  const Policy pol = lqr_policy(p, upright_gain(p));
  MonteCarloSettings s;
  s.episodes = 100000;
  s.threads = 2;
  s.progress = [](long done) {
    if (done > 0) throw std::runtime_error("from the progress callback");
  };
  EXPECT_THROW(run_monte_carlo(p, pol, s), std::runtime_error);  // not std::terminate
}

// glibc's heap statistics; a sanitizer build has an allocator of its own that they do not see
// (gcc says so with __SANITIZE_ADDRESS__, clang 14 only through __has_feature).
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SASC_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define SASC_TEST_ASAN 1
#endif
#if defined(__GLIBC__) && (__GLIBC__ > 2 || __GLIBC_MINOR__ >= 33) && !defined(SASC_TEST_ASAN)
std::size_t heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}

TEST(MonteCarlo, MemoryDoesNotGrowWithTheNumberOfChunks) {
  // The partial sums (80 bytes per time step each) are reduced in order through 2 * threads slots,
  // not kept for every chunk of 64 episodes: 50 times the episodes cost only their 18 bytes each.
  // (Before: one set of sums per chunk, 3.8 MB more here and past 4 GB for N = 1e6.)
  Problem p = paper_problem();
  p.N = 1000;
  Policy pol{Eigen::VectorXd::Zero(p.N), Trajectory<RowX>(p.N, RowX::Zero()), Trajectory<State>(p.N, State::Zero())};
  const auto peak_extra = [&](long episodes) {
    MonteCarloSettings s;
    s.episodes = episodes;
    s.threads = 1;
    s.noise = false;
    const std::size_t before = heap_in_use();
    std::size_t peak = 0;
    s.progress = [&](long) { peak = std::max(peak, heap_in_use()); };
    run_monte_carlo(p, pol, s);
    return static_cast<double>(peak) - static_cast<double>(before);
  };
  const double small = peak_extra(64), large = peak_extra(64 * 50);
  EXPECT_GT(small, 3 * 80.0 * p.N);  // the statistics see the run's buffers: 2 slots and the total
  EXPECT_LT(large - small, 18.0 * 64 * 49 + 64 * 1024);
}
#endif

TEST(Ekf, CovarianceStaysSymmetricPositiveAndShrinksWithMeasurements) {
  const Problem p = paper_problem();
  Ekf<CartPole> ekf(p.model, p.noise.M0, p.noise.Q_w, p.noise.R_eta);
  ekf.start(p.x0bar, Output(0.01, -1.0));
  for (int k = 0; k < 50; ++k) ekf.step(CartPole::Control::Zero(), Output(0.01, -1.0));
  const MatXX& P = ekf.covariance();
  EXPECT_LT((P - P.transpose()).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_GT(test::symmetric_eigenvalues(P).minCoeff(), 0.0);
  EXPECT_LT(P.trace(), p.noise.M0.trace() / 100);  // velocities are inferred, not only positions
}

TEST(FiniteHorizonLqr, ConvergesToTheDareBackwardInTime) {
  const Problem p = paper_problem();
  State next, B;
  MatXX A;
  p.model.step_jacobians(State::Zero(), 0.0, next, A, B);  // the linearisation at the upright
  const LqrSolution<CartPole> dare = solve_dare<CartPole>(A, B, p.Q, 2 * p.R);
  const FiniteHorizonLqr<CartPole> fh = solve_finite_horizon<CartPole>(A, B, p.Q, 2 * p.R, p.Q, 300);
  EXPECT_LT((fh.K[0] - dare.K).cwiseAbs().maxCoeff(), 1e-8 * dare.K.cwiseAbs().maxCoeff());
  EXPECT_EQ(fh.P[300], p.Q);
}

}  // namespace
}  // namespace sasc
