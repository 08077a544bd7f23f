#pragma once
// The model concept's functions as Python methods, for any bound model class: sizes, name,
// equilibrium, step, jacobians, output and output_jacobian on one state (nx,) and one control
// ((nu,), or a number when nu = 1). Results that are not finite in double precision raise
// ValueError naming the inputs, so no such value is handed back.

#include <string>

#include "plant.hpp"

namespace sasc::bind {

template <class Model>
typename Model::Control read_control(const Model& model, const py::object& u) {
  const int nu = model.nu();
  Array a = as_array(u, "u");
  if (nu == 1 && (a.ndim() == 0 || (a.ndim() == 1 && a.size() == 1))) return Model::Control::Constant(1, a.data()[0]);
  return read_vector<typename Model::Control>(u, "u", nu);
}

template <class Model>
[[noreturn]] void not_finite(const char* what, const typename Model::State& x, const typename Model::Control& u) {
  throw std::invalid_argument(std::string("x, u: ") + what + " is not finite in double precision for x = " +
                              values_str(x.data(), int(x.size())) + ", u = " + values_str(u.data(), int(u.size())) +
                              ": the input is too large for the model");
}

/// Sizes, name and equilibrium as read-only properties.
template <class Model, class Class>
void bind_model_properties(Class& cls) {
  cls.def_property_readonly("nx", [](const Model& m) { return m.nx(); }, "Number of states.")
      .def_property_readonly("nu", [](const Model& m) { return m.nu(); }, "Number of controls.")
      .def_property_readonly("ny", [](const Model& m) { return m.ny(); }, "Number of outputs.")
      .def_property_readonly("name", [](const Model& m) { return m.name(); })
      .def_property_readonly("x_eq", [](const Model& m) { return to_array(Eigen::VectorXd(m.x_eq())); },
                             "The equilibrium state the cost and the LQR gain are taken about.")
      .def_property_readonly("u_eq", [](const Model& m) { return to_array(Eigen::VectorXd(m.u_eq())); },
                             "The control that holds the equilibrium.")
      .def(
          "output",
          [](const Model& m, const py::object& x) {
            return to_array(Eigen::VectorXd(m.output(read_vector<typename Model::State>(x, "x", m.nx()))));
          },
          py::arg("x"), "The output map y = h(x) (ny,).")
      .def(
          "output_jacobian",
          [](const Model& m, const py::object& x) {
            return matrix_to_array(m.output_jacobian(read_vector<typename Model::State>(x, "x", m.nx())));
          },
          py::arg("x"), "C = dh/dx at x (ny, nx).");
}

/// The properties above, and step and jacobians on one state and one control.
template <class Model, class Class>
void bind_model_methods(Class& cls) {
  SASC_MODEL_TYPES(Model);
  bind_model_properties<Model>(cls);
  cls.def(
          "step",
          [](const Model& m, const py::object& x, const py::object& u) {
            const State xs = read_vector<State>(x, "x", m.nx());
            const Control us = read_control(m, u);
            const State next = m.step(xs, us);
            if (!next.allFinite()) not_finite<Model>("f(x, u)", xs, us);
            return to_array(Eigen::VectorXd(next));
          },
          py::arg("x"), py::arg("u"), "The discrete map f(x, u): x (nx,), u (nu,) (a number when nu = 1).")
      .def(
          "jacobians",
          [](const Model& m, const py::object& x, const py::object& u) {
            const State xs = read_vector<State>(x, "x", m.nx());
            const Control us = read_control(m, u);
            State next = sized<State>(m.nx());
            MatXX A = sized<MatXX>(m.nx(), m.nx());
            MatXU B = sized<MatXU>(m.nx(), m.nu());
            m.step_jacobians(xs, us, next, A, B);
            if (!A.allFinite() || !B.allFinite()) not_finite<Model>("the Jacobian A = df/dx or B = df/du", xs, us);
            return py::make_tuple(matrix_to_array(A), matrix_to_array(B));
          },
          py::arg("x"), py::arg("u"), "Jacobians (A, B) of the discrete map: A = df/dx (nx, nx), B = df/du (nx, nu).");
}

}  // namespace sasc::bind
