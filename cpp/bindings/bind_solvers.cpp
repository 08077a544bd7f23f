// What the solvers' bindings share (the history, the gains, the choices) and the DARE on given
// matrices; the solvers themselves are bound per model by bind_plant.hpp.

#include <pybind11/stl.h>

#include <iterator>

#include "bind_plant.hpp"
#include "convert.hpp"
#include "sasc/cartpole.hpp"
#include "sasc/lqr.hpp"
#include "sasc/sasc.hpp"

namespace sasc::bind {

py::dict history_dict(const std::vector<IterationRecord>& h) {
  const auto n = static_cast<py::ssize_t>(h.size());
  py::array_t<double> cost(n), grad(n), dx(n), du(n), dv(n), a1(n), a2(n), mse(n);
  py::array_t<int> mixing(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    cost.mutable_data()[i] = h[i].cost;
    grad.mutable_data()[i] = h[i].grad_norm;
    dx.mutable_data()[i] = h[i].dx;
    du.mutable_data()[i] = h[i].du;
    dv.mutable_data()[i] = h[i].dv;
    a1.mutable_data()[i] = h[i].a1;
    a2.mutable_data()[i] = h[i].a2;
    mse.mutable_data()[i] = h[i].mse;
    mixing.mutable_data()[i] = h[i].mixing;
  }
  py::dict d;
  d["cost"] = cost;
  d["grad_norm"] = grad;
  d["dx"] = dx;
  d["du"] = du;
  d["dv"] = dv;
  d["a1"] = a1;
  d["a2"] = a2;
  d["mse"] = mse;
  d["mixing"] = mixing;
  return d;
}

void bind_solvers(py::module_& m) {

  m.def(
      "solve_dare",
      [](const py::object& A, const py::object& B, const py::object& Q, double r) {
        const LqrSolution<CartPole> sol = solve_dare<CartPole>(
            as_matrix(A, "A", 4, 4), as_matrix(B, "B", 4, 1), as_matrix(Q, "Q", 4, 4), CartPole::MatUU::Constant(r));
        py::dict d;
        d["P"] = to_array(Eigen::MatrixXd(sol.P));
        d["K"] = to_array(Eigen::VectorXd(sol.K.transpose()));
        d["iterations"] = sol.iterations;
        d["converged"] = sol.converged;
        return d;
      },
      py::arg("A"), py::arg("B"), py::arg("Q"), py::arg("r"),
      "DARE for x+ = Ax + Bu with stage cost 0.5 x'Qx + 0.5 r u^2: dict of P (4, 4), K (4,) (u = -K x), "
      "iterations, converged.");

}

}  // namespace sasc::bind
