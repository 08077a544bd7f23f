// Receding-horizon control (mpc.hpp) and the Monte Carlo runner with it in the loop: the first
// control against a second solver's full solve, warm against cold starts, the saturating plant and
// the state-bound report against rollouts written here, the closed-loop cost against the open-loop
// optimum, thread-count independence, the fallback law against a DARE solved here, bad settings.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/mpc.hpp"
#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using Problem = SascProblem<CartPole>;
using Mpc = MpcController<CartPole>;
using Control = CartPole::Control;

constexpr MpcSolver kBoth[] = {MpcSolver::kSasc, MpcSolver::kDdp};

std::string name_of(MpcSolver s) { return kMpcSolverNames[static_cast<int>(s)]; }

/// MPC settings with the inner tolerances far below the comparisons' (1e-6): both solvers then
/// stop within about 1e-10 of their fixed point, and differences of 1e-6 are the controller's.
MpcSettings tight(MpcSolver solver, int horizon) {
  MpcSettings s;
  s.solver = solver;
  s.horizon = horizon;
  s.sasc.eps = 1e-11;
  s.sasc.max_iter = 2000;
  s.ddp.tol = 1e-11;
  s.ddp.max_iter = 200;
  return s;
}

/// The DARE gain at the upright, from the model's Jacobians there (independent of MpcController).
RowX upright_gain(const Problem& p) {
  State next, B;
  MatXX A;
  p.model.step_jacobians(State::Zero(), 0.0, next, A, B);
  return solve_dare<CartPole>(A, B, p.Q, 2 * p.R).K;
}

AffinePolicy<CartPole> lqr_policy(const Problem& p) {
  return {Eigen::VectorXd::Zero(p.N), Trajectory<RowX>(p.N, upright_gain(p)), Trajectory<State>(p.N, State::Zero())};
}

TEST(Mpc, FirstControlWithTheFullHorizonIsTheFullSolvesFirstControl) {
  // H = N from x0bar, no noise: the controller's first control is u(0) of the whole problem (with
  // S = P), solved here by the other solver (SASC-inside against iLQR, DDP-inside against SASC).
  Problem p = paper_problem();
  Problem full = p;
  full.S_from_dare = true;
  IlqrSettings is;
  is.tol = 1e-12;
  is.max_iter = 500;
  IlqrSolver<CartPole> ilqr(full, is);
  ASSERT_EQ(ilqr.solve(), SascStatus::kConverged) << ilqr.message();
  SascSettings ss;
  ss.noise = NoiseMode::kNone;
  ss.eps = 1e-12;
  ss.max_iter = 5000;
  SascSolver<CartPole> sasc(full, ss);
  ASSERT_EQ(sasc.solve(), SascStatus::kConverged) << sasc.message();
  ASSERT_NEAR(ilqr.u()(0), sasc.pass().u(0), 1e-7);  // the two references agree
  for (MpcSolver solver : kBoth) {
    Mpc mpc(p, tight(solver, p.N));
    const double u0 = mpc(0, p.x0bar)(0);
    const double reference = solver == MpcSolver::kSasc ? ilqr.u()(0) : sasc.pass().u(0);
    EXPECT_NEAR(u0, reference, 1e-6 * std::max(1.0, std::abs(reference))) << name_of(solver);
    EXPECT_EQ(mpc.counters().solves, 1);
    EXPECT_EQ(mpc.counters().fallbacks, 0);
    EXPECT_GT(std::abs(u0), 1e-3) << "the first control must not be trivially zero";
  }
}

