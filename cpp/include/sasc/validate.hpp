#pragma once
/// \file validate.hpp
/// Checks at the core's boundary. Each throws std::invalid_argument naming the parameter, which
/// pybind11 turns into ValueError.

#include <Eigen/Core>
#include <string>

namespace sasc {

/// Throws unless `value` is finite and > 0.
void require_positive(const std::string& name, double value);
/// Throws unless `value` is finite and >= 0.
void require_nonnegative(const std::string& name, double value);
/// Throws unless `value` is finite.
void require_finite(const std::string& name, double value);
/// Throws unless every entry of `a` is finite.
void require_finite(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a);
/// Throws unless `a` has the given shape ("wrong shape: expected (r, c), got (r', c')").
void require_shape(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index rows,
                   Eigen::Index cols);
/// Throws unless `a` is square of size n, finite, symmetric (relative 1e-10) and positive
/// semi-definite, or positive definite when `definite` is true.
void require_covariance(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index n,
                        bool definite);

}  // namespace sasc
