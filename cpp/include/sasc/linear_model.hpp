#pragma once
/// \file linear_model.hpp
/// A linear discrete model x(k+1) = A x(k) + B u(k), with the same interface as CartPole; used for
/// closed-form checks (Kalman filter, linear-Gaussian expected cost) and for linearised studies.

#include "sasc/cartpole.hpp"
#include "sasc/types.hpp"

namespace sasc {

class LinearModel {
 public:
  /// Throws std::invalid_argument unless A and B are finite.
  LinearModel(const MatXX& A, const State& B);
  /// The linearisation of `model`'s discrete map at (x, u).
  static LinearModel linearize(const CartPole& model, const State& x, double u);

  State step(const State& x, double u) const noexcept { return A_ * x + B_ * u; }
  void step_jacobians(const State& x, double u, State& next, MatXX& A, State& B) const noexcept {
    next = step(x, u);
    A = A_;
    B = B_;
  }
  /// Two steps under the same control (the plant and the prediction), as CartPole::step_pair.
  void step_pair(const State& xa, const State& xb, double u, State& fa, State& fb) const noexcept {
    const State a = step(xa, u), b = step(xb, u);
    fa = a;
    fb = b;
  }
  const MatXX& A() const noexcept { return A_; }
  const State& B() const noexcept { return B_; }

 private:
  MatXX A_;
  State B_;
};

}  // namespace sasc
