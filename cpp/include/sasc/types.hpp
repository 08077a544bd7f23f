#pragma once
/// \file types.hpp
/// Fixed-size Eigen aliases for the cart-pole's dimensions, used everywhere in the core.

#include <Eigen/Core>
#include <functional>
#include <vector>

/// For the few small functions of the hot loops that GCC leaves out of line even with link-time
/// optimisation (the model evaluation, sin_cos); the profile showed the calls themselves.
#if defined(__GNUC__) || defined(__clang__)
#define SASC_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define SASC_ALWAYS_INLINE inline
#endif

namespace sasc {

/// State dimension: x = (theta, theta_dot, x_cart, x_cart_dot), paper eq. (13).
inline constexpr int kNx = 4;
/// Output dimension: y = (theta, x_cart), paper eq. (20).
inline constexpr int kNy = 2;

using State = Eigen::Matrix<double, kNx, 1>;
using Output = Eigen::Matrix<double, kNy, 1>;
using MatXX = Eigen::Matrix<double, kNx, kNx>;
using MatYY = Eigen::Matrix<double, kNy, kNy>;
using MatYX = Eigen::Matrix<double, kNy, kNx>;
using RowX = Eigen::Matrix<double, 1, kNx>;

/// Aligned std::vector for fixed-size Eigen members (one entry per time step).
template <class T>
using Trajectory = std::vector<T, Eigen::aligned_allocator<T>>;

/// Polled by the solvers once per iteration; returning true stops the solve with status
/// "interrupted" (the Python bindings poll Python's signal handlers here, so Ctrl-C works).
using InterruptCheck = std::function<bool()>;

}  // namespace sasc
