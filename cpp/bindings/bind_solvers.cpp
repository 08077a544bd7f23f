// What the solvers' bindings share (the history, the gains, the choices) and the DARE on given
// matrices; the solvers themselves are bound per model by bind_plant.hpp.

#include <pybind11/stl.h>

#include <iterator>

#include "bind_plant.hpp"
#include "convert.hpp"
#include "sasc/dynamic_model.hpp"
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
      [](const py::object& A, const py::object& B, const py::object& Q, const py::object& r) {
        // Any sizes: the run-time-sized model's types. B (n,) is one input.
        const Array a = as_array(A, "A");
        if (a.ndim() != 2 || a.shape(0) != a.shape(1))
          throw std::invalid_argument("A must be a square matrix (n, n), got shape " + shape_str(a));
        const int n = static_cast<int>(a.shape(0));
        const Array b = as_array(B, "B");
        const int nu = b.ndim() == 2 ? static_cast<int>(b.shape(1)) : 1;
        const Eigen::MatrixXd Bm = b.ndim() == 1 ? Eigen::MatrixXd(as_vector(B, "B", n)) : as_matrix(B, "B", n, nu);
        const LqrSolution<DynamicModel> sol = solve_dare<DynamicModel>(
            as_matrix(A, "A", n, n), Bm, as_matrix(Q, "Q", n, n), read_control_weight<DynamicModel>(r, nu));
        py::dict d;
        d["P"] = to_array(Eigen::MatrixXd(sol.P));
        d["K"] = nu == 1 ? to_array(Eigen::VectorXd(sol.K.row(0).transpose())) : to_array(Eigen::MatrixXd(sol.K));
        d["iterations"] = sol.iterations;
        d["converged"] = sol.converged;
        return d;
      },
      py::arg("A"), py::arg("B"), py::arg("Q"), py::arg("r"),
      "DARE for x+ = Ax + Bu (A (n, n), B (n,) or (n, m)) with stage cost 0.5 x'Qx + 0.5 u'ru: dict of P (n, n), "
      "K ((n,) for one input, else (m, n); u = -K x), iterations, converged.");
}

}  // namespace sasc::bind
