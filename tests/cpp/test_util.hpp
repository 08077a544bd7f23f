#pragma once
// Shared test helpers: random states, central finite differences.

#include <Eigen/Core>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>

#include "sasc/cartpole.hpp"

namespace sasc::test {

/// The eigenvalues of a square matrix (Eigen's EigenSolver), and of a symmetric one in increasing
/// order (SelfAdjointEigenSolver). Compiled once, in test_util.cpp, for every test that needs them:
/// instantiated for each fixed size in each test file, the solvers were a third of its build.
Eigen::VectorXcd eigenvalues(const Eigen::MatrixXd& A);
Eigen::VectorXd symmetric_eigenvalues(const Eigen::MatrixXd& A);

/// A random state with |theta| <= pi, velocities in [-3, 3], position in [-2, 2].
inline State random_state(std::mt19937_64& gen) {
  std::uniform_real_distribution<double> angle(-3.14, 3.14), vel(-3.0, 3.0), pos(-2.0, 2.0);
  return State(angle(gen), vel(gen), pos(gen), vel(gen));
}

/// Central differences of the discrete map with step h.
inline void fd_jacobians(const CartPole& model, const State& x, double u, double h, MatXX& A, State& B) {
  for (int j = 0; j < kNx; ++j) {
    State e = State::Zero();
    e(j) = h;
    A.col(j) = (model.step(x + e, u) - model.step(x - e, u)) / (2 * h);
  }
  B = (model.step(x, u + h) - model.step(x, u - h)) / (2 * h);
}

/// The std::invalid_argument message, "" when nothing was thrown; any other exception fails the test.
inline std::string message_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

/// max |a - b| / max(1, |b|) over the entries.
template <class M1, class M2>
double rel_err(const M1& a, const M2& b) {
  return ((a - b).array().abs() / b.array().abs().max(1.0)).maxCoeff();
}

}  // namespace sasc::test
