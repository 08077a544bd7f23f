// The compiled module sasc._core: one bind_* function per concept.

#include <pybind11/pybind11.h>

namespace py = pybind11;

namespace sasc::bind {
void bind_model(py::module_& m);
void bind_solvers(py::module_& m);
void bind_monte_carlo(py::module_& m);
void bind_dynamic_model(py::module_& m);
}

PYBIND11_MODULE(_core, m) {
  m.doc() = "C++/Eigen core of sasc: cart-pole model, noise, estimator and solvers.";
  sasc::bind::bind_model(m);
  sasc::bind::bind_solvers(m);
  sasc::bind::bind_monte_carlo(m);
  sasc::bind::bind_dynamic_model(m);
}
