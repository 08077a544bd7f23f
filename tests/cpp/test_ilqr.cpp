#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "sasc/ilqr.hpp"
#include "sasc/paper.hpp"

namespace sasc {
namespace {

using Problem = SascProblem<CartPole>;
using Solver = IlqrSolver<CartPole>;

/// Every array finite; the cost finite too, or +inf when there is no iterate (empty history).
bool all_finite(const Solver& s) {
  for (const auto& x : s.x())
    if (!x.allFinite()) return false;
  for (const auto& K : s.K())
    if (!K.allFinite()) return false;
  for (double c : s.cost_history())
    if (!std::isfinite(c)) return false;
  const bool cost_ok = s.cost_history().empty() ? s.cost() == std::numeric_limits<double>::infinity()
                                                : std::isfinite(s.cost()) && s.cost() == s.cost_history().back();
  return s.u().allFinite() && cost_ok;
}

/// The iteration a message says the run stopped in (1-based; 0 before the first), -1 for none.
int stopped_in(const std::string& message) {
  if (message.find("before the first iteration") != std::string::npos) return 0;
  for (const char* prefix : {"diverged at iteration ", "converged in ", "max_iter = ", "interrupted before iteration "}) {
    const std::size_t at = message.find(prefix);
    if (at != std::string::npos) return std::stoi(message.substr(at + std::string(prefix).size()));
  }
  return -1;
}

/// The counting rule: the message names iteration iterations() (interrupted: the next one), and
/// cost_history holds the initial J and one per completed iteration (a diverged one completes none).
void expect_counted(const Solver& s) {
  const bool diverged = s.status() == SascStatus::kDiverged;
  EXPECT_EQ(stopped_in(s.message()), s.iterations() + (s.status() == SascStatus::kInterrupted)) << s.message();
  EXPECT_EQ(static_cast<int>(s.cost_history().size()), s.iterations() + 1 - diverged) << s.message();
  EXPECT_TRUE(all_finite(s)) << s.message();
}

TEST(Ilqr, SecondOrderDdpLandsOnTheSameOptimumQuadratically) {
  Problem p = paper_problem();
  Solver gn(p);
  IlqrSettings s;
  s.second_order = true;
  Solver ddp(p, s);
  ASSERT_EQ(gn.solve(), SascStatus::kConverged) << gn.message();
  ASSERT_EQ(ddp.solve(), SascStatus::kConverged) << ddp.message();
  EXPECT_NEAR(ddp.cost(), gn.cost(), 1e-12 * gn.cost());
  EXPECT_LT((ddp.u() - gn.u()).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(ddp.iterations(), gn.iterations());
  // Quadratic convergence: the cost error at least squares (relative to J) between iterations,
  // until it reaches rounding. Gauss-Newton's ratio here is a constant 0.13.
  const std::vector<double>& h = ddp.cost_history();
  const double J = ddp.cost();
  for (std::size_t i = 1; i + 1 < h.size(); ++i) {
    const double e0 = (h[i - 1] - J) / J, e1 = (h[i] - J) / J;
    if (e1 < 1e-13) break;
    EXPECT_LT(e1, 10.0 * e0 * e0 + 1e-13) << "iteration " << i;
  }
  Problem rk4 = p;
  CartPoleParams rk4_params;
  rk4_params.integrator = Integrator::kRk4;
  rk4.model = CartPole(rk4_params);
  try {
    Solver bad(rk4, s);
    ADD_FAILURE() << "second_order with RK4 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("second_order"), std::string::npos) << e.what();
  }
}

TEST(Ilqr, SameInputsBitIdentical) {
  const Problem p = paper_problem();
  Solver a(p), b(p);
  ASSERT_EQ(a.solve(), SascStatus::kConverged) << a.message();
  ASSERT_EQ(b.solve(), SascStatus::kConverged);
  EXPECT_EQ(a.cost(), b.cost());
  EXPECT_EQ(a.u(), b.u());
  EXPECT_EQ(a.iterations(), b.iterations());
  EXPECT_EQ(a.cost_history(), b.cost_history());
  for (int k = 0; k < p.N; ++k) {
    EXPECT_EQ(a.x()[k], b.x()[k]);
    EXPECT_EQ(a.K()[k], b.K()[k]);
  }
  // Solving again with the same object repeats it bit for bit.
  const Eigen::VectorXd first = a.u();
  a.solve();
  EXPECT_EQ(a.u(), first);
}

TEST(Ilqr, NonFiniteInitialRolloutIsDivergedWithoutNaN) {
  const Problem p = paper_problem();
  Solver solver(p);
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(p.N, 1e300);
  EXPECT_EQ(solver.solve(&u), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("diverged before the first iteration: the initial rollout (from u_init) overflows"),
            std::string::npos)
      << solver.message();
  EXPECT_NE(solver.message().find("at k = "), std::string::npos) << solver.message();
  EXPECT_TRUE(all_finite(solver));
  EXPECT_TRUE(solver.cost_history().empty());
  EXPECT_EQ(solver.iterations(), 0);
  EXPECT_EQ(solver.cost(), std::numeric_limits<double>::infinity());  // no iterate; it used to say 0.0
  EXPECT_NE(solver.message().find("the cost is inf"), std::string::npos) << solver.message();
  expect_counted(solver);
  // The same solver then solves a good start normally: nothing of the failed run shows through.
  EXPECT_EQ(solver.solve(), SascStatus::kConverged);
  EXPECT_TRUE(all_finite(solver));
}

TEST(Ilqr, EveryStatusReturnsFiniteArrays) {
  Problem p = paper_problem();
  IlqrSettings s;
  s.max_iter = 2;
  s.tol = 1e-300;
  Solver capped(p, s);
  EXPECT_EQ(capped.solve(), SascStatus::kMaxIterations);
  EXPECT_NE(capped.message().find("max_iter = 2"), std::string::npos);
  EXPECT_TRUE(all_finite(capped));
  // A huge but finite start whose rollout still fits in double precision.
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(p.N, 1e6);
  Solver from_far(p);
  from_far.solve(&u);
  EXPECT_TRUE(all_finite(from_far)) << from_far.message();
}

TEST(Ilqr, InterruptStopsWithTheLastIterate) {
  const Problem p = paper_problem();
  IlqrSettings s;
  int calls = 0;
  s.interrupt = [&calls] { return ++calls == 3; };
  Solver solver(p, s);
  EXPECT_EQ(solver.solve(), SascStatus::kInterrupted);
  EXPECT_EQ(std::string(status_name(solver.status())), "interrupted");
  EXPECT_EQ(solver.iterations(), 2);
  EXPECT_NE(solver.message().find("interrupted before iteration 3"), std::string::npos) << solver.message();
  EXPECT_TRUE(all_finite(solver));
  expect_counted(solver);
}

TEST(Ilqr, IterationsCountTheIterationsStartedWhateverTheStatus) {
  const Problem p = paper_problem();
  const Eigen::VectorXd overflow = Eigen::VectorXd::Constant(p.N, 1e300);
  const Eigen::VectorXd far = Eigen::VectorXd::Constant(p.N, 30.0);
  for (bool second_order : {false, true}) {
    IlqrSettings s;
    s.second_order = second_order;
    Solver solver(p, s);
    SCOPED_TRACE(second_order ? "DDP" : "iLQR");
    ASSERT_EQ(solver.solve(), SascStatus::kConverged) << solver.message();
    expect_counted(solver);
    ASSERT_EQ(solver.solve(&overflow), SascStatus::kDiverged);
    expect_counted(solver);
    IlqrSettings capped = s;
    capped.max_iter = 3;
    Solver short_run(p, capped);
    ASSERT_EQ(short_run.solve(), SascStatus::kMaxIterations) << short_run.message();
    EXPECT_EQ(short_run.iterations(), 3);
    expect_counted(short_run);
  }
  // DDP from u = 30: no descent even at the largest regularisation, in iteration 67. The diverged
  // iteration's retries (backward failures and failed line searches) belong to that one
  // iteration, and its result is the last accepted iterate with that iterate's cost.
  IlqrSettings s;
  s.second_order = true;
  Solver ddp(p, s);
  ASSERT_EQ(ddp.solve(&far), SascStatus::kDiverged) << ddp.message();
  EXPECT_NE(ddp.message().find("diverged at iteration "), std::string::npos) << ddp.message();
  expect_counted(ddp);
  Trajectory<State> x(p.N + 1);
  x[0] = p.x0bar;
  const CartPole& model = p.model;
  double J = 0.0;
  for (int k = 0; k < p.N; ++k) {
    J += 0.5 * x[k].dot(p.Q * x[k]) + p.R(0, 0) * ddp.u()(k) * ddp.u()(k);
    x[k + 1] = model.step(x[k], ddp.u()(k));
  }
  J += 0.5 * x[p.N].dot(p.S * x[p.N]);
  EXPECT_NEAR(ddp.cost(), J, 1e-12 * J);
}

}  // namespace
}  // namespace sasc
