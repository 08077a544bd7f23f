#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "sasc/ekf.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using Problem = SascProblem<CartPole>;
using Solver = SascSolver<CartPole>;
using Pass = SascPass<CartPole>;
using EstimatorRun = EstimateRun<CartPole>;

/// The paper's problem (paper.hpp) with S(N) = the DARE solution, as the Python layer's default.
Problem paper_problem_dare_S() {
  Problem p = paper_problem();
  State next, B;
  MatXX A;
  p.model.step_jacobians(State::Zero(), 0.0, next, A, B);
  p.S = solve_dare<CartPole>(A, B, p.Q, 2.0 * p.R).P;
  return p;
}

/// The package's defaults (those of sasc.Settings).
SascSettings defaults() { return SascSettings{}; }

TEST(Dare, SatisfiesTheRiccatiEquation) {
  const CartPole model{CartPoleParams{}};
  State next, B;
  MatXX A;
  model.step_jacobians(State::Zero(), 0.0, next, A, B);
  const MatXX Q = Eigen::Vector4d(10, 1, 100, 1).asDiagonal();
  const CartPole::MatUU r = CartPole::MatUU::Constant(0.2);
  const LqrSolution<CartPole> sol = solve_dare<CartPole>(A, B, Q, r);
  ASSERT_TRUE(sol.converged);
  const MatXX& P = sol.P;
  const double s = r(0, 0) + B.dot(P * B);
  const MatXX residual = Q + A.transpose() * P * A - (A.transpose() * P * B) * (B.transpose() * P * A) / s - P;
  EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-9 * P.cwiseAbs().maxCoeff());
  // The closed loop is stable.
  const MatXX Acl = A - B * sol.K;
  EXPECT_LT(test::eigenvalues(Acl).cwiseAbs().maxCoeff(), 1.0);
}

class GradientTest : public ::testing::TestWithParam<Variant> {};

TEST_P(GradientTest, CostateSweepMatchesCentralDifferences) {
  Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.variant = GetParam();
  if (s.variant == Variant::kOpenLoop) p.N = 30;  // open loop: keep the 1.3^N growth within double precision
  Solver solver(p, s);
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
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.noise = NoiseMode::kNone;
  Solver sasc_solver(p, s);
  ASSERT_EQ(sasc_solver.solve(), SascStatus::kConverged) << sasc_solver.message();
  IlqrSolver<CartPole> ilqr(p);
  ASSERT_EQ(ilqr.solve(), SascStatus::kConverged) << ilqr.message();
  EXPECT_NEAR(sasc_solver.pass().cost, ilqr.cost(), 1e-6 * ilqr.cost());
  EXPECT_LT((sasc_solver.pass().u - ilqr.u()).cwiseAbs().maxCoeff(), 1e-5);
  // Noise-free, the estimate is the trajectory itself.
  for (int k = 0; k <= p.N; ++k) EXPECT_LT((sasc_solver.pass().x_hat[k] - ilqr.x()[k]).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Sasc, AndersonReachesThePlainIterationsFixedPointInFewerPasses) {
  // Acceleration changes the path, not the fixed point: with and without noise, every depth lands
  // on the plain iteration's v and cost, and the default depth needs fewer passes.
  const Problem p = paper_problem_dare_S();
  for (NoiseMode mode : {NoiseMode::kNone, NoiseMode::kCommon}) {
    SascSettings s = defaults();
    s.noise = mode;
    s.eps = 1e-10;
    s.anderson_depth = 0;
    Solver plain(p, s);
    ASSERT_EQ(plain.solve(), SascStatus::kConverged) << plain.message();
    for (int depth : {1, 3, 5, 8}) {
      s.anderson_depth = depth;
      Solver accelerated(p, s);
      ASSERT_EQ(accelerated.solve(), SascStatus::kConverged) << depth << ": " << accelerated.message();
      EXPECT_LT((accelerated.v() - plain.v()).cwiseAbs().maxCoeff(), 1e-8) << depth;
      EXPECT_NEAR(accelerated.pass().cost, plain.pass().cost, 1e-9 * plain.pass().cost) << depth;
      EXPECT_LT(accelerated.iterations(), plain.iterations()) << depth;
      // The history says how many iterates were mixed: none at first, then at most `depth`.
      const auto& h = accelerated.history();
      EXPECT_EQ(h.front().mixing, 0);
      int most = 0;
      for (const auto& r : h) {
        EXPECT_GE(r.mixing, 0);
        EXPECT_LE(r.mixing, depth);
        most = std::max(most, r.mixing);
      }
      EXPECT_EQ(most, depth) << "the history never filled";
    }
    for (const auto& r : plain.history()) EXPECT_EQ(r.mixing, 0);
  }
}

TEST(Sasc, TerminalWeightFromTheDareEqualsPassingP) {
  // S_from_dare (Python's S = None) solves the DARE in the solver; the result is the one with
  // S = P passed in, bit for bit, for SASC and iLQR.
  const Problem with_p = paper_problem_dare_S();
  Problem from_dare = with_p;
  from_dare.S = MatXX::Zero();  // ignored
  from_dare.S_from_dare = true;
  Solver a(with_p, defaults()), b(from_dare, defaults());
  a.solve();
  b.solve();
  EXPECT_EQ(a.pass().cost, b.pass().cost);
  EXPECT_EQ(a.v(), b.v());
  IlqrSolver<CartPole> c(with_p), d(from_dare);
  c.solve();
  d.solve();
  EXPECT_EQ(c.cost(), d.cost());
  EXPECT_EQ(c.u(), d.u());
}

TEST(Sasc, AndersonDepthOutOfRangeIsRejectedByName) {
  const Problem p = paper_problem_dare_S();
  for (int depth : {-1, 9}) {
    SascSettings s = defaults();
    s.anderson_depth = depth;
    try {
      Solver solver(p, s);
      ADD_FAILURE() << "anderson_depth = " << depth << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("anderson_depth"), std::string::npos) << e.what();
    }
  }
}

