#include <gtest/gtest.h>

#include <string>

#include "sasc/ilqr.hpp"

namespace sasc {
namespace {

bool all_finite(const IlqrSolver& s) {
  for (const auto& x : s.x())
    if (!x.allFinite()) return false;
  for (const auto& K : s.K())
    if (!K.allFinite()) return false;
  for (double c : s.cost_history())
    if (!std::isfinite(c)) return false;
  return s.u().allFinite() && std::isfinite(s.cost());
}

TEST(Ilqr, SecondOrderDdpLandsOnTheSameOptimumQuadratically) {
  SascProblem p;
  IlqrSolver gn(p);
  IlqrSettings s;
  s.second_order = true;
  IlqrSolver ddp(p, s);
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
  SascProblem rk4 = p;
  rk4.model.integrator = Integrator::kRk4;
  try {
    IlqrSolver bad(rk4, s);
    ADD_FAILURE() << "second_order with RK4 was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("second_order"), std::string::npos) << e.what();
  }
}

TEST(Ilqr, SameInputsBitIdentical) {
  const SascProblem p;
  IlqrSolver a(p), b(p);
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
  const SascProblem p;
  IlqrSolver solver(p);
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(p.N, 1e300);
  EXPECT_EQ(solver.solve(&u), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("diverged before the first iteration: the initial rollout (from u_init) overflows"),
            std::string::npos)
      << solver.message();
  EXPECT_NE(solver.message().find("at k = "), std::string::npos) << solver.message();
  EXPECT_TRUE(all_finite(solver));
  EXPECT_TRUE(solver.cost_history().empty());
  EXPECT_EQ(solver.iterations(), 0);
  // The same solver then solves a good start normally: nothing of the failed run shows through.
  EXPECT_EQ(solver.solve(), SascStatus::kConverged);
  EXPECT_TRUE(all_finite(solver));
}

TEST(Ilqr, EveryStatusReturnsFiniteArrays) {
  SascProblem p;
  IlqrSettings s;
  s.max_iter = 2;
  s.tol = 1e-300;
  IlqrSolver capped(p, s);
  EXPECT_EQ(capped.solve(), SascStatus::kMaxIterations);
  EXPECT_NE(capped.message().find("max_iter = 2"), std::string::npos);
  EXPECT_TRUE(all_finite(capped));
  // A huge but finite start whose rollout still fits in double precision.
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(p.N, 1e6);
  IlqrSolver from_far(p);
  from_far.solve(&u);
  EXPECT_TRUE(all_finite(from_far)) << from_far.message();
}

TEST(Ilqr, InterruptStopsWithTheLastIterate) {
  const SascProblem p;
  IlqrSettings s;
  int calls = 0;
  s.interrupt = [&calls] { return ++calls == 3; };
  IlqrSolver solver(p, s);
  EXPECT_EQ(solver.solve(), SascStatus::kInterrupted);
  EXPECT_EQ(std::string(status_name(solver.status())), "interrupted");
  EXPECT_EQ(solver.iterations(), 2);
  EXPECT_NE(solver.message().find("interrupted after 2 iterations"), std::string::npos) << solver.message();
  EXPECT_TRUE(all_finite(solver));
}

}  // namespace
}  // namespace sasc
