#pragma once
/// \file validate.hpp
/// Checks at the core's boundary. Each throws std::invalid_argument naming the parameter, which
/// pybind11 turns into ValueError.

#include <Eigen/Core>
#include <string>

namespace sasc {

/// Largest horizon N accepted. The SASC solver holds about 1 kB per time step, so the cap is about
/// 1 GB; a larger N is refused before anything is allocated.
inline constexpr long long kMaxHorizon = 1000000;
/// Largest iteration cap accepted (the per-iteration history is reserved up front, 64 bytes each).
inline constexpr long long kMaxIterations = 1000000;

/// Throws unless lo <= value <= hi ("N must be >= 1, got 0").
void require_in_range(const std::string& name, long long value, long long lo, long long hi);
/// Throws unless 1 <= N <= kMaxHorizon.
void require_horizon(const std::string& name, long long N);
/// Throws unless 1 <= n <= kMaxIterations.
void require_iterations(const std::string& name, long long n);
/// Throws unless `value` is finite and > 0.
void require_positive(const std::string& name, double value);
/// Throws unless `value` is finite and >= 0.
void require_nonnegative(const std::string& name, double value);
/// Throws unless `value` is finite.
void require_finite(const std::string& name, double value);
/// Throws unless every entry of `a` is finite.
void require_finite(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a);
/// Throws unless every entry of `a` is finite with magnitude <= limit.
void require_bounded(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, double limit);
/// Throws unless `a` has the given shape ("wrong shape: expected (r, c), got (r', c')").
void require_shape(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index rows,
                   Eigen::Index cols);
/// Throws unless `a` is square of size n, finite, symmetric (relative 1e-10) and positive
/// semi-definite, or positive definite when `definite` is true.
void require_covariance(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index n,
                        bool definite);

}  // namespace sasc