TEST(Mpc, WarmAndColdStartsGiveTheSameControls) {
  // A noise-free closed loop (xhat = x) under the warm-started controller; a cold-started one is
  // asked at the same states. Both solve to 1e-11: the controls agree to 1e-6.
  const Problem p = paper_problem();
  for (MpcSolver solver : kBoth) {
    MpcSettings warm_settings = tight(solver, 30), cold_settings = warm_settings;
    cold_settings.warm_start = false;
    Mpc warm(p, warm_settings), cold(p, cold_settings);
    State x = p.x0bar;
    for (int k = 0; k < 40; ++k) {
      const Control uw = warm(k, x), uc = cold(k, x);
      ASSERT_NEAR(uw(0), uc(0), 1e-6 * std::max(1.0, std::abs(uc(0)))) << name_of(solver) << " k = " << k;
      x = p.model.step(x, uw);
    }
    EXPECT_EQ(warm.counters().fallbacks, 0);
    EXPECT_EQ(cold.counters().fallbacks, 0);
    // The closed loop went somewhere: the controls were not all at the equilibrium.
    EXPECT_LT(std::abs(x(2)), 0.5) << name_of(solver);
  }
}

TEST(Mpc, ResetForgetsTheWarmStart) {
  // After reset() the next call is a cold solve: the same control and iterations as a new controller.
  const Problem p = paper_problem();
  for (MpcSolver solver : kBoth) {
    MpcSettings s;
    s.solver = solver;
    Mpc used(p, s);
    State x = p.x0bar;
    for (int k = 0; k < 5; ++k) x = p.model.step(x, used(k, x));
    used.reset();
    Mpc fresh(p, s);
    const long before = used.counters().iterations;
    EXPECT_EQ(used(0, p.x0bar)(0), fresh(0, p.x0bar)(0)) << name_of(solver);
    EXPECT_EQ(used.counters().iterations - before, fresh.counters().iterations) << name_of(solver);
  }
}

TEST(Mpc, TheSaturatingPlantKeepsEveryControlWithinTheForceLimit) {
  Problem p = paper_problem();
  const double limit = 2.0;
  MonteCarloSettings mc;
  mc.episodes = 1;  // one episode: sum_u(k) is its u(k)
  mc.noise = false;
  // Without the limit the controls exceed it (else the test below proves nothing).
  const MonteCarloResult<CartPole> free = run_monte_carlo(p, lqr_policy(p), mc);
  ASSERT_GT(free.sum_u.cwiseAbs().maxCoeff(), 2 * limit);
  p.bounds.u_min(0) = -limit;
  p.bounds.u_max(0) = limit;
  for (int which = 0; which < 3; ++which) {
    MonteCarloResult<CartPole> r;
    if (which == 0) {
      r = run_monte_carlo(p, lqr_policy(p), mc);  // LQR clipped
    } else {
      MpcSettings s;
      s.solver = which == 1 ? MpcSolver::kSasc : MpcSolver::kDdp;
      r = run_monte_carlo(p, Mpc(p, s), mc);
      EXPECT_EQ(r.policy.solves, p.N);
      EXPECT_GT(r.policy.iterations, 0);
    }
    ASSERT_EQ(r.finite_count, 1) << which;
    EXPECT_LE(r.sum_u.cwiseAbs().maxCoeff(), limit) << which;
    EXPECT_EQ(r.sum_u.cwiseAbs().maxCoeff(), limit) << which << ": the limit is reached (a clamped control)";
    EXPECT_EQ(r.state_violation.size(), 0) << "no state bounds, no per-episode violations kept";
  }
  // LQR clipped, written out here: the same closed loop with the clamp, step by step.
  const RowX K = upright_gain(p);
  State x = p.x0bar;
  double J = 0.0;
  for (int k = 0; k < p.N; ++k) {
    const double u = std::clamp(-K.dot(x), -limit, limit);
    J += 0.5 * x.dot(p.Q * x) + p.R(0, 0) * u * u;
    x = p.model.step(x, Control(u));
  }
  J += 0.5 * x.dot(p.S * x);
  EXPECT_NEAR(run_monte_carlo(p, lqr_policy(p), mc).cost(0), J, 1e-9 * J);
}