TEST(Sasc, SameSeedBitIdenticalDifferentSeedDifferent) {
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.seed = 17;
  Solver a(p, s), b(p, s);
  s.seed = 18;
  Solver c(p, s);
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
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.variant = Variant::kOpenLoop;
  s.a2.a = 1.0;
  Solver solver(p, s);
  EXPECT_EQ(solver.solve(), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("diverged at iteration"), std::string::npos) << solver.message();
  EXPECT_TRUE(std::isfinite(solver.pass().cost));
  for (const auto& x : solver.pass().x_hat) EXPECT_TRUE(x.allFinite());
  EXPECT_TRUE(solver.pass().u.allFinite());
}

TEST(Sasc, RejectsBadSettings) {
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.eps = 0.0;
  EXPECT_THROW(Solver(p, s), std::invalid_argument);
  s = defaults();
  s.max_iter = 0;
  EXPECT_THROW(Solver(p, s), std::invalid_argument);
  s = defaults();
  s.a1.a = -1.0;
  EXPECT_THROW(Solver(p, s), std::invalid_argument);
  Problem q = p;
  q.N = 0;
  EXPECT_THROW(Solver(q, defaults()), std::invalid_argument);
  q = p;
  q.R(0, 0) = 0.0;
  EXPECT_THROW(Solver(q, defaults()), std::invalid_argument);
  q = p;
  q.noise.R_eta(0, 0) = 0.0;
  EXPECT_THROW(Solver(q, defaults()), std::invalid_argument);
}

/// Every array of the pass finite; the cost finite too, or +inf for the initial iterate (no pass run).
bool pass_finite(const Pass& pass) {
  for (const auto* traj : {&pass.x_true, &pass.x_hat, &pass.x_bar, &pass.p})
    for (const auto& x : *traj)
      if (!x.allFinite()) return false;
  for (const auto* traj : {&pass.y, &pass.y_hat})
    for (const auto& y : *traj)
      if (!y.allFinite()) return false;
  return pass.v.allFinite() && pass.u.allFinite() && pass.grad.allFinite() &&
         (std::isfinite(pass.cost) || pass.cost == std::numeric_limits<double>::infinity());
}

