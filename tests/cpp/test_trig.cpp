// sin_cos against libm: the inline kernel the cart-pole model uses instead of std::sin/std::cos.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "sasc/trig.hpp"

namespace {

/// Largest |sin_cos - libm| over n points uniform on [-scale, scale], for sin and cos together.
double max_error(double scale, int n, std::uint64_t seed) {
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> dist(-scale, scale);
  double err = 0.0;
  for (int i = 0; i < n; ++i) {
    const double x = dist(gen);
    double s, c;
    sasc::sin_cos(x, s, c);
    err = std::max({err, std::abs(s - std::sin(x)), std::abs(c - std::cos(x))});
  }
  return err;
}

}  // namespace

TEST(SinCos, MatchesLibmToTwoUlpsOfOneOnEveryScale) {
  // The pendulum's angles, a spinning pendulum's, and up to the fast-path limit.
  for (double scale : {0.1, 1.0, 4.0, 100.0, 1e4, sasc::kSinCosFastLimit}) EXPECT_LE(max_error(scale, 200000, 7), 2.3e-16) << scale;
}

TEST(SinCos, ExactAtZero) {
  // (The sign of sin(-0.0) is not kept: it returns +0.0.)
  for (double x : {0.0, -0.0}) {
    double s, c;
    sasc::sin_cos(x, s, c);
    EXPECT_EQ(s, 0.0);
    EXPECT_EQ(c, 1.0);
  }
}

TEST(SinCos, QuadrantBoundariesAndMultiplesOfHalfPi) {
  // Around each multiple of pi/2 up to 1000 of them, where the reduction picks the quadrant.
  for (int n = -1000; n <= 1000; ++n) {
    for (double off : {-1e-9, 0.0, 1e-9}) {
      const double x = n * 1.5707963267948966 + off;
      double s, c;
      sasc::sin_cos(x, s, c);
      EXPECT_NEAR(s, std::sin(x), 2.3e-16) << x;
      EXPECT_NEAR(c, std::cos(x), 2.3e-16) << x;
    }
  }
}

TEST(SinCos, LargeAndNonFiniteArgumentsGoToLibm) {
  for (double x : {1e5 + 1.0, -3e7, 1e300}) {
    double s, c;
    sasc::sin_cos(x, s, c);
    EXPECT_EQ(s, std::sin(x));
    EXPECT_EQ(c, std::cos(x));
  }
  double s, c;
  sasc::sin_cos(std::numeric_limits<double>::quiet_NaN(), s, c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
  sasc::sin_cos(std::numeric_limits<double>::infinity(), s, c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
}

TEST(SinCos, TwoLaneVersionEqualsTheScalarOneBitForBit) {
  std::mt19937_64 gen(3);
  std::uniform_real_distribution<double> dist(-50.0, 50.0);
  for (int i = 0; i < 100000; ++i) {
    const Eigen::Array2d x(dist(gen), i % 1000 == 0 ? 2e5 : dist(gen));
    Eigen::Array2d s, c;
    sasc::sin_cos(x, s, c);
    for (int lane = 0; lane < 2; ++lane) {
      double s1, c1;
      sasc::sin_cos(x(lane), s1, c1);
      ASSERT_EQ(s(lane), s1) << x(lane);
      ASSERT_EQ(c(lane), c1) << x(lane);
    }
  }
}
