#include "sasc/validate.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "sasc/noise.hpp"  // detail::sqrt_factor

namespace sasc {

namespace {
[[noreturn]] void fail(const std::string& name, const std::string& what) {
  throw std::invalid_argument(name + " " + what);
}
std::string show(double v) { return format_exact(v); }
}  // namespace

std::string format_exact(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

void require_in_range(const std::string& name, long long value, long long lo, long long hi) {
  if (value < lo) fail_range(name, std::to_string(value), false, lo, hi);
  if (value > hi) fail_range(name, std::to_string(value), true, lo, hi);
}

void fail_range(const std::string& name, const std::string& shown, bool above, long long lo, long long hi) {
  fail(name, (above ? "must be <= " + std::to_string(hi) : "must be >= " + std::to_string(lo)) + ", got " + shown);
}

void IntRange::require(long long value) const { require_in_range(name, value, lo, hi); }

std::string choice_error(const std::string& what, const char* const* names, std::size_t n, const std::string& shown) {
  std::string choices;
  for (std::size_t i = 0; i < n; ++i) choices += std::string(i ? ", '" : "'") + names[i] + "'";
  return what + " must be one of " + choices + ", got " + shown;
}

std::size_t choice_index(const std::string& what, const char* const* names, std::size_t n, const std::string& name) {
  for (std::size_t i = 0; i < n; ++i)
    if (name == names[i]) return i;
  throw std::invalid_argument(choice_error(what, names, n, "'" + name + "'"));
}

void require_horizon(const std::string& name, long long N) {
  if (N > kMaxHorizon)
    fail(name, "must be <= " + std::to_string(kMaxHorizon) + " (the solvers hold about 1 kB per time step), got " +
                   std::to_string(N));
  require_in_range(name, N, 1, kMaxHorizon);
}

void require_iterations(const std::string& name, long long n) { require_in_range(name, n, 1, kMaxIterations); }

void require_positive(const std::string& name, double value) {
  if (!std::isfinite(value) || !(value > 0.0)) fail(name, "must be finite and > 0, got " + show(value));
}

void require_nonnegative(const std::string& name, double value) {
  if (!std::isfinite(value) || value < 0.0) fail(name, "must be finite and >= 0, got " + show(value));
}

void require_finite(const std::string& name, double value) {
  if (!std::isfinite(value)) fail(name, "must be finite, got " + show(value));
}

void require_finite(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a) {
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (!std::isfinite(a(i, j)))
        fail(name, "must be finite, got " + show(a(i, j)) + " at index (" + std::to_string(i) + ", " +
                       std::to_string(j) + ")");
}

void require_bounded(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, double limit) {
  require_finite(name, a);
  for (Eigen::Index j = 0; j < a.cols(); ++j)
    for (Eigen::Index i = 0; i < a.rows(); ++i)
      if (std::abs(a(i, j)) > limit)
        fail(name, "must have entries of magnitude <= " + show(limit) + ", got " + show(a(i, j)) + " at index (" +
                       std::to_string(i) + ", " + std::to_string(j) + ")");
}

void require_shape(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index rows,
                   Eigen::Index cols) {
  if (a.rows() != rows || a.cols() != cols)
    fail(name, "has the wrong shape: expected (" + std::to_string(rows) + ", " + std::to_string(cols) + "), got (" +
                   std::to_string(a.rows()) + ", " + std::to_string(a.cols()) + ")");
}

void require_covariance(const std::string& name, const Eigen::Ref<const Eigen::MatrixXd>& a, Eigen::Index n,
                        bool definite) {
  require_shape(name, a, n, n);
  require_finite(name, a);
  const double scale = a.cwiseAbs().maxCoeff();
  if ((a - a.transpose()).cwiseAbs().maxCoeff() > 1e-10 * scale) fail(name, "must be symmetric");
  const Eigen::MatrixXd sym = 0.5 * (a + a.transpose());
  const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(sym, Eigen::EigenvaluesOnly).eigenvalues();
  if (!ev.allFinite()) fail(name, "has eigenvalues that are not finite in double precision");
  const double tol = 1e-12 * scale;
  if (definite) {
    if (!(ev.minCoeff() > tol)) fail(name, "must be positive definite, smallest eigenvalue " + show(ev.minCoeff()));
  } else if (ev.minCoeff() < -tol) {
    fail(name, "must be positive semi-definite, smallest eigenvalue " + show(ev.minCoeff()));
  }
}

namespace detail {

// Declared in noise.hpp; here, so that it shares require_covariance's eigen-solver (the same
// instantiation, SelfAdjointEigenSolver<MatrixXd>::compute<MatrixXd>) instead of compiling another.
Eigen::MatrixXd sqrt_factor(const Eigen::MatrixXd& S) {
  const Eigen::MatrixXd sym = 0.5 * (S + S.transpose());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(sym);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
}

}  // namespace detail

}  // namespace sasc