/// The iteration a message says the run stopped in (1-based), or -1 when it names none.
int stopped_in(const std::string& message) {
  for (const char* prefix : {"diverged at iteration ", "converged in ", "max_iter = ", "ran ", "interrupted before iteration "}) {
    const std::size_t at = message.find(prefix);
    if (at != std::string::npos) return std::stoi(message.substr(at + std::string(prefix).size()));
  }
  return -1;
}

/// The counting rule: iterations() started, the message names iteration iterations() (interrupted:
/// the one it did not start), one history record per completed iteration (none for a diverged
/// one); the cost is the last record's, or +inf with all the statistics when there is none.
void expect_counted(const Solver& s) {
  const bool diverged = s.status() == SascStatus::kDiverged;
  const int named = stopped_in(s.message());
  EXPECT_EQ(named, s.iterations() + (s.status() == SascStatus::kInterrupted)) << s.message();
  EXPECT_EQ(static_cast<int>(s.history().size()), s.iterations() - diverged) << s.message();
  if (s.history().empty()) {
    const double inf = std::numeric_limits<double>::infinity();
    EXPECT_EQ(s.pass().cost, inf);
    EXPECT_EQ(s.mse_measured(), inf);
    EXPECT_EQ(s.mse_true(), inf);
    EXPECT_EQ(s.cost_mean(), inf);
    EXPECT_EQ(s.cost_std(), inf);
  } else {
    EXPECT_EQ(s.pass().cost, s.history().back().cost);
    EXPECT_EQ(s.mse_measured(), s.history().back().mse);
    for (double x : {s.pass().cost, s.mse_measured(), s.mse_true(), s.cost_mean(), s.cost_std()})
      EXPECT_TRUE(std::isfinite(x)) << s.message();
  }
}

TEST(Sasc, ReturnedControlParametersBelongToTheReturnedPass) {
  // v() used to be one control step ahead of pass(): on divergence it held the exploded step.
  for (Variant variant : {Variant::kStabilized, Variant::kOpenLoop}) {
    SascSettings s = defaults();
    s.variant = variant;
    s.max_iter = 7;
    Solver solver(paper_problem_dare_S(), s);
    ASSERT_EQ(solver.solve(), variant == Variant::kOpenLoop ? SascStatus::kDiverged : SascStatus::kMaxIterations);
    const Pass& pass = solver.pass();
    const RowX K = solver.K();
    for (int k = 0; k < solver.v().size(); ++k) EXPECT_EQ(pass.u(k), solver.v()(k) - K.dot(pass.x_hat[k])) << k;
  }
}

TEST(Sasc, ExplodingControlStepIsDivergenceNotAResult) {
  SascSettings s = defaults();
  s.step_rule = StepRule::kGradient;
  s.a2.a = 1e300;
  Solver solver(paper_problem_dare_S(), s);
  EXPECT_EQ(solver.solve(), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("diverged at iteration 1: after the control step (46) the control parameter v exploded"),
            std::string::npos)
      << solver.message();
  EXPECT_TRUE(pass_finite(solver.pass()));
  EXPECT_EQ(solver.v(), Eigen::VectorXd::Zero(solver.v().size()));
  for (const auto& r : solver.history()) EXPECT_TRUE(std::isfinite(r.dv));
}

TEST(Sasc, ExplodingMeasurementsAreDivergence) {
  Problem p = paper_problem_dare_S();
  p.noise.R_eta = 1e300 * MatYY::Identity();  // eta of order 1e150: y used to pass unchecked
  Solver solver(p, defaults());
  EXPECT_EQ(solver.solve(), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("the measured output y exploded at k = "), std::string::npos) << solver.message();
  EXPECT_TRUE(pass_finite(solver.pass()));
  expect_counted(solver);
}

