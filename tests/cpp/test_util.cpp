// The test helpers that are compiled once (test_util.hpp).
#include "test_util.hpp"

#include <Eigen/Eigenvalues>

namespace sasc::test {

Eigen::VectorXcd eigenvalues(const Eigen::MatrixXd& A) { return Eigen::EigenSolver<Eigen::MatrixXd>(A, false).eigenvalues(); }

Eigen::VectorXd symmetric_eigenvalues(const Eigen::MatrixXd& A) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(A, Eigen::EigenvaluesOnly).eigenvalues();
}

}  // namespace sasc::test
