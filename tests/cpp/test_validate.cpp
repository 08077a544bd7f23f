#include <gtest/gtest.h>

#include <functional>
#include <stdexcept>

#include "sasc/validate.hpp"
#include "test_util.hpp"

namespace sasc {
namespace {

using test::message_of;

TEST(Validate, CovarianceChecks) {
  Eigen::MatrixXd I = Eigen::MatrixXd::Identity(3, 3);
  EXPECT_EQ(message_of([&] { require_covariance("P", I, 3, true); }), "");
  EXPECT_NE(message_of([&] { require_covariance("P", I, 4, true); }).find("P has the wrong shape: expected (4, 4), got (3, 3)"),
            std::string::npos);
  Eigen::MatrixXd asym = I;
  asym(0, 1) = 0.5;
  EXPECT_NE(message_of([&] { require_covariance("P", asym, 3, false); }).find("P must be symmetric"), std::string::npos);
  Eigen::MatrixXd singular = I;
  singular(2, 2) = 0.0;
  EXPECT_EQ(message_of([&] { require_covariance("P", singular, 3, false); }), "");
  EXPECT_NE(message_of([&] { require_covariance("P", singular, 3, true); }).find("positive definite"), std::string::npos);
  Eigen::MatrixXd indefinite = I;
  indefinite(1, 1) = -1e-3;
  EXPECT_NE(message_of([&] { require_covariance("P", indefinite, 3, false); }).find("positive semi-definite"),
            std::string::npos);
  Eigen::MatrixXd nan = I;
  nan(0, 0) = NAN;
  EXPECT_NE(message_of([&] { require_covariance("P", nan, 3, false); }).find("P must be finite"), std::string::npos);
}

TEST(Validate, Scalars) {
  EXPECT_NE(message_of([] { require_positive("tau", 0.0); }).find("tau must be finite and > 0"), std::string::npos);
  EXPECT_NE(message_of([] { require_nonnegative("A", -1.0); }).find("A must be finite and >= 0"), std::string::npos);
  EXPECT_EQ(message_of([] { require_nonnegative("A", 0.0); }), "");
  EXPECT_NE(message_of([] { require_finite("u", INFINITY); }).find("u must be finite"), std::string::npos);
}

TEST(Validate, RangesAndCaps) {
  EXPECT_EQ(message_of([] { require_horizon("N", 0); }), "N must be >= 1, got 0");
  EXPECT_EQ(message_of([] { require_horizon("N", 1); }), "");
  EXPECT_EQ(message_of([] { require_horizon("N", kMaxHorizon); }), "");
  EXPECT_NE(message_of([] { require_horizon("N", kMaxHorizon + 1); }).find("N must be <= 1000000"), std::string::npos);
  EXPECT_EQ(message_of([] { require_iterations("max_iter", 0); }), "max_iter must be >= 1, got 0");
  EXPECT_EQ(message_of([] { require_iterations("max_iter", kMaxIterations + 1); }), "max_iter must be <= 1000000, got 1000001");
  Eigen::Vector2d y(1.0, -3e10);
  EXPECT_NE(message_of([&] { require_bounded("y", y, 1e10); }).find("y must have entries of magnitude <= 10000000000"),
            std::string::npos);
  y(1) = NAN;
  EXPECT_NE(message_of([&] { require_bounded("y", y, 1e10); }).find("y must be finite"), std::string::npos);
}

}  // namespace
}  // namespace sasc