TEST(Sasc, FirstIterationDivergenceReportsTheInitialIterate) {
  Problem p = paper_problem_dare_S();
  p.x0bar = State(1e11, 0, 0, 0);
  Solver solver(p, defaults());
  EXPECT_EQ(solver.solve(), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("diverged at iteration 1: "), std::string::npos) << solver.message();
  EXPECT_NE(solver.message().find("no finite iterate to report"), std::string::npos) << solver.message();
  for (const auto& x : solver.pass().x_hat) EXPECT_EQ(x, p.x0bar);
  EXPECT_EQ(solver.pass().u, Eigen::VectorXd::Zero(p.N));
  // No iterate, no cost: +inf, where it used to be 0.0 (below any real cost), and so the MSEs
  // (0.0 from never-formed outputs) and the cost statistics.
  EXPECT_EQ(solver.pass().cost, std::numeric_limits<double>::infinity());
  EXPECT_EQ(solver.mse_measured(), std::numeric_limits<double>::infinity());
  EXPECT_EQ(solver.mse_true(), std::numeric_limits<double>::infinity());
  EXPECT_EQ(solver.cost_mean(), std::numeric_limits<double>::infinity());
  EXPECT_EQ(solver.cost_std(), std::numeric_limits<double>::infinity());
  EXPECT_EQ(solver.iterations(), 1);
  EXPECT_TRUE(solver.history().empty());
  expect_counted(solver);
}

TEST(Sasc, DivergedCostIsTheReturnedIteratesOwn) {
  // The paper's open-loop form diverges in iteration 2: the result is iteration 1's iterate, with
  // its cost (J of eq. 33 on the returned x_bar and u), not the exploded pass's or a zero.
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.variant = Variant::kOpenLoop;
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kDiverged);
  EXPECT_NE(solver.message().find("diverged at iteration 2: "), std::string::npos) << solver.message();
  const Pass& pass = solver.pass();
  double J = 0.0;
  for (int k = 0; k < p.N; ++k) J += 0.5 * pass.x_bar[k].dot(p.Q * pass.x_bar[k]) + p.R(0, 0) * pass.u(k) * pass.u(k);
  J += 0.5 * pass.x_bar[p.N].dot(p.S * pass.x_bar[p.N]);
  EXPECT_NEAR(pass.cost, J, 1e-12 * J);
  EXPECT_GT(pass.cost, 1e3);
  EXPECT_EQ(solver.iterations(), 2);  // it said 1 beside "diverged at iteration 2"
  expect_counted(solver);
}

TEST(Sasc, IterationsCountTheIterationsStartedWhateverTheStatus) {
  const Problem p = paper_problem_dare_S();
  struct Case {
    SascSettings s;
    SascStatus status;
  };
  std::vector<Case> cases;
  cases.push_back({defaults(), SascStatus::kConverged});
  SascSettings capped = defaults();
  capped.max_iter = 3;
  cases.push_back({capped, SascStatus::kMaxIterations});
  SascSettings fresh = defaults();
  fresh.noise = NoiseMode::kFresh;
  fresh.max_iter = 4;
  cases.push_back({fresh, SascStatus::kMaxIterations});
  SascSettings open_loop = defaults();
  open_loop.variant = Variant::kOpenLoop;
  cases.push_back({open_loop, SascStatus::kDiverged});  // in iteration 2
  SascSettings step = defaults();
  step.step_rule = StepRule::kGradient;
  step.a2.a = 1e300;
  cases.push_back({step, SascStatus::kDiverged});  // in iteration 1, after the control step
  SascSettings plain_small_r = defaults();
  plain_small_r.anderson_depth = 0;
  cases.push_back({plain_small_r, SascStatus::kDiverged});  // R = 0.01 below: in iteration 12
  SascSettings interrupted = defaults();
  int calls = 0;
  interrupted.interrupt = [&calls] { return ++calls == 3; };
  cases.push_back({interrupted, SascStatus::kInterrupted});
  for (std::size_t c = 0; c < cases.size(); ++c) {
    Problem q = p;
    if (c == 5) q.R(0, 0) = 0.01;
    Solver solver(q, cases[c].s);
    EXPECT_EQ(solver.solve(), cases[c].status) << "case " << c << ": " << solver.message();
    SCOPED_TRACE("case " + std::to_string(c));
    expect_counted(solver);
  }
}

