// Proves the solver iterations allocate nothing, two ways: a counting global operator new (solves
// whose iteration counts differ by a factor of ten must allocate the same number of times; the few
// left are the status message written once at the end), and Eigen's run-time malloc check, which
// aborts on any Eigen heap allocation inside solve() (this binary is built with
// EIGEN_RUNTIME_NO_MALLOC and assertions on).

#include <gtest/gtest.h>

#include <atomic>
#include <functional>
#include <cstdlib>
#include <new>

#include "sasc/ilqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/mpc.hpp"
#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"

namespace {
std::atomic<long> g_allocations{0};
}

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace sasc {
namespace {

long allocations_during(const std::function<void()>& fn) {
  const long before = g_allocations.load();
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);
#endif
  fn();
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  return g_allocations.load() - before;
}

#ifdef EIGEN_RUNTIME_NO_MALLOC
TEST(NoAllocation, EigenMallocCheckIsActive) {
  Eigen::internal::set_is_malloc_allowed(false);
  EXPECT_DEATH({ Eigen::VectorXd v(100); v.setZero(); }, "");
  Eigen::internal::set_is_malloc_allowed(true);
}
#endif

TEST(NoAllocation, SascIterationsDoNotAllocate) {
  const SascProblem<CartPole> p = paper_problem();
  for (StateEstimator est : {StateEstimator::kSa, StateEstimator::kEkf}) {
    for (InitialEstimate initial : {InitialEstimate::kPrior, InitialEstimate::kMeasured}) {
      for (NoiseMode mode : {NoiseMode::kNone, NoiseMode::kCommon, NoiseMode::kFresh}) {
        for (StepRule rule : {StepRule::kNewton, StepRule::kAdam, StepRule::kGradient}) {
          SascSettings few, many;
          few.estimator = many.estimator = est;
          few.initial_estimate = many.initial_estimate = initial;
          few.noise = many.noise = mode;
          few.step_rule = many.step_rule = rule;
          few.a2.a = many.a2.a = 0.01;
          few.max_iter = 5;
          many.max_iter = 50;
          SascSolver<CartPole> a(p, few), b(p, many);
          const long n_few = allocations_during([&] { a.solve(); });
          const long n_many = allocations_during([&] { b.solve(); });
          ASSERT_EQ(a.iterations(), 5);
          ASSERT_EQ(b.iterations(), 50);
          EXPECT_EQ(n_few, n_many) << "estimator " << kStateEstimatorNames[int(est)] << ", initial "
                                   << kInitialEstimateNames[int(initial)] << ", noise mode " << int(mode)
                                   << ", rule " << step_rule_name(rule);
          EXPECT_LE(n_many, 4);
        }
      }
    }
  }
}

TEST(NoAllocation, IlqrIterationsDoNotAllocate) {
  const SascProblem<CartPole> p = paper_problem();
  IlqrSettings few, many;
  few.max_iter = 2;
  many.max_iter = 15;
  few.tol = many.tol = 1e-300;  // run to the cap
  IlqrSolver<CartPole> a(p, few), b(p, many);
  const long n_few = allocations_during([&] { a.solve(); });
  const long n_many = allocations_during([&] { b.solve(); });
  ASSERT_GT(b.iterations(), a.iterations());
  EXPECT_EQ(n_few, n_many);
}

TEST(NoAllocation, MonteCarloEpisodesDoNotAllocate) {
  // 5 and 60 episodes both fit one reduction chunk: any per-episode allocation would show as a
  // difference. (Counts operator new only: the set-up's Eigen buffers are sized per call.)
  const SascProblem<CartPole> p = paper_problem();
  AffinePolicy<CartPole> pol{Eigen::VectorXd::Zero(p.N), Trajectory<RowX>(p.N, RowX::Zero()), Trajectory<State>(p.N, State::Zero())};
  for (EstimatorKind est : {EstimatorKind::kSa, EstimatorKind::kEkf}) {
    MonteCarloSettings few, many;
    few.estimator = many.estimator = est;
    few.episodes = 5;
    many.episodes = 60;
    const long before_few = g_allocations.load();
    run_monte_carlo(p, pol, few);
    const long n_few = g_allocations.load() - before_few;
    const long before_many = g_allocations.load();
    run_monte_carlo(p, pol, many);
    EXPECT_EQ(n_few, g_allocations.load() - before_many);
  }
}

TEST(NoAllocation, OneMpcStepDoesNotAllocate) {
  // Warm-started steps (the usual case) and a cold one after reset(), with and without bounds
  // (the clamp and the projection of the estimate), SASC and DDP inside.
  for (bool bounded : {false, true}) {
    SascProblem<CartPole> p = paper_problem();
    if (bounded) {
      p.bounds.u_min(0) = -5.0;
      p.bounds.u_max(0) = 5.0;
      p.bounds.x_min(2) = -1.5;
    }
    for (MpcSolver solver : {MpcSolver::kSasc, MpcSolver::kDdp}) {
      MpcSettings s;
      s.solver = solver;
      MpcController<CartPole> mpc(p, s);
      State x = p.x0bar;
      x = p.model.step(x, mpc(0, x));  // the first (cold) call
      long n = 0;
      for (int k = 1; k < 6; ++k) n += allocations_during([&] { x = p.model.step(x, mpc(k, x)); });
      mpc.reset();
      n += allocations_during([&] { x = p.model.step(x, mpc(6, x)); });
      EXPECT_EQ(n, 0) << kMpcSolverNames[int(solver)] << (bounded ? ", bounded" : "");
      EXPECT_EQ(mpc.counters().fallbacks, 0);
    }
  }
}

TEST(NoAllocation, MonteCarloMpcEpisodesDoNotAllocate) {
  // As for the affine policy: 2 and 20 episodes in one chunk allocate the same (the thread's copy
  // of the controller is made once).
  const SascProblem<CartPole> p = paper_problem();
  MpcSettings mpc;
  mpc.solver = MpcSolver::kDdp;
  mpc.horizon = 10;
  const MpcController<CartPole> controller(p, mpc);
  MonteCarloSettings few, many;
  few.episodes = 2;
  many.episodes = 20;
  const long before_few = g_allocations.load();
  run_monte_carlo(p, controller, few);
  const long n_few = g_allocations.load() - before_few;
  const long before_many = g_allocations.load();
  run_monte_carlo(p, controller, many);
  EXPECT_EQ(n_few, g_allocations.load() - before_many);
}

}  // namespace
}  // namespace sasc
