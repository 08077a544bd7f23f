// The compiled module sasc._core: one bind_* function per concept.

#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace sasc::bind {
void bind_settings(py::module_& m);
void bind_model(py::module_& m);
void bind_solvers(py::module_& m);
void bind_monte_carlo(py::module_& m);
void bind_cartpole(py::module_& m);
void bind_double_pendulum(py::module_& m);
void bind_dynamic_model(py::module_& m);
void bind_dynamic_model_solvers(py::module_& m);
void register_exit_gate(py::module_& m);
}

PYBIND11_MODULE(_core, m) {
  m.doc() = "C++/Eigen core of sasc: the models, noise, estimators and solvers.";
  sasc::bind::bind_settings(m);  // first: the solvers' signatures default to its structs
  sasc::bind::bind_model(m);
  sasc::bind::bind_solvers(m);
  sasc::bind::bind_monte_carlo(m);
  // Each model: its class, then its solvers (bind_plant.hpp).
  sasc::bind::bind_cartpole(m);
  sasc::bind::bind_double_pendulum(m);
  sasc::bind::bind_dynamic_model(m);
  sasc::bind::bind_dynamic_model_solvers(m);
  sasc::bind::register_exit_gate(m);  // gil.hpp: no worker inside Python when finalization starts
}
