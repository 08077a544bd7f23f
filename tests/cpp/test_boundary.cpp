// Every public constructor and entry point of the core refuses bad input with
// std::invalid_argument naming the parameter, before it allocates anything sized by that input.

#include <gtest/gtest.h>

#include <functional>
#include <stdexcept>

#include "sasc/estimator.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/noise.hpp"
#include "sasc/paper.hpp"
#include "sasc/sasc.hpp"
#include "sasc/validate.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using test::message_of;
using Problem = SascProblem<CartPole>;

#define EXPECT_MESSAGE(statement, text) \
  EXPECT_NE(message_of([&] { statement; }).find(text), std::string::npos) << message_of([&] { statement; })

TEST(Boundary, CartPoleAndNoise) {
  CartPoleParams p;
  p.integrator = static_cast<Integrator>(7);
  EXPECT_MESSAGE(CartPole{p}, "integrator must be euler or rk4");
  p = CartPoleParams{};
  p.l = -0.35;
  EXPECT_MESSAGE(CartPole{p}, "l must be finite and > 0");
  NoiseParams<CartPole> n;
  n.G(1, 2) = NAN;
  EXPECT_MESSAGE((NoiseModel<CartPole>{n, kNx, kNy}), "G must be finite");
  n = NoiseParams<CartPole>{};
  n.M0(0, 1) = 1.0;
  EXPECT_MESSAGE((NoiseModel<CartPole>{n, kNx, kNy}), "M0 must be symmetric");
  NoiseDraw<CartPole> draw;
  EXPECT_MESSAGE(draw.resize(-1, kNx, kNy), "N must be >= 1, got -1");
  EXPECT_MESSAGE(draw.resize(int(kMaxHorizon) + 1, kNx, kNy), "N must be <= 1000000");
}

TEST(Boundary, SimulateChecksSizes) {
  const CartPole model{CartPoleParams{}};
  NoiseDraw<CartPole> draw;
  draw.resize(10, kNx, kNy);
  draw.clear(State::Zero());
  Trajectory<State> x;
  Trajectory<Output> y;
  const Eigen::VectorXd short_u = Eigen::VectorXd::Zero(9);
  EXPECT_MESSAGE(simulate(model, MatXX::Identity(), draw, short_u, x, y), "u must have 10 x 1 entries to match the noise draw, got 9");
  Eigen::VectorXd u = Eigen::VectorXd::Zero(10);
  u(3) = INFINITY;
  EXPECT_MESSAGE(simulate(model, MatXX::Identity(), draw, u, x, y), "u must be finite");
}

TEST(Boundary, EstimatorHorizonAndInverses) {
  const CartPole model{CartPoleParams{}};
  const MatXX M0 = 0.2 * MatXX::Identity();
  const MatYY R = 1e-5 * MatYY::Identity();
  // N = -5 used to reach std::vector's length_error; kMaxHorizon + 1 must not allocate first.
  EXPECT_MESSAGE(Estimator<CartPole>(model, M0, R, -5, StepRule::kNewton), "N must be >= 1, got -5");
  EXPECT_MESSAGE(Estimator<CartPole>(model, M0, R, int(kMaxHorizon) + 1, StepRule::kNewton), "N must be <= 1000000");
  EXPECT_MESSAGE(Estimator<CartPole>(model, M0, R, 3, static_cast<StepRule>(9)), "estimator step rule must be one of 'newton', 'adam', 'gradient', got the value 9");
  AdamParams adam;
  adam.beta2 = 1.0;
  EXPECT_MESSAGE(Estimator<CartPole>(model, M0, R, 3, StepRule::kAdam, adam), "adam 1 - beta2");
  // Positive definite, but its inverse overflows.
  EXPECT_MESSAGE(Estimator<CartPole>(model, 1e-310 * MatXX::Identity(), R, 3, StepRule::kNewton), "M0 is too close to singular");
}

TEST(Boundary, RunEstimator) {
  const CartPole model{CartPoleParams{}};
  Estimator<CartPole> est(model, 0.2 * MatXX::Identity(), 1e-5 * MatYY::Identity(), 5, StepRule::kAdam);
  const GainSequence a1;
  Trajectory<Output> y(11, Output::Zero());
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(10);
  // A longer u than the estimator was built for used to index its Adam moments out of bounds.
  EXPECT_MESSAGE(run_estimator(model, est, State::Zero(), y, u, a1, 1e-8, 10),
                 "u has N = 10 entries but the estimator was built for N = 5");
  Estimator<CartPole> big(model, 0.2 * MatXX::Identity(), 1e-5 * MatYY::Identity(), 10, StepRule::kNewton);
  y[4](1) = 2e10;
  EXPECT_MESSAGE(run_estimator(model, big, State::Zero(), y, u, a1, 1e-8, 10), "y(4) must have entries of magnitude");
  y[4](1) = 0.0;
  EXPECT_MESSAGE(run_estimator(model, big, State(NAN, 0, 0, 0), y, u, a1, 1e-8, 10), "x0 must be finite");
  EXPECT_MESSAGE(run_estimator(model, big, State::Zero(), y, u, GainSequence{GainSchedule::kConstant, -1.0}, 1e-8, 10),
                 "a1 must be finite and > 0");
  EXPECT_MESSAGE(run_estimator(model, big, State::Zero(), y, u, a1, 0.0, 10), "eps must be finite and > 0");
  EXPECT_MESSAGE(run_estimator(model, big, State::Zero(), y, u, a1, 1e-8, 0), "max_iter must be >= 1, got 0");
  EXPECT_MESSAGE(run_estimator(model, big, State::Zero(), y, u, a1, 1e-8, int(kMaxIterations) + 1), "max_iter must be <= 1000000");
  EXPECT_MESSAGE(run_estimator(model, big, State::Zero(), y, Eigen::VectorXd(), a1, 1e-8, 10), "N (the length of u) must be >= 1");
}

