#include "sasc/linear_model.hpp"

#include "sasc/validate.hpp"

namespace sasc {

LinearModel::LinearModel(const MatXX& A, const State& B) : A_(A), B_(B) {
  require_finite("A", A_);
  require_finite("B", B_);
}

LinearModel LinearModel::linearize(const CartPole& model, const State& x, double u) {
  State next, B;
  MatXX A;
  model.step_jacobians(x, u, next, A, B);
  return LinearModel(A, B);
}

}  // namespace sasc
