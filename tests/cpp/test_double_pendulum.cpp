// The double inverted pendulum on a cart: its Jacobians against central differences, its physics
// against what holds independently of the model code (energy and momentum conservation, the
// linearised poles in closed form, the cart-pole as the limit of a vanishing second mass), and its
// place in the model concept.

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdio>
#include <ostream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "sasc/cartpole.hpp"
#include "sasc/double_pendulum.hpp"
#include "sasc/model.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using Dp = DoublePendulumCart;
using DpState = Dp::State;
using DpControl = Dp::Control;
using DpMatXX = Dp::MatXX;
using DpMatXU = Dp::MatXU;

// The concept's sizes and flags, at compile time.
static_assert(Dp::kNx == 6 && Dp::kNu == 1 && Dp::kNy == 3 && Dp::kFixedSize);
static_assert(Dp::nx() == 6 && Dp::nu() == 1 && Dp::ny() == 3);
static_assert(Dp::kLinearOutput && Dp::linear_output());
static_assert(detail::HasFallen<Dp>::value);

/// The tolerance of every derivative check here. Central differences with h = 1e-5 (about
/// eps^(1/3), their best step) err by about eps^(2/3) relative; eps^(1/3) leaves room for the
/// curvature of the fastest states, while a missing or wrong term shows up at 1e-3 or more.
const double kFdTol = std::cbrt(std::numeric_limits<double>::epsilon());  // 6.1e-6

DpState random_state(std::mt19937_64& gen) {
  std::uniform_real_distribution<double> pos(-2.0, 2.0), angle(-3.14, 3.14), vel(-4.0, 4.0);
  DpState x;
  x << pos(gen), angle(gen), angle(gen), vel(gen), vel(gen), vel(gen);
  return x;
}

DpControl control(double u) { return DpControl::Constant(u); }

using test::rel_err;  // largest |a - b| / max(1, |b|) over the entries

TEST(DoublePendulum, ContinuousJacobiansMatchCentralDifferences) {
  const Dp model;
  std::mt19937_64 gen(3);
  std::uniform_real_distribution<double> force(-20.0, 20.0);
  const double h = 1e-5;
  double worst = 0.0;
  for (int trial = 0; trial < 500; ++trial) {
    const DpState x = random_state(gen);
    const DpControl u = control(force(gen));
    DpMatXX J, Jfd;
    DpMatXU Ju, Jufd;
    model.continuous_jacobians(x, u, J, Ju);
    for (int j = 0; j < 6; ++j) {
      const DpState e = DpState::Unit(j) * h;
      Jfd.col(j) = (model.continuous(x + e, u) - model.continuous(x - e, u)) / (2 * h);
    }
    Jufd = (model.continuous(x, u + control(h)) - model.continuous(x, u - control(h))) / (2 * h);
    worst = std::max({worst, rel_err(J, Jfd), rel_err(Ju, Jufd)});
  }
  EXPECT_LT(worst, kFdTol);
  std::printf("continuous Jacobians: worst relative difference %.1e\n", worst);
}

struct StepCase {
  Integrator integrator;
  double tau;
};
void PrintTo(const StepCase& c, std::ostream* os) { *os << integrator_name(c.integrator) << ", tau " << c.tau; }

class DoublePendulumStepJacobians : public ::testing::TestWithParam<StepCase> {};

TEST_P(DoublePendulumStepJacobians, MatchCentralDifferencesAndStep) {
  DoublePendulumParams p;
  p.integrator = GetParam().integrator;
  p.tau = GetParam().tau;
  const Dp model(p);
  std::mt19937_64 gen(42);
  std::uniform_real_distribution<double> force(-20.0, 20.0);
  const double h = 1e-5;
  double worst = 0.0;
  for (int trial = 0; trial < 500; ++trial) {
    const DpState x = random_state(gen);
    const DpControl u = control(force(gen));
    DpState next;
    DpMatXX A, Afd;
    DpMatXU B, Bfd;
    model.step_jacobians(x, u, next, A, B);
    EXPECT_EQ(next, model.step(x, u)) << trial;
    for (int j = 0; j < 6; ++j) {
      const DpState e = DpState::Unit(j) * h;
      Afd.col(j) = (model.step(x + e, u) - model.step(x - e, u)) / (2 * h);
    }
    Bfd = (model.step(x, u + control(h)) - model.step(x, u - control(h))) / (2 * h);
    worst = std::max({worst, rel_err(A, Afd), rel_err(B, Bfd)});
  }
  EXPECT_LT(worst, kFdTol);
  std::printf("A, B: worst relative difference %.1e\n", worst);
}

