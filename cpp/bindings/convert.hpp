#pragma once
// Conversions at the Python boundary: every array argument is converted here so that a wrong
// dtype, shape or a non-finite entry becomes a ValueError that names the argument.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <string>

#include "sasc/cartpole.hpp"
#include "sasc/types.hpp"

namespace sasc::bind {

namespace py = pybind11;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// Converts to a C-contiguous finite float64 array; ValueError naming `name` if it cannot, or if
/// an entry is not a real number (a bool, complex, string or date, also inside a list numpy would
/// make float64 or in an object array). Only a TypeError, ValueError or OverflowError of numpy's
/// conversion becomes that ValueError; KeyboardInterrupt, MemoryError and any other exception
/// raised by the argument (its __array__, __getitem__, __float__) propagate as themselves.
Array as_array(const py::object& obj, const std::string& name);
/// A finite float64 array with exactly the given shape (use -1 for any length).
Array as_shaped(const py::object& obj, const std::string& name, std::initializer_list<py::ssize_t> shape);
/// Reads a finite (r, c) matrix.
Eigen::MatrixXd as_matrix(const py::object& obj, const std::string& name, Eigen::Index rows, Eigen::Index cols);
/// Reads a finite vector of length n (n = -1: any length >= 0).
Eigen::VectorXd as_vector(const py::object& obj, const std::string& name, Eigen::Index n);
/// A cart-pole state (4,).
State as_state(const py::object& obj, const std::string& name);
/// A finite Python float (or 0-d / size-1 array).
double as_scalar(const py::object& obj, const std::string& name);
/// A real Python number (int, float, numpy real scalar; not bool): TypeError naming `name`
/// otherwise; ValueError when it does not fit in a double. Range checks are the core's.
double as_real(const py::object& obj, const std::string& name);
/// A str: ValueError naming `name` and listing `choices` otherwise (the core parses it).
std::string as_choice(const py::object& obj, const std::string& name, const char* choices);
std::string shape_str(const py::array& a);
/// "(0.1, 2, ...)" for messages.
std::string values_str(const double* v, int n);
/// Why an entry of an object array is not a real number ("a bool", "a timedelta64", "a str", ...),
/// or "". numpy would cast bools, numeric strings, dates and durations (an np.integer) to float.
std::string not_real(PyObject* e);

/// Copies a trajectory of fixed-size vectors into a new (T, n) array.
template <class Vec>
py::array_t<double> to_array(const Trajectory<Vec>& traj) {
  py::array_t<double> out({static_cast<py::ssize_t>(traj.size()), static_cast<py::ssize_t>(Vec::RowsAtCompileTime)});
  auto v = out.mutable_unchecked<2>();
  for (py::ssize_t t = 0; t < v.shape(0); ++t)
    for (py::ssize_t i = 0; i < v.shape(1); ++i) v(t, i) = traj[t](i);
  return out;
}
py::array_t<double> to_array(const Eigen::VectorXd& v);
py::array_t<double> to_array(const Eigen::MatrixXd& m);

}  // namespace sasc::bind