TEST(Sasc, CostAndGradientRefusesAnOverflowingRollout) {
  Solver solver(paper_problem_dare_S(), defaults());
  Eigen::VectorXd grad;
  const Eigen::VectorXd v = Eigen::VectorXd::Constant(100, 1e300);
  try {
    solver.cost_and_gradient(v, grad);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("v: the noise-free rollout under v overflows"), std::string::npos) << e.what();
  }
}

TEST(Sasc, CostStatisticsDoNotOverflow) {
  // The paper's problem with the cost scaled by 1e303 (the same optimum): costs near 7e305, whose
  // spread's plain sum of squares overflowed to inf.
  Problem p = paper_problem_dare_S();
  p.Q *= 1e303;
  p.S *= 1e303;
  p.R *= 1e303;
  SascSettings s = defaults();
  s.noise = NoiseMode::kFresh;
  s.explode = 1e300;
  s.max_iter = 8;
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kMaxIterations) << solver.message();
  EXPECT_GT(solver.cost_mean(), 1e304);
  EXPECT_TRUE(std::isfinite(solver.cost_std()));
  EXPECT_GT(solver.cost_std(), 0.0);
}

TEST(Sasc, InterruptStopsWithTheLastIterate) {
  SascSettings s = defaults();
  int calls = 0;
  s.interrupt = [&calls] { return ++calls == 4; };
  Solver solver(paper_problem_dare_S(), s);
  EXPECT_EQ(solver.solve(), SascStatus::kInterrupted);
  EXPECT_EQ(solver.iterations(), 3);
  EXPECT_EQ(solver.history().size(), 3u);
  EXPECT_NE(solver.message().find("interrupted before iteration 4"), std::string::npos) << solver.message();
  EXPECT_TRUE(pass_finite(solver.pass()));
}

TEST(Sasc, FreshNoiseAndAdamAreBitIdenticalToo) {
  SascSettings s = defaults();
  s.noise = NoiseMode::kFresh;
  s.step_rule = StepRule::kAdam;
  s.estimator_rule = StepRule::kAdam;
  s.a1.a = 1e-3;
  s.a2.a = 0.1;
  s.random_x0 = true;
  s.seed = 99;
  s.max_iter = 30;
  Solver a(paper_problem_dare_S(), s), b(paper_problem_dare_S(), s);
  a.solve();
  b.solve();
  EXPECT_EQ(a.pass().cost, b.pass().cost);
  EXPECT_EQ(a.pass().u, b.pass().u);
  EXPECT_EQ(a.cost_mean(), b.cost_mean());
  EXPECT_EQ(a.cost_std(), b.cost_std());
  for (int k = 0; k <= a.pass().x_hat.size() - 1; ++k) EXPECT_EQ(a.pass().x_hat[k], b.pass().x_hat[k]);
}

/// The estimate of an estimator run is one whole iterate: each prior is the model step from the
/// previous estimate (eq. 37).
void expect_one_iterate(const CartPole& model, const EstimatorRun& run, const Eigen::VectorXd& u, const State& x0) {
  EXPECT_EQ(run.x_bar[0], x0);
  for (int k = 0; k < u.size(); ++k) {
    ASSERT_TRUE(run.x_hat[k].allFinite() && run.x_bar[k].allFinite()) << k;
    EXPECT_EQ(run.x_bar[k + 1], model.step(run.x_hat[k], u(k))) << k;
  }
}

TEST(Sasc, InitialEstimateIsThePriorMeanByDefaultEq40) {
  const Problem p = paper_problem_dare_S();
  for (StateEstimator est : {StateEstimator::kSa, StateEstimator::kEkf})
    for (Variant variant : {Variant::kStabilized, Variant::kOpenLoop})
      for (NoiseMode mode : {NoiseMode::kNone, NoiseMode::kCommon, NoiseMode::kFresh}) {
        SascSettings s = defaults();
        s.estimator = est;
        s.variant = variant;
        s.noise = mode;
        s.max_iter = 4;
        ASSERT_EQ(s.initial_estimate, InitialEstimate::kPrior);
        Solver solver(p, s);
        solver.solve();
        ASSERT_FALSE(solver.history().empty());
        EXPECT_EQ(solver.pass().x_hat[0], p.x0bar) << kStateEstimatorNames[int(est)] << " " << int(mode);
      }
}