INSTANTIATE_TEST_SUITE_P(Integrators, DoublePendulumStepJacobians,
                         ::testing::Values(StepCase{Integrator::kEuler, 0.01}, StepCase{Integrator::kRk4, 0.01},
                                           StepCase{Integrator::kEuler, 0.05}, StepCase{Integrator::kRk4, 0.05}),
                         [](const auto& info) {
                           return std::string(integrator_name(info.param.integrator)) + "_tau" +
                                  std::to_string(static_cast<int>(std::lround(info.param.tau * 1000))) + "ms";
                         });

/// Largest |E(t) - E(0)| over `seconds` of the unforced motion from x0 under RK4 with step tau.
double rk4_energy_drift(double tau, double seconds, const DpState& x0, double* largest_angle = nullptr) {
  DoublePendulumParams p;
  p.integrator = Integrator::kRk4;
  p.tau = tau;
  const Dp model(p);
  DpState x = x0;
  const double e0 = model.energy(x);
  double drift = 0.0, angle = 0.0;
  const long steps = std::lround(seconds / tau);
  for (long k = 0; k < steps; ++k) {
    x = model.step(x, control(0.0));
    drift = std::max(drift, std::abs(model.energy(x) - e0));
    angle = std::max({angle, std::abs(x(1)), std::abs(x(2))});
  }
  if (largest_angle) *largest_angle = angle;
  return drift;
}

TEST(DoublePendulum, Rk4EnergyDriftIsSmallAndFourthOrder) {
  // Released from rest at 1.2 and -0.8 rad from the upright: both rods fall through the bottom.
  DpState x0;
  x0 << 0.0, 1.2, -0.8, 0.0, 0.0, 0.0;
  const DoublePendulumParams p;
  // The energy range of the motion, so that "small" does not depend on where V is zero.
  const double scale = (p.m1 + p.m2) * p.g * p.l1 + p.m2 * p.g * p.l2;
  // Least-squares slope of log2(drift) against log2(tau) over tau = 4, 2, 1 ms: one pair alone
  // wanders by about +-0.3 (the motion is chaotic, so each run sums its local errors along a
  // slightly different path); the fit over three is steadier.
  const double taus[3] = {0.004, 0.002, 0.001};
  double drift[3], angle = 0.0;
  for (int i = 0; i < 3; ++i) drift[i] = rk4_energy_drift(taus[i], 3.0, x0, &angle);
  double sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double lx = std::log2(taus[i]), ly = std::log2(drift[i]);
    sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly;
  }
  const double order = (3 * sxy - sx * sy) / (3 * sxx - sx * sx);
  EXPECT_GT(angle, 2.0);  // a large-angle swing, not a small oscillation
  EXPECT_LT(drift[1] / scale, 1e-6);  // at tau = 2 ms
  EXPECT_GE(order, 3.5);
  EXPECT_LE(order, 4.5);
  std::printf("energy drift over 3 s: %.3e (tau 4 ms), %.3e (2 ms), %.3e (1 ms); relative at 2 ms %.2e; order %.3f\n",
              drift[0], drift[1], drift[2], drift[1] / scale, order);
}

