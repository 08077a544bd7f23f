// Proves the solver iterations allocate nothing, on the very Release core the module links: this
// binary defines malloc, calloc, realloc and the aligned allocators (forwarding to glibc's
// __libc_* entry points) and counts every call. Eigen's heap buffers (aligned_malloc is std::malloc
// on this platform), operator new (libstdc++'s calls malloc) and the containers all go through them.
// Solves whose iteration counts differ by a factor of ten must allocate the same number of times;
// the few left are the status message written once at the end.

#include <gtest/gtest.h>
#include <malloc.h>

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <functional>
#include <memory>
#include <string>

#include "sasc/dynamic_model.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/mpc.hpp"
#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"

namespace {
std::atomic<long> g_allocations{0};
void count_allocation() noexcept { g_allocations.fetch_add(1, std::memory_order_relaxed); }
}  // namespace

// glibc's own allocator, under the names it exports for this purpose (free is not replaced: every
// block below comes from the same allocator).
extern "C" {
void* __libc_malloc(std::size_t n) noexcept;
void* __libc_calloc(std::size_t count, std::size_t n) noexcept;
void* __libc_realloc(void* p, std::size_t n) noexcept;
void* __libc_memalign(std::size_t alignment, std::size_t n) noexcept;

void* malloc(std::size_t n) noexcept {
  count_allocation();
  return __libc_malloc(n);
}
void* calloc(std::size_t count, std::size_t n) noexcept {
  count_allocation();
  return __libc_calloc(count, n);
}
void* realloc(void* p, std::size_t n) noexcept {
  count_allocation();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t alignment, std::size_t n) noexcept {
  count_allocation();
  return __libc_memalign(alignment, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) noexcept {
  count_allocation();
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) noexcept {
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) return EINVAL;
  count_allocation();
  void* p = __libc_memalign(alignment, n);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
}

namespace sasc {
namespace {

long allocations_during(const std::function<void()>& fn) {
  const long before = g_allocations.load();
  fn();
  return g_allocations.load() - before;
}

void* volatile g_escape = nullptr;  // keeps the probes' buffers from being optimised away

TEST(NoAllocation, TheCountSeesEveryAllocator) {
  // The check itself: each way the core could allocate is counted (a count that stayed at zero
  // would pass every test below).
  EXPECT_EQ(allocations_during([] {
              Eigen::VectorXd v(100);
              v.setZero();
              g_escape = v.data();
            }),
            1);
  EXPECT_EQ(allocations_during([] {
              std::string s(200, 'x');
              g_escape = &s[0];
            }),
            1);
  EXPECT_EQ(allocations_during([] {
              void* p = std::malloc(64);
              g_escape = p;
              p = std::realloc(p, 4096);
              g_escape = p;
              std::free(p);
              p = std::calloc(8, 8);
              g_escape = p;
              std::free(p);
              p = std::aligned_alloc(64, 128);
              g_escape = p;
              std::free(p);
            }),
            4);
  // and the core library's own allocations (its workspaces, sized at construction) are seen too.
  const SascProblem<CartPole> p = paper_problem();
  EXPECT_GT(allocations_during([&] { SascSolver<CartPole> solver(p, SascSettings{}); }), 10);
}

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
  // difference (the set-up's buffers are sized by the horizon, not by the episode count).
  const SascProblem<CartPole> p = paper_problem();
  AffinePolicy<CartPole> pol{Eigen::VectorXd::Zero(p.N), Trajectory<RowX>(p.N, RowX::Zero()), Trajectory<State>(p.N, State::Zero())};
  for (EstimatorKind est : {EstimatorKind::kSa, EstimatorKind::kEkf}) {
    MonteCarloSettings few, many;
    few.estimator = many.estimator = est;
    few.episodes = 5;
    many.episodes = 60;
    const long n_few = allocations_during([&] { run_monte_carlo(p, pol, few); });
    const long n_many = allocations_during([&] { run_monte_carlo(p, pol, many); });
    EXPECT_EQ(n_few, n_many) << "estimator " << int(est);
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
  const long n_few = allocations_during([&] { run_monte_carlo(p, controller, few); });
  const long n_many = allocations_during([&] { run_monte_carlo(p, controller, many); });
  EXPECT_EQ(n_few, n_many);
}

}  // namespace
}  // namespace sasc

// --- the memory estimates (memory.hpp) against what the constructors allocate ------------------

namespace sasc {
namespace {

/// Bytes in use on the heap: glibc's arenas and its mmap'd blocks (the large buffers).
double heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return double(m.uordblks) + double(m.hblkhd);
}

/// A run-time-sized model whose (nx, nx) matrices per time step dominate, as a user's large model's do.
SascProblem<DynamicModel> large_problem(bool bounded) {
  const int nx = 40, nu = 2, ny = 3, N = 120;
  Eigen::MatrixXd A = 0.95 * Eigen::MatrixXd::Identity(nx, nx), B = Eigen::MatrixXd::Zero(nx, nu);
  for (int i = 0; i < nx; ++i) B(i, i % nu) = 0.1;
  const Eigen::MatrixXd C = Eigen::MatrixXd::Identity(ny, nx);
  SascProblem<DynamicModel> p{DynamicModel::linear(A, B, C, "large")};
  p.x0bar = Eigen::VectorXd::Constant(nx, 0.1);
  p.N = N;
  p.Q = Eigen::MatrixXd::Identity(nx, nx);
  p.R = 0.1 * Eigen::MatrixXd::Identity(nu, nu);
  p.S = Eigen::MatrixXd::Identity(nx, nx);
  p.noise.G = Eigen::MatrixXd::Identity(nx, nx);
  p.noise.Q_w = 1e-5 * Eigen::MatrixXd::Identity(nx, nx);
  p.noise.M0 = 0.2 * Eigen::MatrixXd::Identity(nx, nx);
  p.noise.R_eta = 1e-5 * Eigen::MatrixXd::Identity(ny, ny);
  if (bounded) {
    p.bounds.u_min = Eigen::VectorXd::Constant(nu, -1.0);
    p.bounds.u_max = Eigen::VectorXd::Constant(nu, 1.0);
  }
  return p;
}

/// What the estimate says against what constructing the object put on the heap, within 5%: an
/// estimate that misses a per-step buffer (or counts one that is not there) is off by more (one
/// (nx, nx) matrix per step is 40% of the SASC solver's, 50% of iLQR's, here).
template <class Make>
void expect_estimate(double estimate, Make&& make, const char* what) {
  const double before = heap_in_use();
  auto object = make();
  const double held = heap_in_use() - before;
  g_escape = &object;
  EXPECT_GT(held, 1e6) << what;  // the per-step matrices: a few MB
  EXPECT_NEAR(estimate / held, 1.0, 0.05) << what << ": estimate " << estimate << " B, held " << held << " B";
}

TEST(MemoryEstimate, SolversHoldWhatTheirEstimatesSay) {
  for (const bool bounded : {false, true}) {
    const SascProblem<DynamicModel> p = large_problem(bounded);
    const SascSettings sasc_settings;
    expect_estimate(SascSolver<DynamicModel>::memory_bytes(p, sasc_settings),
                    [&] { return std::make_unique<SascSolver<DynamicModel>>(p, sasc_settings); },
                    bounded ? "SascSolver, bounded" : "SascSolver");
    const IlqrSettings ilqr_settings;
    expect_estimate(IlqrSolver<DynamicModel>::memory_bytes(p, ilqr_settings),
                    [&] { return std::make_unique<IlqrSolver<DynamicModel>>(p, ilqr_settings); },
                    bounded ? "IlqrSolver, bounded" : "IlqrSolver");
    for (const MpcSolver solver : {MpcSolver::kSasc, MpcSolver::kDdp}) {
      MpcSettings mpc_settings;
      mpc_settings.horizon = 100;
      mpc_settings.solver = solver;
      mpc_settings.ddp.second_order = false;  // iLQR: a run-time model has no second derivatives
      const MpcController<DynamicModel> controller(p, mpc_settings);
      expect_estimate(controller.memory_bytes(), [&] { return std::make_unique<MpcController<DynamicModel>>(controller); },
                      "a copy of an MpcController");
    }
  }
}

}  // namespace
}  // namespace sasc