TEST(Boundary, Dare) {
  const MatXX I = MatXX::Identity();
  const CartPole::MatXU B = State::Ones();
  const CartPole::MatUU r = CartPole::MatUU::Constant(0.2), negative = CartPole::MatUU::Constant(-1.0);
  EXPECT_MESSAGE(solve_dare<CartPole>(I, B, I, r, 0.0), "tol must be finite and > 0");
  EXPECT_MESSAGE(solve_dare<CartPole>(I, B, I, r, 1e-14, 0), "max_iter must be >= 1, got 0");
  EXPECT_MESSAGE(solve_dare<CartPole>(I, B, I, negative), "r must be finite and > 0");
  MatXX A = I;
  A(2, 3) = INFINITY;
  EXPECT_MESSAGE(solve_dare<CartPole>(A, B, I, r), "A must be finite");
}

TEST(Boundary, SascSolver) {
  Problem p = paper_problem();
  SascSettings s;
  p.N = int(kMaxHorizon) + 1;  // refused before the buffers are sized
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "N must be <= 1000000");
  p = paper_problem();
  s.max_iter = int(kMaxIterations) + 1;
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "max_iter must be <= 1000000");
  s = SascSettings{};
  s.variant = static_cast<Variant>(5);
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "variant must be one of 'stabilized', 'open_loop', got the value 5");
  s = SascSettings{};
  s.noise = static_cast<NoiseMode>(-1);
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "noise must be one of 'none', 'common', 'fresh', got the value -1");
  s = SascSettings{};
  s.a2.schedule = static_cast<GainSchedule>(3);
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "gain (a2.schedule) must be one of 'constant', 'spall', got the value 3");
  s = SascSettings{};
  s.a1.alpha = NAN;
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "spall_alpha (a1.alpha) must be finite and > 0");
  s = SascSettings{};
  s.explode = 0.0;
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "explode must be finite and > 0");
  s = SascSettings{};
  CartPoleParams params;
  params.M = 1e-20;  // M + m - m cos^2(0) rounds to 0: the Jacobian at the upright is not finite
  p.model = CartPole(params);
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "M, m, l, g, tau: the model's Jacobians at its equilibrium are not finite");
  p = paper_problem();
  params = CartPoleParams{};
  params.tau = 1e10;  // finite, but the Riccati iteration overflows
  p.model = CartPole(params);
  // tau broke it: the message names the model's parameters, tau among them, beside Q and R (issue 22)
  EXPECT_MESSAGE(SascSolver<CartPole>(p, s), "Q, R, M, m, l, g, tau: the Riccati equation at the cartpole model's equilibrium did not converge");
}

TEST(Boundary, IlqrSolver) {
  Problem p = paper_problem();
  IlqrSettings s;
  p.N = 0;
  EXPECT_MESSAGE(IlqrSolver<CartPole>(p, s), "N must be >= 1, got 0");
  p.N = int(kMaxHorizon) + 1;
  EXPECT_MESSAGE(IlqrSolver<CartPole>(p, s), "N must be <= 1000000");
  p = paper_problem();
  s.max_iter = 0;
  EXPECT_MESSAGE(IlqrSolver<CartPole>(p, s), "max_iter must be >= 1, got 0");
  s = IlqrSettings{};
  s.tol = -1.0;
  EXPECT_MESSAGE(IlqrSolver<CartPole>(p, s), "tol must be finite and > 0");
  s = IlqrSettings{};
  s.mu_max = 1e-9;
  EXPECT_MESSAGE(IlqrSolver<CartPole>(p, s), "mu_max must be >= mu_init");
  s = IlqrSettings{};
  s.line_search_steps = 61;
  EXPECT_MESSAGE(IlqrSolver<CartPole>(p, s), "line_search_steps must be <= 60, got 61");
  s = IlqrSettings{};
  IlqrSolver<CartPole> solver(p, s);
  const Eigen::VectorXd short_u = Eigen::VectorXd::Zero(3);
  EXPECT_MESSAGE(solver.solve(&short_u), "u_init must have shape (100,), got (3,)");
  // Without a converged Riccati equation there is no default start; with u_init there is.
  CartPoleParams long_step;
  long_step.tau = 1e10;
  p.model = CartPole(long_step);
  IlqrSolver<CartPole> no_lqr(p, s);
  EXPECT_MESSAGE(no_lqr.solve(), "u_init: none given");
}

}  // namespace
}  // namespace sasc
