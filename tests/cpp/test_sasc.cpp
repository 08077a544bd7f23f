#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>
#include <stdexcept>

#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/sasc.hpp"

namespace sasc {
namespace {

/// The paper's problem with S(N) = the DARE solution, as the Python layer's default.
SascProblem paper_problem() {
  SascProblem p;
  const CartPole model(p.model);
  State next, B;
  MatXX A;
  model.step_jacobians(State::Zero(), 0.0, next, A, B);
  p.S = solve_dare(A, B, p.Q, 2.0 * p.R).P;
  return p;
}

SascSettings defaults() {
  SascSettings s;
  s.a2.a = 0.5;
  s.max_iter = 1000;
  return s;
}

TEST(Dare, SatisfiesTheRiccatiEquation) {
  const CartPole model{CartPoleParams{}};
  State next, B;
  MatXX A;
  model.step_jacobians(State::Zero(), 0.0, next, A, B);
  const MatXX Q = Eigen::Vector4d(10, 1, 100, 1).asDiagonal();
  const double r = 0.2;
  const LqrSolution sol = solve_dare(A, B, Q, r);
  ASSERT_TRUE(sol.converged);
  const MatXX& P = sol.P;
  const double s = r + B.dot(P * B);
  const MatXX residual = Q + A.transpose() * P * A - (A.transpose() * P * B) * (B.transpose() * P * A) / s - P;
  EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-9 * P.cwiseAbs().maxCoeff());
  // The closed loop is stable.
  const MatXX Acl = A - B * sol.K;
  EXPECT_LT(Acl.eigenvalues().cwiseAbs().maxCoeff(), 1.0);
}

class GradientTest : public ::testing::TestWithParam<Variant> {};

TEST_P(GradientTest, CostateSweepMatchesCentralDifferences) {
  SascProblem p = paper_problem();
  SascSettings s = defaults();
  s.variant = GetParam();
  if (s.variant == Variant::kOpenLoop) p.N = 30;  // open loop: keep the 1.3^N growth within double precision
  SascSolver solver(p, s);
  std::mt19937_64 gen(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd v(p.N), g, unused;
  for (int k = 0; k < p.N; ++k) v(k) = normal(gen);
  solver.cost_and_gradient(v, g);
  const double h = 1e-6;
  Eigen::VectorXd fd(p.N);
  for (int k = 0; k < p.N; ++k) {
    Eigen::VectorXd vp = v, vm = v;
    vp(k) += h;
    vm(k) -= h;
    fd(k) = (solver.cost_and_gradient(vp, unused) - solver.cost_and_gradient(vm, unused)) / (2 * h);
  }
  EXPECT_LT((fd - g).cwiseAbs().maxCoeff() / g.cwiseAbs().maxCoeff(), 1e-5);
}

INSTANTIATE_TEST_SUITE_P(Variants, GradientTest, ::testing::Values(Variant::kStabilized, Variant::kOpenLoop),
                         [](const auto& info) { return info.param == Variant::kStabilized ? "stabilized" : "open_loop"; });

TEST(Sasc, NoiseFreeOptimumMatchesIlqr) {
  const SascProblem p = paper_problem();
  SascSettings s = defaults();
  s.noise = NoiseMode::kNone;
  SascSolver sasc_solver(p, s);
  ASSERT_EQ(sasc_solver.solve(), SascStatus::kConverged) << sasc_solver.message();
  IlqrSolver ilqr(p);
  ASSERT_EQ(ilqr.solve(), SascStatus::kConverged) << ilqr.message();
  EXPECT_NEAR(sasc_solver.pass().cost, ilqr.cost(), 1e-6 * ilqr.cost());
  EXPECT_LT((sasc_solver.pass().u - ilqr.u()).cwiseAbs().maxCoeff(), 1e-5);
  // Noise-free, the estimate is the trajectory itself.
  for (int k = 0; k <= p.N; ++k) EXPECT_LT((sasc_solver.pass().x_hat[k] - ilqr.x()[k]).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Sasc, SameSeedBitIdenticalDifferentSeedDifferent) {
  const SascProblem p = paper_problem();
  SascSettings s = defaults();
  s.seed = 17;
  SascSolver a(p, s), b(p, s);
  s.seed = 18;
  SascSolver c(p, s);
  ASSERT_EQ(a.solve(), SascStatus::kConverged);
  b.solve();
  c.solve();
  EXPECT_EQ(a.pass().cost, b.pass().cost);
  EXPECT_EQ(a.pass().u, b.pass().u);
  EXPECT_EQ(a.iterations(), b.iterations());
  EXPECT_NE(a.pass().cost, c.pass().cost);
  // Solving twice with the same object gives the same answer too.
  const double first = a.pass().cost;
  a.solve();
  EXPECT_EQ(a.pass().cost, first);
}

TEST(Sasc, OpenLoopDivergenceIsReportedNotReturnedAsNaN) {
  const SascProblem p = paper_problem();
  SascSettings s = defaults();
  s.variant = Variant::kOpenLoop;
  s.a2.a = 1.0;
  SascSolver solver(p, s);
  EXPECT_EQ(solver.solve(), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("diverged at iteration"), std::string::npos) << solver.message();
  EXPECT_TRUE(std::isfinite(solver.pass().cost));
  for (const auto& x : solver.pass().x_hat) EXPECT_TRUE(x.allFinite());
  EXPECT_TRUE(solver.pass().u.allFinite());
}

TEST(Sasc, RejectsBadSettings) {
  const SascProblem p = paper_problem();
  SascSettings s = defaults();
  s.eps = 0.0;
  EXPECT_THROW(SascSolver(p, s), std::invalid_argument);
  s = defaults();
  s.max_iter = 0;
  EXPECT_THROW(SascSolver(p, s), std::invalid_argument);
  s = defaults();
  s.a1.a = -1.0;
  EXPECT_THROW(SascSolver(p, s), std::invalid_argument);
  SascProblem q = p;
  q.N = 0;
  EXPECT_THROW(SascSolver(q, defaults()), std::invalid_argument);
  q = p;
  q.R = 0.0;
  EXPECT_THROW(SascSolver(q, defaults()), std::invalid_argument);
  q = p;
  q.noise.R_eta(0, 0) = 0.0;
  EXPECT_THROW(SascSolver(q, defaults()), std::invalid_argument);
}

TEST(Estimator, NewtonStepLandsOnTheMinimiserAndGradientVanishesThere) {
  MatXX M0 = 0.2 * MatXX::Identity();
  MatYY R = 1e-5 * MatYY::Identity();
  Estimator est(M0, R, 1, StepRule::kNewton);
  const State xbar(0.1, -0.2, 0.3, 0.4), start(5, 5, 5, 5);
  const Output y(0.12, 0.27);
  const State xhat = est.step(0, 0, start, xbar, y, 1.0);
  EXPECT_LT(est.gradient(xhat, xbar, y).cwiseAbs().maxCoeff(), 1e-6);
  // Closed form: measured components are the precision-weighted mean, unmeasured ones the prior.
  const double w = (1 / 0.2) / (1 / 0.2 + 1 / 1e-5);
  EXPECT_NEAR(xhat(0), w * xbar(0) + (1 - w) * y(0), 1e-14);
  EXPECT_NEAR(xhat(2), w * xbar(2) + (1 - w) * y(1), 1e-14);
  EXPECT_NEAR(xhat(1), xbar(1), 1e-14);
  EXPECT_NEAR(xhat(3), xbar(3), 1e-14);
  // The gradient (30) matches differences of the loss (29).
  const State x(0.3, 0.1, -0.2, 0.5);
  const State g = est.gradient(x, xbar, y);
  for (int j = 0; j < kNx; ++j) {
    State e = State::Zero();
    e(j) = 1e-4;  // J_sse is quadratic: central differences are exact up to rounding
    const double fd = (est.loss(x + e, xbar, y) - est.loss(x - e, xbar, y)) / 2e-4;
    EXPECT_NEAR(fd, g(j), 1e-6 * std::max(1.0, std::abs(g(j))));
  }
}

}  // namespace
}  // namespace sasc