TEST(Sasc, MeasuredInitialEstimateIsTheMinimiserOfJsseAtK0) {
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.initial_estimate = InitialEstimate::kMeasured;
  s.max_iter = 3;
  Solver solver(p, s);
  solver.solve();
  // Closed form per measured component: the precision-weighted mean of prior and measurement.
  const double w = (1 / 0.2) / (1 / 0.2 + 1 / 1e-5);
  const Pass& pass = solver.pass();
  EXPECT_NEAR(pass.x_hat[0](0), w * p.x0bar(0) + (1 - w) * pass.y[0](0), 1e-15);
  EXPECT_NEAR(pass.x_hat[0](2), w * p.x0bar(2) + (1 - w) * pass.y[0](1), 1e-14);
  EXPECT_EQ(pass.x_hat[0](1), p.x0bar(1));
  EXPECT_GT(std::abs(pass.x_hat[0](2) - p.x0bar(2)), 1e-3);
}

TEST(Sasc, EkfInTheLoopEqualsTheFilterOnTheSameData) {
  const Problem p = paper_problem_dare_S();
  for (InitialEstimate initial : {InitialEstimate::kPrior, InitialEstimate::kMeasured}) {
    SascSettings s = defaults();
    s.estimator = StateEstimator::kEkf;
    s.initial_estimate = initial;
    Solver solver(p, s);
    ASSERT_EQ(solver.solve(), SascStatus::kConverged);
    const Pass& pass = solver.pass();
    Ekf<CartPole> ekf(p.model, p.noise.M0, p.noise.G * p.noise.Q_w * p.noise.G.transpose(), p.noise.R_eta);
    State xhat = initial == InitialEstimate::kPrior ? ekf.start_at(p.x0bar) : ekf.start(p.x0bar, pass.y[0]);
    EXPECT_LT((xhat - pass.x_hat[0]).cwiseAbs().maxCoeff(), 1e-14);
    for (int k = 1; k <= p.N; ++k) {
      xhat = ekf.step(CartPole::Control::Constant(pass.u(k - 1)), pass.y[k]);
      EXPECT_LT((xhat - pass.x_hat[k]).cwiseAbs().maxCoeff(), 1e-12) << "k = " << k;
    }
  }
}