TEST(Mpc, StateViolationIsTheLargestExcursionOfTheTrueState) {
  // The cart starts at -1 and is driven to 0: a bound x_max(position) = -0.5 is crossed. The
  // violation is checked against the noise-free LQR rollout written here.
  Problem p = paper_problem();
  p.bounds.x_max(2) = -0.5;
  p.bounds.x_min(0) = -0.2;  // a second bound, on the angle, for the max over entries
  MonteCarloSettings mc;
  mc.episodes = 3;
  mc.noise = false;
  const MonteCarloResult<CartPole> r = run_monte_carlo(p, lqr_policy(p), mc);
  const RowX K = upright_gain(p);
  State x = p.x0bar;
  double worst = 0.0;
  for (int k = 0; k <= p.N; ++k) {
    worst = std::max({worst, x(2) - (-0.5), -0.2 - x(0)});
    if (k < p.N) x = p.model.step(x, Control(-K.dot(x)));
  }
  ASSERT_GT(worst, 0.1);
  ASSERT_EQ(r.state_violation.size(), 3);
  EXPECT_NEAR(r.state_violation(0), worst, 1e-9);
  EXPECT_EQ(r.state_violation(1), r.state_violation(0));
  // With noise and MPC in the loop: reported per episode, finite and >= 0.
  mc.noise = true;
  mc.episodes = 4;
  MpcSettings s;
  s.solver = MpcSolver::kDdp;
  const MonteCarloResult<CartPole> noisy = run_monte_carlo(p, Mpc(p, s), mc);
  ASSERT_EQ(noisy.state_violation.size(), 4);
  for (int i = 0; i < 4; ++i) {
    if (!noisy.finite[i]) continue;
    EXPECT_TRUE(std::isfinite(noisy.state_violation(i)));
    EXPECT_GE(noisy.state_violation(i), 0.0);
  }
}

TEST(Mpc, NoiseFreeClosedLoopCostIsNearTheOpenLoopOptimum) {
  // The open-loop optimum J* of the episode's problem (N = 100, S = Q) by iLQR is a lower bound on
  // any control sequence's cost, the MPC closed loop's included (noise-free, xhat = x). With the
  // Riccati cost-to-go as terminal weight, H = 30 steps (0.3 s, past the pendulum's time constant)
  // and the end cost S = Q against P only near equilibrium, the loss must be small: within 5%.
  const Problem p = paper_problem();
  IlqrSettings is;
  is.tol = 1e-12;
  is.max_iter = 500;
  IlqrSolver<CartPole> opt(p, is);
  ASSERT_EQ(opt.solve(), SascStatus::kConverged);
  const double J_opt = opt.cost();
  MonteCarloSettings mc;
  mc.episodes = 1;
  mc.noise = false;
  for (MpcSolver solver : kBoth) {
    MpcSettings s;
    s.solver = solver;
    const MonteCarloResult<CartPole> r = run_monte_carlo(p, Mpc(p, s), mc);
    ASSERT_EQ(r.finite_count, 1);
    EXPECT_EQ(r.policy.fallbacks, 0);
    EXPECT_TRUE(std::isfinite(r.cost(0)));
    EXPECT_GE(r.cost(0), J_opt * (1 - 1e-9)) << name_of(solver);
    EXPECT_LE(r.cost(0), J_opt * 1.05) << name_of(solver);
  }
}

TEST(Mpc, MonteCarloDoesNotDependOnTheThreadCount) {
  Problem p = paper_problem();
  // 130 episodes (three chunks of 64, so both threads take some and the sums are added across
  // threads) of 10 re-solves at horizon 10, twice per solver: the sanitized suite runs this test at
  // -O1 about 70 times slower than Release, and at N = H = 20 it was 60 of the suite's 71 s.
  p.N = 10;
  p.bounds.u_min(0) = -8.0;
  p.bounds.u_max(0) = 8.0;
  p.bounds.x_max(2) = -0.5;
  for (MpcSolver solver : kBoth) {
    MpcSettings s;
    s.solver = solver;
    s.horizon = 10;
    MonteCarloSettings mc;
    mc.episodes = 130;
    mc.seed = 5;
    mc.random_x0 = true;
    mc.threads = 1;
    const MonteCarloResult<CartPole> one = run_monte_carlo(p, Mpc(p, s), mc);
    mc.threads = 2;
    const MonteCarloResult<CartPole> two = run_monte_carlo(p, Mpc(p, s), mc);
    EXPECT_EQ(one.cost, two.cost) << name_of(solver);
    EXPECT_EQ(one.est_rmse, two.est_rmse);
    EXPECT_EQ(one.state_violation, two.state_violation);
    EXPECT_EQ(one.fell, two.fell);
    EXPECT_EQ(one.finite_count, two.finite_count);
    for (int k = 0; k <= p.N; ++k) EXPECT_EQ(one.sum_x[k], two.sum_x[k]);
    EXPECT_EQ(one.sum_u, two.sum_u);
    EXPECT_EQ(one.policy.solves, two.policy.solves);
    EXPECT_EQ(one.policy.solves, 130L * p.N);
    EXPECT_EQ(one.policy.iterations, two.policy.iterations);
    EXPECT_EQ(one.policy.fallbacks, two.policy.fallbacks);
  }
}

