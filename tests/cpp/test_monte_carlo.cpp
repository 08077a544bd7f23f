#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "sasc/ekf.hpp"
#include "sasc/linear_model.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"

namespace sasc {
namespace {

AffinePolicy lqr_policy(const SascProblem& p, const RowX& K) {
  AffinePolicy pol;
  pol.u_ff = Eigen::VectorXd::Zero(p.N);
  pol.K.assign(p.N, -K);
  pol.x_ref.assign(p.N, State::Zero());
  return pol;
}

RowX upright_gain(const SascProblem& p) {
  const LinearModel lin = LinearModel::linearize(CartPole(p.model), State::Zero(), 0.0);
  return solve_dare(lin.A(), lin.B(), p.Q, 2 * p.R).K;
}

TEST(MonteCarlo, ResultDoesNotDependOnThreadCount) {
  SascProblem p;
  const CartPole model(p.model);
  const AffinePolicy pol = lqr_policy(p, upright_gain(p));
  for (EstimatorKind est : {EstimatorKind::kSa, EstimatorKind::kEkf}) {
    MonteCarloSettings s;
    s.episodes = 1000;
    s.seed = 3;
    s.random_x0 = true;
    s.estimator = est;
    s.threads = 1;
    const MonteCarloResult one = run_monte_carlo(model, p, pol, s);
    s.threads = 4;
    const MonteCarloResult four = run_monte_carlo(model, p, pol, s);
    EXPECT_EQ(one.cost, four.cost);
    EXPECT_EQ(one.fell, four.fell);
    EXPECT_EQ(one.finite_count, four.finite_count);
    for (int k = 0; k <= p.N; ++k) EXPECT_EQ(one.sum_x[k], four.sum_x[k]);
  }
}

TEST(MonteCarlo, NoiseFreeEpisodeIsTheRollout) {
  SascProblem p;
  const CartPole model(p.model);
  const RowX K = upright_gain(p);
  MonteCarloSettings s;
  s.episodes = 2;
  s.noise = false;
  const MonteCarloResult r = run_monte_carlo(model, p, lqr_policy(p, K), s);
  State x = p.x0bar;
  double J = 0.0;
  for (int k = 0; k < p.N; ++k) {
    const double u = -K.dot(x);
    J += 0.5 * x.dot(p.Q * x) + p.R * u * u;
    x = model.step(x, u);
  }
  J += 0.5 * x.dot(p.S * x);
  EXPECT_NEAR(r.cost(0), J, 1e-10 * J);
  EXPECT_EQ(r.cost(0), r.cost(1));
}

TEST(MonteCarlo, RejectsBadSettings) {
  SascProblem p;
  const CartPole model(p.model);
  const AffinePolicy pol = lqr_policy(p, upright_gain(p));
  MonteCarloSettings s;
  s.episodes = 0;
  EXPECT_THROW(run_monte_carlo(model, p, pol, s), std::invalid_argument);
  s = {};
  s.threads = 0;
  EXPECT_THROW(run_monte_carlo(model, p, pol, s), std::invalid_argument);
  AffinePolicy short_pol = lqr_policy(p, upright_gain(p));
  short_pol.K.pop_back();
  EXPECT_THROW(run_monte_carlo(model, p, short_pol, MonteCarloSettings{}), std::invalid_argument);
}

TEST(Ekf, CovarianceStaysSymmetricPositiveAndShrinksWithMeasurements) {
  const SascProblem p;
  const CartPole model(p.model);
  Ekf ekf(p.noise.M0, p.noise.Q_w, p.noise.R_eta);
  ekf.start(p.x0bar, Output(0.01, -1.0));
  for (int k = 0; k < 50; ++k) ekf.step(model, 0.0, Output(0.01, -1.0));
  const MatXX& P = ekf.covariance();
  EXPECT_LT((P - P.transpose()).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatXX>(P).eigenvalues().minCoeff(), 0.0);
  EXPECT_LT(P.trace(), p.noise.M0.trace() / 100);  // velocities are inferred, not only positions
}

TEST(FiniteHorizonLqr, ConvergesToTheDareBackwardInTime) {
  const SascProblem p;
  const LinearModel lin = LinearModel::linearize(CartPole(p.model), State::Zero(), 0.0);
  const LqrSolution dare = solve_dare(lin.A(), lin.B(), p.Q, 2 * p.R);
  const FiniteHorizonLqr fh = solve_finite_horizon(lin.A(), lin.B(), p.Q, 2 * p.R, p.Q, 300);
  EXPECT_LT((fh.K[0] - dare.K).cwiseAbs().maxCoeff(), 1e-8 * dare.K.cwiseAbs().maxCoeff());
  EXPECT_EQ(fh.P[300], p.Q);
}

}  // namespace
}  // namespace sasc
