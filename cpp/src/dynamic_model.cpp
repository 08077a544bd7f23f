#include "sasc/dynamic_model.hpp"

#include <memory>
#include <sstream>

#include "sasc/stop.hpp"
#include "sasc/validate.hpp"

namespace sasc {

namespace {

std::string size_str(Eigen::Index rows, Eigen::Index cols) {
  return "(" + std::to_string(rows) + ", " + std::to_string(cols) + ")";
}

/// A function's result of the wrong size is the model's fault, not the caller's.
template <class Mat>
void require_result(const char* fn, const char* what, const Mat& m, Eigen::Index rows, Eigen::Index cols) {
  if (m.rows() == rows && m.cols() == cols) return;
  throw ModelError(std::string(fn) + " must give " + what + " of size " + size_str(rows, cols) + ", got " +
                   size_str(m.rows(), m.cols()));
}

}  // namespace

DynamicModel::DynamicModel(long long nx, long long nu, long long ny, Functions functions, std::string name,
                           std::optional<std::pair<State, Control>> equilibrium)
    : fns_(std::move(functions)), name_(std::move(name)) {
  require_in_range("nx", nx, 1, kMaxModelSize);
  require_in_range("nu", nu, 1, kMaxModelSize);
  require_in_range("ny", ny, 1, kMaxModelSize);
  nx_ = static_cast<int>(nx);
  nu_ = static_cast<int>(nu);
  ny_ = static_cast<int>(ny);
  if (!fns_.f) throw std::invalid_argument("f must be given (the step function f(x, u) -> x_next)");
  if (!fns_.h) throw std::invalid_argument("h must be given (the output function h(x) -> y)");
  if (name_.empty()) throw std::invalid_argument("name must not be empty");
  if (!equilibrium) {
    x_eq_ = State::Zero(nx_);
    u_eq_ = Control::Zero(nu_);
    return;
  }
  auto& [x_eq, u_eq] = *equilibrium;
  if (x_eq.size() != nx_)
    throw std::invalid_argument("equilibrium: x_eq must have nx = " + std::to_string(nx_) + " entries, got " +
                                std::to_string(x_eq.size()));
  if (u_eq.size() != nu_)
    throw std::invalid_argument("equilibrium: u_eq must have nu = " + std::to_string(nu_) + " entries, got " +
                                std::to_string(u_eq.size()));
  require_finite("equilibrium: x_eq", x_eq);
  require_finite("equilibrium: u_eq", u_eq);
  x_eq_ = std::move(x_eq);
  u_eq_ = std::move(u_eq);
  const State next = step(x_eq_, u_eq_);
  if (!next.allFinite())
    throw ModelError("equilibrium: f(x_eq, u_eq) is not finite, so (x_eq, u_eq) is not an equilibrium");
  const double gap = (next - x_eq_).lpNorm<Eigen::Infinity>();
  const double tol = kEquilibriumTolerance * (1.0 + x_eq_.lpNorm<Eigen::Infinity>());
  if (!(gap <= tol))
    throw std::invalid_argument("equilibrium: (x_eq, u_eq) is not an equilibrium: |f(x_eq, u_eq) - x_eq|_inf = " +
                                format_exact(gap) + " > " + format_exact(tol) + " (1e-8 (1 + |x_eq|_inf))");
  has_equilibrium_ = true;
}

DynamicModel DynamicModel::linear(const MatXX& A, const MatXU& B, const MatYX& C, std::string name) {
  if (A.rows() != A.cols())
    throw std::invalid_argument("A must be square (nx, nx), got " + size_str(A.rows(), A.cols()));
  if (B.rows() != A.rows())
    throw std::invalid_argument("B must have nx = " + std::to_string(A.rows()) + " rows (A is " +
                                size_str(A.rows(), A.cols()) + "), got " + size_str(B.rows(), B.cols()));
  if (C.cols() != A.rows())
    throw std::invalid_argument("C must have nx = " + std::to_string(A.rows()) + " columns (A is " +
                                size_str(A.rows(), A.cols()) + "), got " + size_str(C.rows(), C.cols()));
  // Sizes first (0 x 0 included), so that the message names the matrix, not nx.
  require_in_range("A: nx (its rows)", A.rows(), 1, kMaxModelSize);
  require_in_range("B: nu (its columns)", B.cols(), 1, kMaxModelSize);
  require_in_range("C: ny (its rows)", C.rows(), 1, kMaxModelSize);
  require_finite("A", A);
  require_finite("B", B);
  require_finite("C", C);
  struct Matrices {
    MatXX A;
    MatXU B;
    MatYX C;
  };
  // One copy shared by the functions and by every copy of the model.
  const auto m = std::make_shared<const Matrices>(Matrices{A, B, C});
  Functions fns;
  fns.f = [m](const State& x, const Control& u, State& next) {
    next.noalias() = m->A * x;  // the outputs never alias the inputs
    next.noalias() += m->B * u;
  };
  fns.jacobians = [m](const State&, const Control&, MatXX& A_out, MatXU& B_out) {
    A_out = m->A;
    B_out = m->B;
  };
  fns.h = [m](const State& x, Output& y) { y.noalias() = m->C * x; };
  fns.output_jacobian = [m](const State&, MatYX& C_out) { C_out = m->C; };
  DynamicModel model(A.rows(), B.cols(), C.rows(), std::move(fns), std::move(name));
  model.linear_output_ = true;
  model.has_equilibrium_ = true;  // f(0, 0) = 0
  return model;
}

void DynamicModel::require_sizes(const State& x, const Control* u) const {
  if (x.size() != nx_)
    throw std::invalid_argument(name_ + ": x must have nx = " + std::to_string(nx_) + " entries, got " +
                                std::to_string(x.size()));
  if (u && u->size() != nu_)
    throw std::invalid_argument(name_ + ": u must have nu = " + std::to_string(nu_) + " entries, got " +
                                std::to_string(u->size()));
}

void DynamicModel::eval_f(const State& x, const Control& u, State& next) const {
  next.resize(nx_);
  throw_if_run_stopped();
  fns_.f(x, u, next);
  require_result("f(x, u)", "x_next", next, nx_, 1);
}

void DynamicModel::eval_h(const State& x, Output& y) const {
  y.resize(ny_);
  throw_if_run_stopped();
  fns_.h(x, y);
  require_result("h(x)", "y", y, ny_, 1);
}

DynamicModel::State DynamicModel::step(const State& x, const Control& u) const {
  require_sizes(x, &u);
  State next(nx_);
  eval_f(x, u, next);
  return next;
}

void DynamicModel::step_jacobians(const State& x, const Control& u, State& next, MatXX& A, MatXU& B) const {
  require_sizes(x, &u);
  A.resize(nx_, nx_);
  B.resize(nx_, nu_);
  if (fns_.jacobians) {
    throw_if_run_stopped();
    fns_.jacobians(x, u, A, B);
    require_result("jacobians(x, u)", "A", A, nx_, nx_);
    require_result("jacobians(x, u)", "B", B, nx_, nu_);
  } else {
    numeric_jacobians([this](const State& xs, const Control& us, State& out) { eval_f(xs, us, out); }, x, u, A, B);
  }
  // After the Jacobians, which read x: `next` may be x itself (the functions never see aliases).
  if (&next == &x) {
    State tmp(nx_);
    eval_f(x, u, tmp);
    next.swap(tmp);
  } else {
    eval_f(x, u, next);
  }
}

DynamicModel::Output DynamicModel::output(const State& x) const {
  require_sizes(x, nullptr);
  Output y(ny_);
  eval_h(x, y);
  return y;
}

DynamicModel::MatYX DynamicModel::output_jacobian(const State& x) const {
  require_sizes(x, nullptr);
  MatYX C(ny_, nx_);
  if (fns_.output_jacobian) {
    throw_if_run_stopped();
    fns_.output_jacobian(x, C);
    require_result("output_jacobian(x)", "C", C, ny_, nx_);
  } else {
    numeric_output_jacobian([this](const State& xs, Output& y) { eval_h(xs, y); }, x, C);
  }
  return C;
}

}  // namespace sasc