TEST(Mpc, ADivergedInnerSolveFallsBackToTheClampedLqrLaw) {
  // explode = 1e-3: the first pass's states are beyond it, so every inner solve "diverges" and the
  // control is the LQR law -K x0 (K from a DARE solved here), clamped; the state is projected first.
  Problem p = paper_problem();
  p.bounds.u_max(0) = 3.0;
  p.bounds.x_min(2) = -1.2;
  MpcSettings s;
  s.sasc.explode = 1e-3;
  Mpc mpc(p, s);
  const RowX K = upright_gain(p);
  const State inside(0.02, 0.1, -0.3, 0.2), outside(0.02, 0.1, -2.0, 0.2);
  const State projected(0.02, 0.1, -1.2, 0.2);
  EXPECT_NEAR(mpc(0, inside)(0), std::min(3.0, -K.dot(inside)), 1e-9);
  EXPECT_TRUE(mpc.last_fallback());
  EXPECT_EQ(mpc.last_status(), SascStatus::kDiverged);
  EXPECT_NEAR(mpc(1, outside)(0), std::min(3.0, -K.dot(projected)), 1e-9);
  EXPECT_EQ(mpc.counters().fallbacks, 2);
  EXPECT_EQ(mpc.counters().solves, 2);
  // A non-finite estimate: no solve, a non-finite control (no NaN passed off as a control), counted.
  const State nan_state = State::Constant(std::numeric_limits<double>::quiet_NaN());
  EXPECT_FALSE(std::isfinite(mpc(2, nan_state)(0)));
  EXPECT_EQ(mpc.counters().fallbacks, 3);
  EXPECT_EQ(mpc.counters().solves, 2);
}

TEST(Mpc, BadSettingsAreRefusedNamingTheField) {
  const Problem p = paper_problem();
  const auto refused = [&](const MpcSettings& s) { return test::message_of([&] { Mpc mpc(p, s); }); };
  MpcSettings s;
  s.horizon = 0;
  EXPECT_NE(refused(s).find("horizon must be >= 1"), std::string::npos) << refused(s);
  s.horizon = static_cast<int>(kMaxHorizon) + 1;
  EXPECT_NE(refused(s).find("horizon must be <="), std::string::npos) << refused(s);
  s = MpcSettings{};
  s.solver = static_cast<MpcSolver>(7);
  EXPECT_NE(refused(s).find("solver must be one of 'sasc', 'ddp'"), std::string::npos) << refused(s);
  s = MpcSettings{};
  s.sasc.eps = -1.0;
  EXPECT_NE(refused(s).find("sasc.eps"), std::string::npos) << refused(s);
  s = MpcSettings{};
  s.solver = MpcSolver::kDdp;
  s.ddp.max_iter = 0;
  EXPECT_NE(refused(s).find("ddp.max_iter"), std::string::npos) << refused(s);
  EXPECT_EQ(parse_mpc_solver("ddp"), MpcSolver::kDdp);
  EXPECT_NE(test::message_of([] { parse_mpc_solver("osqp"); }).find("solver must be one of"), std::string::npos);
  // A controller for another model's sizes is refused by the runner.
  EXPECT_NE(test::message_of([&] { Mpc(p, MpcSettings{}).validate(p.N, 3, 1); }).find("nx = 4"), std::string::npos);
}

}  // namespace
}  // namespace sasc