/// The eigenvalues of the continuous Jacobian at the upright, sorted by real part.
std::vector<std::complex<double>> upright_poles(const Dp& model) {
  DpMatXX J;
  DpMatXU Ju;
  model.continuous_jacobians(model.x_eq(), model.u_eq(), J, Ju);
  const Eigen::VectorXcd ev = test::eigenvalues(J);
  std::vector<std::complex<double>> out(ev.data(), ev.data() + ev.size());
  std::sort(out.begin(), out.end(), [](auto a, auto b) { return a.real() < b.real(); });
  return out;
}

TEST(DoublePendulum, HeavyCartPolesAreTheClosedForm) {
  // With the cart immovable, two equal masses on equal rods: det(K - lambda^2 M) = 0 for the 2x2
  // pendulum reduces to s^2 - 4 s + 2 = 0 in s = lambda^2 l / g, so lambda = +-sqrt((g/l)(2 +- sqrt 2)).
  DoublePendulumParams p;
  p.M = 1e9;
  p.m1 = p.m2 = 0.25;
  p.l1 = p.l2 = 0.4;
  const Dp model(p);
  const std::vector<std::complex<double>> poles = upright_poles(model);
  const double fast = std::sqrt(p.g / p.l1 * (2.0 + std::sqrt(2.0)));
  const double slow = std::sqrt(p.g / p.l1 * (2.0 - std::sqrt(2.0)));
  const double want[6] = {-fast, -slow, 0.0, 0.0, slow, fast};
  for (int i : {0, 1, 4, 5}) {
    EXPECT_NEAR(poles[i].real(), want[i], 1e-6 * std::abs(want[i])) << i;
    EXPECT_NEAR(poles[i].imag(), 0.0, 1e-6 * std::abs(want[i])) << i;
  }
  // The cart's double zero (a Jordan block: eigenvalue solvers place it only to about sqrt(eps)).
  EXPECT_LT(std::abs(poles[2]) + std::abs(poles[3]), 1e-6);
}

TEST(DoublePendulum, UprightLinearisationIsTheLinearisedLagrangian) {
  // Near the upright at rest, L = 1/2 qdot' M0 qdot + 1/2 q' K q + const with, from the positions
  // of the masses (a = m1 + m2),
  //   M0 = [M + a, a l1, m2 l2; a l1, a l1^2, m2 l1 l2; m2 l2, m2 l1 l2, m2 l2^2],
  //   K  = diag(0, a g l1, m2 g l2)   (gravity pushes the angles away from zero),
  // so qddot = M0^-1 K q, and the continuous poles are +-sqrt of the eigenvalues of M0^-1 K.
  for (const auto& [M, m1, m2, l1, l2] : {std::array<double, 5>{0.6, 0.2, 0.2, 0.35, 0.35},
                                          std::array<double, 5>{1.5, 0.3, 0.1, 0.5, 0.25}}) {
    DoublePendulumParams p;
    p.M = M;
    p.m1 = m1;
    p.m2 = m2;
    p.l1 = l1;
    p.l2 = l2;
    const Dp model(p);
    const double a = m1 + m2, g = p.g;
    Eigen::Matrix3d M0, K;
    M0 << M + a, a * l1, m2 * l2,  //
        a * l1, a * l1 * l1, m2 * l1 * l2,  //
        m2 * l2, m2 * l1 * l2, m2 * l2 * l2;
    K = Eigen::Vector3d(0.0, a * g * l1, m2 * g * l2).asDiagonal();
    const Eigen::Matrix3d MK = M0.inverse() * K;

    DpMatXX J;
    DpMatXU Ju;
    model.continuous_jacobians(DpState::Zero(), control(0.0), J, Ju);
    EXPECT_LT((rel_err(J.bottomLeftCorner<3, 3>(), MK)), 1e-12) << "M = " << M;
    EXPECT_LT((J.bottomRightCorner<3, 3>().cwiseAbs().maxCoeff()), 1e-15);  // no velocity terms at rest
    EXPECT_LT(rel_err(Ju.tail<3>(), M0.inverse().col(0)), 1e-12);

    // M0^-1 K is similar to a symmetric positive semi-definite matrix: real eigenvalues mu >= 0.
    Eigen::VectorXd mu = test::eigenvalues(MK).real();
    std::sort(mu.data(), mu.data() + 3);
    const std::vector<std::complex<double>> poles = upright_poles(model);
    const double fast = std::sqrt(mu(2)), slow = std::sqrt(mu(1));
    EXPECT_NEAR(poles[5].real(), fast, 1e-9 * fast);
    EXPECT_NEAR(poles[4].real(), slow, 1e-9 * fast);
    EXPECT_NEAR(poles[0].real(), -fast, 1e-9 * fast);
    EXPECT_NEAR(poles[1].real(), -slow, 1e-9 * fast);
    EXPECT_LT(std::abs(mu(0)), 1e-12);
  }
}