TEST(Sasc, NoiseFreeEkfEstimateIsTheTrueState) {
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.estimator = StateEstimator::kEkf;
  s.noise = NoiseMode::kNone;
  Solver solver(p, s);
  ASSERT_EQ(solver.solve(), SascStatus::kConverged);
  for (int k = 0; k <= p.N; ++k) EXPECT_LT((solver.pass().x_hat[k] - solver.pass().x_true[k]).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(solver.est_rmse_total(), 1e-8);
}

TEST(Sasc, EstimationErrorIsTheRmsOverTheHorizon) {
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  Solver solver(p, s);
  EXPECT_TRUE(std::isinf(solver.est_rmse_total()));  // before any iteration: no iterate
  solver.solve();
  State sum = State::Zero();
  for (int k = 0; k <= p.N; ++k)
    for (int j = 0; j < kNx; ++j) sum(j) += std::pow(solver.pass().x_hat[k](j) - solver.pass().x_true[k](j), 2);
  for (int j = 0; j < kNx; ++j) EXPECT_NEAR(solver.est_rmse()(j), std::sqrt(sum(j) / (p.N + 1)), 1e-15);
  EXPECT_NEAR(solver.est_rmse_total(), std::sqrt(sum.sum() / (4.0 * (p.N + 1))), 1e-15);
}

TEST(Sasc, EstimatorNamesParseAndBadValuesAreRefusedByName) {
  EXPECT_EQ(parse_state_estimator("sa"), StateEstimator::kSa);
  EXPECT_EQ(parse_state_estimator("ekf"), StateEstimator::kEkf);
  EXPECT_EQ(parse_initial_estimate("prior"), InitialEstimate::kPrior);
  EXPECT_EQ(parse_initial_estimate("measured"), InitialEstimate::kMeasured);
  EXPECT_EQ(test::message_of([] { parse_state_estimator("kf"); }), "estimator must be one of 'sa', 'ekf', got 'kf'");
  EXPECT_EQ(test::message_of([] { parse_initial_estimate("x"); }),
            "initial_estimate must be one of 'prior', 'measured', got 'x'");
  const Problem p = paper_problem_dare_S();
  SascSettings s = defaults();
  s.estimator = static_cast<StateEstimator>(7);
  EXPECT_NE(test::message_of([&] { Solver(p, s); }).find("estimator must be one of"), std::string::npos);
  s = defaults();
  s.initial_estimate = static_cast<InitialEstimate>(-1);
  EXPECT_NE(test::message_of([&] { Solver(p, s); }).find("initial_estimate must be one of"), std::string::npos);
}

TEST(Estimator, DivergenceReturnsTheLastWholeFiniteIterate) {
  const CartPole model{CartPoleParams{}};
  const int N = 50;
  Estimator<CartPole> est(model, 0.2 * MatXX::Identity(), 1e-5 * MatYY::Identity(), N, StepRule::kGradient);
  Trajectory<Output> y(N + 1, Output(0.01, -1.0));
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(N);
  const State x0(0.01, 0.0, -1.0, 0.0);
  // The plain gradient step is stable only for a1 < 2e-5: a1 = 3e-5 grows by a factor 2 per iteration.
  const EstimatorRun run = run_estimator(model, est, x0, y, u, GainSequence{GainSchedule::kConstant, 3e-5}, 1e-12, 5000);
  ASSERT_TRUE(run.diverged) << run.message;
  EXPECT_NE(run.message.find("the state estimate x_hat exploded at k = "), std::string::npos) << run.message;
  EXPECT_NE(run.message.find("the estimates are the last finite iterate"), std::string::npos) << run.message;
  EXPECT_GT(run.iterations, 1);
  // The counting rule: the message names iteration `iterations`, which completed nothing.
  EXPECT_NE(run.message.find("diverged at iteration " + std::to_string(run.iterations) + ": "), std::string::npos)
      << run.iterations << ": " << run.message;
  EXPECT_EQ(run.dx.size(), static_cast<std::size_t>(run.iterations - 1));
  expect_one_iterate(model, run, u, x0);
  // The same inputs give the same run bit for bit.
  const EstimatorRun again = run_estimator(model, est, x0, y, u, GainSequence{GainSchedule::kConstant, 3e-5}, 1e-12, 5000);
  EXPECT_EQ(again.iterations, run.iterations);
  EXPECT_EQ(again.dx, run.dx);
  for (int k = 0; k <= N; ++k) EXPECT_EQ(again.x_hat[k], run.x_hat[k]);
}

TEST(Estimator, CountsItsIterationsLikeSasc) {
  // Converged and capped runs: the message names iteration `iterations`, each with a dx entry.
  const CartPole model{CartPoleParams{}};
  const int N = 20;
  const Trajectory<Output> y(N + 1, Output(0.01, -1.0));
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(N);
  const State x0(0.01, 0.0, -1.0, 0.0);
  Estimator<CartPole> newton(model, 0.2 * MatXX::Identity(), 1e-5 * MatYY::Identity(), N, StepRule::kNewton);
  const EstimatorRun converged = run_estimator(model, newton, x0, y, u, GainSequence{}, 1e-8, 100);
  ASSERT_TRUE(converged.converged) << converged.message;
  EXPECT_EQ(stopped_in(converged.message), converged.iterations) << converged.message;
  EXPECT_EQ(converged.dx.size(), static_cast<std::size_t>(converged.iterations));
  Estimator<CartPole> plain(model, 0.2 * MatXX::Identity(), 1e-5 * MatYY::Identity(), N, StepRule::kGradient);
  const EstimatorRun capped = run_estimator(model, plain, x0, y, u, GainSequence{GainSchedule::kConstant, 1e-6}, 1e-12, 4);
  ASSERT_FALSE(capped.converged || capped.diverged) << capped.message;
  EXPECT_EQ(stopped_in(capped.message), 4) << capped.message;
  EXPECT_EQ(capped.iterations, 4);
  EXPECT_EQ(capped.dx.size(), 4u);
}

TEST(Estimator, InitialEstimateFollowsEq40UnlessMeasuredIsAsked) {
  // By default xhat(0) = x0bar exactly (eq. 40); kMeasured takes the closed-form minimiser of J_sse
  // at k = 0, (M0^-1 + C'R^-1 C)^-1 (M0^-1 x0bar + C'R^-1 y(0)), like every other step.
  const CartPole model{CartPoleParams{}};
  const int N = 10;
  const Trajectory<Output> y(N + 1, Output(0.02, -0.9));
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(N);
  const State x0(0.01, 0.0, -1.0, 0.0);
  const MatXX M0 = 0.2 * MatXX::Identity();
  const MatYY R = 1e-5 * MatYY::Identity();
  Estimator<CartPole> est(model, M0, R, N, StepRule::kNewton);
  const EstimatorRun pinned = run_estimator(model, est, x0, y, u, GainSequence{}, 1e-10, 50);
  EXPECT_EQ(pinned.x_hat[0], x0);
  const EstimatorRun measured =
      run_estimator(model, est, x0, y, u, GainSequence{}, 1e-10, 50, 1e10, {}, InitialEstimate::kMeasured);
  MatYX C = MatYX::Zero();
  C(0, 0) = C(1, 2) = 1.0;
  const MatXX H = M0.inverse() + C.transpose() * R.inverse() * C;
  const State expected = H.ldlt().solve(M0.inverse() * x0 + C.transpose() * R.inverse() * y[0]);
  EXPECT_LT((measured.x_hat[0] - expected).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_GT((measured.x_hat[0] - x0).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(Estimator, OverflowingPriorIsDivergence) {
  const CartPole model{CartPoleParams{}};
  const int N = 5;
  Estimator<CartPole> est(model, 0.2 * MatXX::Identity(), 1e-5 * MatYY::Identity(), N, StepRule::kNewton);
  const Trajectory<Output> y(N + 1, Output::Zero());
  Eigen::VectorXd u = Eigen::VectorXd::Zero(N);
  u(2) = 1e300;  // x_bar(3) overflows: it used to be returned as inf
  const EstimatorRun run = run_estimator(model, est, State::Zero(), y, u, GainSequence{}, 1e-8, 10);
  ASSERT_TRUE(run.diverged);
  EXPECT_NE(run.message.find("diverged at iteration 1: the prior x_bar exploded at k = 3"), std::string::npos)
      << run.message;
  EXPECT_EQ(run.iterations, 1);
  EXPECT_TRUE(run.dx.empty());
  for (int k = 0; k <= N; ++k) EXPECT_EQ(run.x_hat[k], State::Zero());
  for (int k = 0; k <= N; ++k) EXPECT_EQ(run.x_bar[k], State::Zero());
}

TEST(Estimator, InterruptIsReported) {
  const CartPole model{CartPoleParams{}};
  Estimator<CartPole> est(model, 0.2 * MatXX::Identity(), 1e-5 * MatYY::Identity(), 3, StepRule::kGradient);
  const Trajectory<Output> y(4, Output(0.1, 0.2));
  int calls = 0;
  const EstimatorRun run = run_estimator(model, est, State::Zero(), y, Eigen::VectorXd::Zero(3), GainSequence{GainSchedule::kConstant, 1e-6},
                                        1e-12, 100, 1e10, [&calls] { return ++calls > 2; });
  EXPECT_TRUE(run.interrupted);
  EXPECT_EQ(run.iterations, 2);
  EXPECT_EQ(run.dx.size(), 2u);
  EXPECT_NE(run.message.find("interrupted before iteration 3"), std::string::npos) << run.message;
}

TEST(Estimator, NewtonStepLandsOnTheMinimiserAndGradientVanishesThere) {
  MatXX M0 = 0.2 * MatXX::Identity();
  MatYY R = 1e-5 * MatYY::Identity();
  Estimator<CartPole> est(CartPole{}, M0, R, 1, StepRule::kNewton);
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
