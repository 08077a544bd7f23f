// What the models' bindings share: the covariance check and the core's caps. Each model class is
// bound with its solvers in cpp/bindings/plants/.

#include <pybind11/stl.h>

#include <cmath>
#include <string>

#include "convert.hpp"
#include "gil.hpp"
#include "sasc/validate.hpp"

namespace sasc::bind {


void bind_model(py::module_& m) {
  m.def(
      "require_covariance",
      [](const std::string& name, const py::object& a, Eigen::Index n, bool definite) {
        Array arr = as_array(a, name);
        if (arr.ndim() != 2) throw std::invalid_argument(name + " must have shape (" + std::to_string(n) + ", " +
                                                         std::to_string(n) + "), got " + shape_str(arr));
        require_covariance(name, as_matrix(a, name, arr.shape(0), arr.shape(1)), n, definite);
      },
      py::arg("name"), py::arg("a"), py::arg("n"), py::arg("definite"),
      "Raise ValueError naming `name` unless `a` is an (n, n) finite symmetric positive (semi-)definite matrix.");

  m.attr("MAX_HORIZON") = kMaxHorizon;
  m.attr("MAX_ITERATIONS") = kMaxIterations;
}

}  // namespace sasc::bind