TEST(DoublePendulum, DefaultUprightIsUnstableAsDocumented) {
  // The header motivates tau = 0.01 by the fast mode 10.3 1/s; keep the comment true.
  const Dp model;
  const double fast = upright_poles(model)[5].real();
  EXPECT_NEAR(fast, 10.3, 0.05);
  EXPECT_NEAR(model.params().tau * fast, 0.10, 0.005);
}

TEST(DoublePendulum, VanishingSecondMassIsTheCartPole) {
  // m2 -> 0 leaves the first rod a cart-pole (the second rod's reaction on it scales with m2).
  // Cart-pole state (theta, theta_dot, x, x_dot); ours (x, theta1, theta2, x_dot, theta1_dot, theta2_dot).
  const CartPoleParams cp;
  const CartPole cartpole(cp);
  DoublePendulumParams p;
  p.M = cp.M;
  p.m1 = cp.m;
  p.m2 = 1e-9;
  p.l1 = cp.l;
  p.g = cp.g;
  const Dp model(p);
  std::mt19937_64 gen(9);
  std::uniform_real_distribution<double> force(-20.0, 20.0);
  double worst = 0.0, worst_jac = 0.0;
  for (int trial = 0; trial < 500; ++trial) {
    const DpState x = random_state(gen);
    const double u = force(gen);
    const State xc(x(1), x(4), x(0), x(3));
    const State fc = cartpole.continuous(xc, u);
    const DpState f = model.continuous(x, control(u));
    const Eigen::Vector4d mine(f(1), f(4), f(0), f(3));
    worst = std::max(worst, rel_err(mine, fc));
    // The Jacobians too, in the cart-pole's coordinates (rows and columns mapped).
    MatXX Jc;
    State Juc;
    cartpole.continuous_jacobians(xc, u, Jc, Juc);
    DpMatXX J;
    DpMatXU Ju;
    model.continuous_jacobians(x, control(u), J, Ju);
    const int map[4] = {1, 4, 0, 3};  // cart-pole index -> ours
    MatXX Jmine;
    State Jumine;
    for (int r = 0; r < 4; ++r) {
      Jumine(r) = Ju(map[r], 0);
      for (int c = 0; c < 4; ++c) Jmine(r, c) = J(map[r], map[c]);
    }
    worst_jac = std::max({worst_jac, rel_err(Jmine, Jc), rel_err(Jumine, Juc)});
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(worst_jac, 1e-6);
  std::printf("cart-pole limit: xdot %.1e, Jacobians %.1e\n", worst, worst_jac);
}

TEST(DoublePendulum, HorizontalMomentumIsConservedWithoutForce) {
  // p_x = dL/dx_dot = (M + a) x_dot + a l1 c1 w1 + m2 l2 c2 w2: x is cyclic, so dp_x/dt = u.
  // Its rate along continuous(): dp_x/dt = (M + a) x_ddot + a l1 (c1 w1dot - s1 w1^2) + m2 l2 (c2 w2dot - s2 w2^2).
  const DoublePendulumParams p;
  const Dp model(p);
  const double a = p.m1 + p.m2;
  const auto momentum = [&](const DpState& x) {
    return (p.M + a) * x(3) + a * p.l1 * std::cos(x(1)) * x(4) + p.m2 * p.l2 * std::cos(x(2)) * x(5);
  };
  std::mt19937_64 gen(17);
  std::uniform_real_distribution<double> force(-20.0, 20.0);
  double worst_free = 0.0, worst_forced = 0.0, worst_def = 0.0, worst_power = 0.0;
  for (int trial = 0; trial < 500; ++trial) {
    const DpState x = random_state(gen);
    const double s1 = std::sin(x(1)), c1 = std::cos(x(1)), s2 = std::sin(x(2)), c2 = std::cos(x(2));
    const auto rate = [&](const DpState& f) {
      return (p.M + a) * f(3) + a * p.l1 * (c1 * f(4) - s1 * x(4) * x(4)) + p.m2 * p.l2 * (c2 * f(5) - s2 * x(5) * x(5));
    };
    // The scale of the terms that cancel, for a relative measure.
    const double terms = a * p.l1 * x(4) * x(4) + p.m2 * p.l2 * x(5) * x(5) + (p.M + a) * p.g;
    worst_free = std::max(worst_free, std::abs(rate(model.continuous(x, control(0.0)))) / terms);
    const double u = force(gen);
    worst_forced = std::max(worst_forced, std::abs(rate(model.continuous(x, control(u))) - u) / terms);
    // p_x is dT/dx_dot of the model's energy, and the energy's rate is the force's power u x_dot.
    const double h = 1e-5;
    const DpState e = DpState::Unit(3) * h;
    const double dE_dv = (model.energy(x + e) - model.energy(x - e)) / (2 * h);
    worst_def = std::max(worst_def, std::abs(dE_dv - momentum(x)) / std::max(1.0, std::abs(momentum(x))));
    const DpState f = model.continuous(x, control(u));
    const double t = h / std::max(1.0, f.norm());  // d/dt E(x) = grad E . xdot, as a directional difference
    const double dE_dt = (model.energy(x + t * f) - model.energy(x - t * f)) / (2 * t);
    worst_power = std::max(worst_power, std::abs(dE_dt - u * x(3)) / std::max(1.0, std::abs(u * x(3))));
  }
  EXPECT_LT(worst_free, 1e-13);
  EXPECT_LT(worst_forced, 1e-13);
  EXPECT_LT(worst_def, kFdTol);
  EXPECT_LT(worst_power, kFdTol);
  std::printf("momentum rate: %.1e (u = 0), %.1e (dp/dt - u); energy rate vs u x_dot: %.1e\n", worst_free,
              worst_forced, worst_power);
}

TEST(DoublePendulum, RejectsNonPositiveOrNonFiniteParametersByName) {
  const auto expect_named = [](DoublePendulumParams p, const std::string& name) {
    const std::string msg = test::message_of([&] { Dp model(p); });
    EXPECT_EQ(msg.rfind(name + " must be finite and > 0", 0), 0u) << name << ": '" << msg << "'";
  };
  const struct {
    const char* name;
    double DoublePendulumParams::*field;
  } fields[] = {{"M", &DoublePendulumParams::M},   {"m1", &DoublePendulumParams::m1},
                {"m2", &DoublePendulumParams::m2}, {"l1", &DoublePendulumParams::l1},
                {"l2", &DoublePendulumParams::l2}, {"g", &DoublePendulumParams::g},
                {"tau", &DoublePendulumParams::tau}};
  for (const auto& f : fields) {
    for (double bad : {0.0, -1.0, std::nan(""), HUGE_VAL, -HUGE_VAL}) {
      DoublePendulumParams p;
      p.*(f.field) = bad;
      expect_named(p, f.name);
    }
  }
  // The first bad one is named.
  DoublePendulumParams p;
  p.l1 = -1.0;
  p.m2 = 0.0;
  expect_named(p, "m2");
  p = {};
  p.integrator = static_cast<Integrator>(7);
  EXPECT_NE(test::message_of([&] { Dp model(p); }).find("integrator"), std::string::npos);
  EXPECT_NO_THROW(Dp{double_pendulum_defaults()});
  EXPECT_EQ(Dp().name(), "double_pendulum");
}

TEST(DoublePendulum, StepIsFiniteForModerateInputs) {
  std::mt19937_64 gen(23);
  std::uniform_real_distribution<double> pos(-10.0, 10.0), angle(-20.0, 20.0), vel(-10.0, 10.0), force(-50.0, 50.0);
  for (Integrator integrator : {Integrator::kEuler, Integrator::kRk4}) {
    DoublePendulumParams p;
    p.integrator = integrator;
    const Dp model(p);
    for (int trial = 0; trial < 2000; ++trial) {
      DpState x;
      x << pos(gen), angle(gen), angle(gen), vel(gen), vel(gen), vel(gen);
      const DpControl u = control(force(gen));
      DpState next;
      DpMatXX A;
      DpMatXU B;
      model.step_jacobians(x, u, next, A, B);
      ASSERT_TRUE(model.step(x, u).allFinite()) << trial;
      ASSERT_TRUE(next.allFinite() && A.allFinite() && B.allFinite()) << trial;
      ASSERT_TRUE(std::isfinite(model.energy(x))) << trial;
    }
    // The upright at rest is an equilibrium of the discrete map, exactly.
    EXPECT_EQ(model.step(model.x_eq(), model.u_eq()), model.x_eq());
  }
}

TEST(DoublePendulum, FallenLooksAtEitherAngle) {
  const Dp model;
  DpState x = DpState::Zero();
  EXPECT_FALSE(model.fallen(x, 0.5));
  x(0) = 100.0;  // the cart's position and the velocities do not count
  x.tail<3>().setConstant(50.0);
  EXPECT_FALSE(model.fallen(x, 0.5));
  x << 0.0, 0.6, 0.0, 0.0, 0.0, 0.0;
  EXPECT_TRUE(model.fallen(x, 0.5));
  EXPECT_FALSE(model.fallen(x, 0.7));
  x << 0.0, 0.0, -0.6, 0.0, 0.0, 0.0;
  EXPECT_TRUE(model.fallen(x, 0.5));
  EXPECT_TRUE(model_fallen(model, x, 0.5));  // what Monte Carlo calls finds it
}

TEST(DoublePendulum, OutputIsCartAndAnglesWithItsJacobian) {
  const Dp model;
  std::mt19937_64 gen(31);
  const Dp::MatYX C = model.output_jacobian(DpState::Zero());
  Dp::MatYX want = Dp::MatYX::Zero();
  want(0, 0) = want(1, 1) = want(2, 2) = 1.0;
  EXPECT_EQ(C, want);
  for (int trial = 0; trial < 100; ++trial) {
    const DpState x = random_state(gen);
    const Dp::Output y = model.output(x);
    EXPECT_EQ(y, Dp::Output(x(0), x(1), x(2)));
    EXPECT_EQ(model.output_jacobian(x), C);  // constant
    EXPECT_LT((y - C * x).cwiseAbs().maxCoeff(), 1e-15);
  }
}

TEST(DoublePendulum, ConceptFallbacksUseTheModel) {
  // Without step_pair, model.hpp's helpers fall back to step / step_jacobians.
  DoublePendulumParams p;
  p.integrator = Integrator::kRk4;
  const Dp model(p);
  std::mt19937_64 gen(37);
  const DpState xa = random_state(gen), xb = random_state(gen);
  const DpControl u = control(1.5);
  DpState fa, fb, next;
  DpMatXX A, Aref;
  DpMatXU B, Bref;
  model_step_pair(model, xa, xb, u, fa, fb);
  EXPECT_EQ(fa, model.step(xa, u));
  EXPECT_EQ(fb, model.step(xb, u));
  model_step_pair_jacobians(model, xa, xb, u, fa, fb, A, B);
  model.step_jacobians(xb, u, next, Aref, Bref);
  EXPECT_EQ(fa, model.step(xa, u));
  EXPECT_EQ(fb, next);
  EXPECT_EQ(A, Aref);
  EXPECT_EQ(B, Bref);
  EXPECT_FALSE(model_has_curvature(model));
}

}  // namespace
}  // namespace sasc
