#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "sasc/cartpole.hpp"
#include "sasc/noise.hpp"

namespace sasc {
namespace {

TEST(Rng, SameSeedSameStreamDifferentSeedDifferent) {
  Rng a(123), b(123), c(124);
  bool all_same = true, any_diff = false;
  for (int i = 0; i < 100; ++i) {
    const double x = a.normal(), y = b.normal(), z = c.normal();
    all_same = all_same && (x == y);
    any_diff = any_diff || (x != z);
  }
  EXPECT_TRUE(all_same);
  EXPECT_TRUE(any_diff);
}

TEST(Rng, NormalHasUnitVarianceAndZeroMean) {
  Rng rng(5);
  const int n = 400000;
  double s = 0, s2 = 0;
  for (int i = 0; i < n; ++i) {
    const double z = rng.normal();
    s += z;
    s2 += z * z;
  }
  // Standard errors: mean 1/sqrt(n) = 0.0016, variance sqrt(2/n) = 0.0022; allow 5 of each.
  EXPECT_NEAR(s / n, 0.0, 5 / std::sqrt(double(n)));
  EXPECT_NEAR(s2 / n, 1.0, 5 * std::sqrt(2.0 / n));
}

TEST(NoiseModel, SampleCovariancesMatch) {
  NoiseParams<CartPole> p;
  p.Q_w << 4, 1, 0, 0, 1, 2, 0.5, 0, 0, 0.5, 1, 0, 0, 0, 0, 0;  // singular: PSD only
  p.R_eta << 2, -0.5, -0.5, 1;
  const NoiseModel<CartPole> noise(p, kNx, kNy);
  Rng rng(9);
  const int n = 200000;
  MatXX Sw = MatXX::Zero();
  MatYY Se = MatYY::Zero();
  for (int i = 0; i < n; ++i) {
    const State w = noise.sample_w(rng);
    const Output e = noise.sample_eta(rng);
    Sw += w * w.transpose();
    Se += e * e.transpose();
  }
  Sw /= n;
  Se /= n;
  // Entry (i, j) of a sample covariance has standard deviation sqrt((S_ii S_jj + S_ij^2) / n) <= 4 * 4.5 / sqrt(n)
  // here; 5 standard deviations of the largest.
  const double tol_w = 5 * std::sqrt((4.0 * 4.0 + 4.0 * 4.0) / n);
  const double tol_e = 5 * std::sqrt((2.0 * 2.0 + 2.0 * 2.0) / n);
  EXPECT_LT((Sw - p.Q_w).cwiseAbs().maxCoeff(), tol_w);
  EXPECT_LT((Se - p.R_eta).cwiseAbs().maxCoeff(), tol_e);
  EXPECT_NEAR(Sw(3, 3), 0.0, 1e-20);  // the null direction gets no noise
}

TEST(NoiseModel, RejectsBadCovariances) {
  NoiseParams<CartPole> p;
  p.M0(0, 0) = 0.0;  // M0 is inverted: must be definite
  EXPECT_THROW((NoiseModel<CartPole>{p, kNx, kNy}), std::invalid_argument);
  p = {};
  p.R_eta(0, 1) = 1.0;  // asymmetric
  EXPECT_THROW((NoiseModel<CartPole>{p, kNx, kNy}), std::invalid_argument);
  p = {};
  p.Q_w(2, 2) = -1.0;
  EXPECT_THROW((NoiseModel<CartPole>{p, kNx, kNy}), std::invalid_argument);
  p = {};
  p.G(1, 1) = NAN;
  EXPECT_THROW((NoiseModel<CartPole>{p, kNx, kNy}), std::invalid_argument);
}

TEST(Simulate, SameSeedBitIdenticalAndNoiseFreeIsDeterministicModel) {
  const CartPole model{CartPoleParams{}};
  const NoiseModel<CartPole> noise{NoiseParams<CartPole>{}, kNx, kNy};
  const int N = 100;
  const State x0bar(0.01, 0, -1, 0);
  Eigen::VectorXd u = Eigen::VectorXd::Constant(N, 0.3);
  auto run = [&](std::uint64_t seed, Trajectory<State>& x, Trajectory<Output>& y) {
    NoiseDraw<CartPole> d;
    d.resize(N, kNx, kNy);
    Rng rng(seed);
    d.draw(noise, x0bar, true, rng);
    simulate(model, noise.params().G, d, u, x, y);
  };
  Trajectory<State> x1, x2, x3;
  Trajectory<Output> y1, y2, y3;
  run(1, x1, y1);
  run(1, x2, y2);
  run(2, x3, y3);
  for (int k = 0; k <= N; ++k) {
    ASSERT_EQ(x1[k], x2[k]);
    ASSERT_EQ(y1[k], y2[k]);
  }
  EXPECT_NE(x1[N], x3[N]);

  NoiseDraw<CartPole> clean;
  clean.resize(N, kNx, kNy);
  clean.clear(x0bar);
  simulate(model, noise.params().G, clean, u, x1, y1);
  State x = x0bar;
  for (int k = 0; k < N; ++k) x = model.step(x, u(k));
  EXPECT_EQ(x1[N], x);
  EXPECT_EQ(y1[N], CartPole::output(x));
}

}  // namespace
}  // namespace sasc

namespace sasc {
namespace {

TEST(Rng, NormalTailsAndKurtosisMatchTheGaussian) {
  // The ziggurat's slow paths (wedges and the tail beyond 3.4426) must give Gaussian tails too.
  Rng rng(77);
  const int n = 2000000;
  long beyond_2 = 0, beyond_tail = 0;
  double m4 = 0.0;
  for (int i = 0; i < n; ++i) {
    const double z = rng.normal();
    beyond_2 += std::abs(z) > 2.0;
    beyond_tail += std::abs(z) > 3.442619855899;
    m4 += z * z * z * z;
  }
  const double p2 = std::erfc(2.0 / std::sqrt(2.0)), pt = std::erfc(3.442619855899 / std::sqrt(2.0));
  EXPECT_NEAR(double(beyond_2) / n, p2, 5 * std::sqrt(p2 / n));
  EXPECT_NEAR(double(beyond_tail) / n, pt, 5 * std::sqrt(pt / n));
  EXPECT_NEAR(m4 / n, 3.0, 5 * std::sqrt(96.0 / n));  // Var(z^4) = 105 - 9 = 96
}

}  // namespace
}  // namespace sasc
