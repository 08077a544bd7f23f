#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>
#include <stdexcept>

#include "sasc/cartpole.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

class JacobianTest : public ::testing::TestWithParam<Integrator> {};

TEST_P(JacobianTest, MatchesCentralDifferencesAt1000RandomPoints) {
  CartPoleParams p;
  p.integrator = GetParam();
  const CartPole model(p);
  std::mt19937_64 gen(42);
  std::uniform_real_distribution<double> force(-20.0, 20.0);
  double worst = 0.0;
  for (int trial = 0; trial < 1000; ++trial) {
    const State x = test::random_state(gen);
    const double u = force(gen);
    State next, B, Bfd;
    MatXX A, Afd;
    model.step_jacobians(x, u, next, A, B);
    test::fd_jacobians(model, x, u, 1e-5, Afd, Bfd);
    EXPECT_EQ(next, model.step(x, u));
    worst = std::max({worst, test::rel_err(A, Afd), test::rel_err(B, Bfd)});
  }
  EXPECT_LT(worst, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(Integrators, JacobianTest, ::testing::Values(Integrator::kEuler, Integrator::kRk4),
                         [](const auto& info) { return std::string(integrator_name(info.param)); });

TEST(CartPole, ContinuousJacobianMatchesFiniteDifferences) {
  const CartPole model{CartPoleParams{}};
  std::mt19937_64 gen(7);
  for (int trial = 0; trial < 200; ++trial) {
    const State x = test::random_state(gen);
    const double u = 3.0;
    MatXX J, Jfd;
    State Ju, Jufd;
    model.continuous_jacobians(x, u, J, Ju);
    for (int j = 0; j < kNx; ++j) {
      State e = State::Zero();
      e(j) = 1e-6;
      Jfd.col(j) = (model.continuous(x + e, u) - model.continuous(x - e, u)) / 2e-6;
    }
    Jufd = (model.continuous(x, u + 1e-6) - model.continuous(x, u - 1e-6)) / 2e-6;
    EXPECT_LT(test::rel_err(J, Jfd), 1e-6);
    EXPECT_LT(test::rel_err(Ju, Jufd), 1e-6);
  }
}

TEST(CartPole, UprightPoleIsSqrtOfGTimesTotalMassOverCartMassTimesLength) {
  const CartPoleParams p;
  const CartPole model(p);
  MatXX J;
  State Ju;
  model.continuous_jacobians(State::Zero(), 0.0, J, Ju);
  const Eigen::VectorXcd ev = test::eigenvalues(J);
  double largest = -1e9;
  for (int i = 0; i < 4; ++i) largest = std::max(largest, ev(i).real());
  EXPECT_NEAR(largest, std::sqrt(p.g * (p.M + p.m) / (p.M * p.l)), 1e-10);
}

TEST(CartPole, Rk4ConservesEnergyWithoutForce) {
  CartPoleParams p;
  p.integrator = Integrator::kRk4;
  p.tau = 1e-3;
  const CartPole model(p);
  State x(0.5, 0.0, 0.0, 0.0);
  const double e0 = model.energy(x);
  double drift = 0.0;
  for (int k = 0; k < 5000; ++k) {  // 5 s
    x = model.step(x, 0.0);
    drift = std::max(drift, std::abs(model.energy(x) - e0));
  }
  EXPECT_LT(drift / std::abs(e0), 1e-9);
  // The pendulum really moved: from 0.5 rad it falls through the bottom.
  EXPECT_GT(std::abs(x(0) - 0.5), 0.1);
}

TEST(CartPole, EulerMatchesPaperEquations15To18) {
  const CartPoleParams p;
  const CartPole model(p);
  const State x(0.3, -0.7, 0.2, 1.1);
  const double u = 2.5, s = std::sin(x(0)), c = std::cos(x(0));
  const double M = p.M, m = p.m, l = p.l, g = p.g, tau = p.tau;
  State f;
  f(0) = x(0) + tau * x(1);
  f(1) = x(1) + tau * (u * c - (M + m) * g * s + m * l * c * s * x(1) * x(1)) / (m * l * c * c - (M + m) * l);
  f(2) = x(2) + tau * x(3);
  f(3) = x(3) + tau * (u + m * l * s * x(1) * x(1) - m * g * c * s) / (M + m - m * c * c);
  EXPECT_LT((model.step(x, u) - f).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(CartPole, RejectsNonPositiveOrNonFiniteParameters) {
  const auto expect_named = [](CartPoleParams p, const std::string& name) {
    try {
      CartPole model(p);
      FAIL() << "no exception for " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind(name + " ", 0), 0u) << e.what();
    }
  };
  CartPoleParams p;
  p.M = 0.0;
  expect_named(p, "M");
  p = {};
  p.m = -1.0;
  expect_named(p, "m");
  p = {};
  p.l = NAN;
  expect_named(p, "l");
  p = {};
  p.g = INFINITY;
  expect_named(p, "g");
  p = {};
  p.tau = -0.05;
  expect_named(p, "tau");
  EXPECT_THROW(parse_integrator("midpoint"), std::invalid_argument);
}

}  // namespace
}  // namespace sasc

TEST(CartPole, EulerCurvatureMatchesCentralDifferencesOfTheJacobians) {
  // The second derivatives of f (DDP's backward pass) against differences of the analytic
  // Jacobians A = df/dx, B = df/du, which are themselves checked against differences of f above.
  using namespace sasc;
  const CartPole model{CartPoleParams{}};
  std::mt19937_64 gen(11);
  std::uniform_real_distribution<double> ang(-3.0, 3.0), vel(-5.0, 5.0), force(-20.0, 20.0);
  const double d = 1e-6;
  auto jac = [&](const State& x, double u, MatXX& A, State& B) {
    State next;
    model.step_jacobians(x, u, next, A, B);
  };
  for (int trial = 0; trial < 500; ++trial) {
    const State x(ang(gen), vel(gen), vel(gen), vel(gen));
    const double u = force(gen);
    const CartPole::EulerCurvature H = model.euler_curvature(x, u);
    MatXX Ap, Am;
    State Bp, Bm;
    const State e0 = State::Unit(0) * d, e1 = State::Unit(1) * d;
    jac(x + e0, u, Ap, Bp);
    jac(x - e0, u, Am, Bm);
    const MatXX dA_dt = (Ap - Am) / (2 * d);
    const State dB_dt = (Bp - Bm) / (2 * d);
    jac(x + e1, u, Ap, Bp);
    jac(x - e1, u, Am, Bm);
    const MatXX dA_dw = (Ap - Am) / (2 * d);
    jac(x, u + d, Ap, Bp);
    jac(x, u - d, Am, Bm);
    const State dB_du = (Bp - Bm) / (2 * d);
    for (int r = 0; r < 2; ++r) {
      const int row = 2 * r + 1;
      const auto close = [](double got, double want) { return std::abs(got - want) <= 1e-6 * (1.0 + std::abs(want)); };
      EXPECT_TRUE(close(H.tt[r], dA_dt(row, 0))) << trial << " tt " << H.tt[r] << " vs " << dA_dt(row, 0);
      EXPECT_TRUE(close(H.tw[r], dA_dt(row, 1))) << trial << " tw " << H.tw[r] << " vs " << dA_dt(row, 1);
      EXPECT_TRUE(close(H.tw[r], dA_dw(row, 0))) << trial << " wt (symmetry) " << H.tw[r] << " vs " << dA_dw(row, 0);
      EXPECT_TRUE(close(H.ww[r], dA_dw(row, 1))) << trial << " ww " << H.ww[r] << " vs " << dA_dw(row, 1);
      EXPECT_TRUE(close(H.tu[r], dB_dt(row))) << trial << " tu " << H.tu[r] << " vs " << dB_dt(row);
      EXPECT_NEAR(dB_du(row), 0.0, 1e-6) << trial;  // f is affine in u
    }
    // Rows 0 and 2 are linear in x: no curvature there, and none in x_cart, x_cart_dot at all.
    EXPECT_LT(dA_dt.row(0).cwiseAbs().maxCoeff() + dA_dt.row(2).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT(dA_dt.col(2).cwiseAbs().maxCoeff() + dA_dt.col(3).cwiseAbs().maxCoeff(), 1e-6);
  }
  CartPoleParams rk4;
  rk4.integrator = Integrator::kRk4;
  EXPECT_THROW(CartPole(rk4).euler_curvature(State::Zero(), 0.0), std::logic_error);
}

TEST(CartPole, PairedEvaluationEqualsTwoSingleOnesBitForBit) {
  // step_pair / step_pair_jacobians (the plant and the prediction in SSE2 lanes) must change no
  // result: each lane equals the scalar step / step_jacobians exactly, for Euler and RK4, and for
  // angles past sin_cos's fast range (one lane fast, one through libm).
  using namespace sasc;
  std::mt19937_64 gen(5);
  std::uniform_real_distribution<double> ang(-4.0, 4.0), vel(-6.0, 6.0), force(-30.0, 30.0);
  for (Integrator integrator : {Integrator::kEuler, Integrator::kRk4}) {
    CartPoleParams params;
    params.integrator = integrator;
    const CartPole model(params);
    for (int trial = 0; trial < 2000; ++trial) {
      State xa(ang(gen), vel(gen), vel(gen), vel(gen)), xb(ang(gen), vel(gen), vel(gen), vel(gen));
      if (trial % 100 == 0) xa(0) = 3e5;  // beyond kSinCosFastLimit
      const double u = force(gen);
      State fa, fb, ga, gb, Bb, Bref, next;
      MatXX Ab, Aref;
      model.step_pair(xa, xb, u, fa, fb);
      EXPECT_EQ(fa, model.step(xa, u)) << trial;
      EXPECT_EQ(fb, model.step(xb, u)) << trial;
      model.step_pair_jacobians(xa, xb, u, ga, gb, Ab, Bb);
      model.step_jacobians(xb, u, next, Aref, Bref);
      EXPECT_EQ(ga, model.step(xa, u)) << trial;
      EXPECT_EQ(gb, next) << trial;
      EXPECT_EQ(Ab, Aref) << trial;
      EXPECT_EQ(Bb, Bref) << trial;
      // Outputs may alias inputs.
      State xa2 = xa, xb2 = xb;
      model.step_pair(xa2, xb2, u, xa2, xb2);
      EXPECT_EQ(xa2, fa);
      EXPECT_EQ(xb2, fb);
    }
  }
}

TEST(CartPole, AddCurvatureIsTheValueWeightedSecondDerivativeFromDifferencesOfTheJacobians) {
  // The model concept's add_curvature (what the DDP pass calls): Qxx += sum_i Vx(i) d2f_i/dx2,
  // Qux += sum_i Vx(i) d2f_i/du dx, Quu += sum_i Vx(i) d2f_i/du2, against central differences of
  // the analytic Jacobians weighted by Vx (column j of the first is d/dx_j of A'Vx).
  using namespace sasc;
  const CartPole model{CartPoleParams{}};
  EXPECT_TRUE(model.has_curvature());
  std::mt19937_64 gen(13);
  std::uniform_real_distribution<double> ang(-3.0, 3.0), vel(-5.0, 5.0), force(-20.0, 20.0), weight(-10.0, 10.0);
  const double d = 1e-6;
  auto jac = [&](const State& x, double u, MatXX& A, State& B) {
    State next;
    model.step_jacobians(x, u, next, A, B);
  };
  for (int trial = 0; trial < 500; ++trial) {
    const State x(ang(gen), vel(gen), vel(gen), vel(gen));
    const CartPole::Control u = CartPole::Control::Constant(force(gen));
    const State Vx(weight(gen), weight(gen), weight(gen), weight(gen));
    MatXX Qxx0 = MatXX::Random(), Qxx = Qxx0;  // arbitrary starting values: add_curvature adds to them
    RowX Qux0 = RowX::Random(), Qux = Qux0;
    CartPole::MatUU Quu0 = CartPole::MatUU::Constant(0.7), Quu = Quu0;
    model.add_curvature(model.curvature(x, u), Vx, Qxx, Qux, Quu);
    MatXX Hxx;
    RowX Hux;
    MatXX Ap, Am;
    State Bp, Bm;
    for (int j = 0; j < kNx; ++j) {
      const State e = State::Unit(j) * d;
      jac(x + e, u(0), Ap, Bp);
      jac(x - e, u(0), Am, Bm);
      Hxx.col(j) = (Ap - Am).transpose() * Vx / (2 * d);
      Hux(j) = (Bp - Bm).dot(Vx) / (2 * d);
    }
    jac(x, u(0) + d, Ap, Bp);
    jac(x, u(0) - d, Am, Bm);
    const double Huu = (Bp - Bm).dot(Vx) / (2 * d);
    const double scale = 1.0 + Vx.cwiseAbs().maxCoeff();
    EXPECT_LT(test::rel_err(Qxx - Qxx0, Hxx), 1e-6 * scale) << trial;
    EXPECT_LT(test::rel_err(Qux - Qux0, Hux), 1e-6 * scale) << trial;
    EXPECT_NEAR(Quu(0, 0) - Quu0(0, 0), Huu, 1e-6 * scale) << trial;  // f is affine in u: both ~0
    EXPECT_EQ(Quu, Quu0);
  }
  CartPoleParams rk4;
  rk4.integrator = Integrator::kRk4;
  EXPECT_FALSE(CartPole(rk4).has_curvature());
}
