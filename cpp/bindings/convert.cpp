#include "convert.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "sasc/validate.hpp"

namespace sasc::bind {

namespace {
std::string format_shape(const std::vector<std::string>& dims) {
  std::string s = "(";
  for (std::size_t i = 0; i < dims.size(); ++i) s += (i ? ", " : "") + dims[i];
  return s + (dims.size() == 1 ? ",)" : ")");
}
}  // namespace

std::string shape_str(const py::array& a) {
  std::vector<std::string> dims;
  for (py::ssize_t i = 0; i < a.ndim(); ++i) dims.push_back(std::to_string(a.shape(i)));
  return format_shape(dims);
}

Array as_array(const py::object& obj, const std::string& name) {
  if (obj.is_none()) throw std::invalid_argument(name + " must be an array of floats, got None");
  if (py::isinstance<py::str>(obj) || py::isinstance<py::bytes>(obj))
    throw std::invalid_argument(name + " must be an array of floats, got a string");
  // Look at the dtype numpy itself would choose (lists and scalars too), so that booleans,
  // complex numbers, strings and dates are refused rather than cast; object arrays of numbers
  // are cast below and refused if a number does not convert.
  const py::array raw = py::array::ensure(obj);
  if (!raw) throw std::invalid_argument(name + " must be an array of real numbers (a number, a list or an ndarray)");
  const char kind = raw.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'O')
    throw std::invalid_argument(name + " must be an array of real numbers, got dtype kind '" + std::string(1, kind) +
                                "' (" + py::str(raw.dtype()).cast<std::string>() + ")");
  Array a = Array::ensure(raw);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(name + " must be an array of real numbers (an entry does not convert to a double)");
  }
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.size(); ++i)
    if (!std::isfinite(d[i]))
      throw std::invalid_argument(name + " must be finite, found " + std::to_string(d[i]) + " at flat index " +
                                  std::to_string(i));
  return a;
}

Array as_shaped(const py::object& obj, const std::string& name, std::initializer_list<py::ssize_t> shape) {
  Array a = as_array(obj, name);
  bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
  py::ssize_t i = 0;
  for (auto it = shape.begin(); ok && it != shape.end(); ++it, ++i) ok = (*it < 0 || a.shape(i) == *it);
  if (!ok) {
    std::vector<std::string> want;
    for (auto d : shape) want.push_back(d < 0 ? std::string("n") : std::to_string(d));
    throw std::invalid_argument(name + " must have shape " + format_shape(want) + ", got " + shape_str(a));
  }
  return a;
}

Eigen::MatrixXd as_matrix(const py::object& obj, const std::string& name, Eigen::Index rows, Eigen::Index cols) {
  Array a = as_shaped(obj, name, {rows, cols});
  Eigen::MatrixXd m(a.shape(0), a.shape(1));
  auto v = a.unchecked<2>();
  for (py::ssize_t i = 0; i < v.shape(0); ++i)
    for (py::ssize_t j = 0; j < v.shape(1); ++j) m(i, j) = v(i, j);
  return m;
}

Eigen::VectorXd as_vector(const py::object& obj, const std::string& name, Eigen::Index n) {
  Array a = as_shaped(obj, name, {n});
  return Eigen::Map<const Eigen::VectorXd>(a.data(), a.shape(0));
}

State as_state(const py::object& obj, const std::string& name) { return as_vector(obj, name, kNx); }

double as_scalar(const py::object& obj, const std::string& name) {
  Array a = as_array(obj, name);
  if (a.size() != 1 || a.ndim() > 1) throw std::invalid_argument(name + " must be a scalar, got shape " + shape_str(a));
  return a.data()[0];
}

double as_real(const py::object& obj, const std::string& name) {
  // Deliberately leaked: a static py::object would be released after the interpreter is gone.
  static const py::object* real = new py::object(py::module_::import("numbers").attr("Real"));
  if (py::isinstance<py::bool_>(obj) || !py::isinstance(obj, *real))
    throw py::type_error(name + " must be a real number, got " + py::type::of(obj).attr("__name__").cast<std::string>());
  const double v = PyFloat_AsDouble(obj.ptr());
  if (v == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    throw std::invalid_argument(name + " must be finite and representable as a double, got " +
                                py::repr(obj).cast<std::string>());
  }
  return v;
}

std::string as_choice(const py::object& obj, const std::string& name, const char* choices) {
  if (!py::isinstance<py::str>(obj))
    throw std::invalid_argument(name + " must be " + choices + ", got " + py::repr(obj).cast<std::string>());
  return obj.cast<std::string>();
}

std::string values_str(const double* v, int n) {
  std::ostringstream s;
  s.precision(6);
  s << "(";
  for (int i = 0; i < n; ++i) s << (i ? ", " : "") << v[i];
  s << (n == 1 ? ",)" : ")");
  return s.str();
}

NoiseParams read_noise(const py::object& G, const py::object& Q_w, const py::object& R_eta, const py::object& M0) {
  return NoiseParams{as_matrix(G, "G", 4, 4), as_matrix(Q_w, "Q_w", 4, 4), as_matrix(R_eta, "R_eta", 2, 2),
                     as_matrix(M0, "M0", 4, 4)};
}

SascProblem read_problem(const CartPoleParams& model, const py::object& x0, int N, const py::object& Q, double R,
                         const py::object& S) {
  SascProblem p;
  p.model = model;
  p.x0bar = as_state(x0, "x0");
  p.N = N;
  p.Q = as_matrix(Q, "Q", 4, 4);
  p.R = R;
  if (S.is_none())
    p.S_from_dare = true;  // the Riccati solution P, solved by the solver itself
  else
    p.S = as_matrix(S, "S", 4, 4);
  return p;
}

py::array_t<double> to_array(const Eigen::VectorXd& v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

py::array_t<double> to_array(const Eigen::MatrixXd& m) {
  py::array_t<double> out({m.rows(), m.cols()});
  auto o = out.mutable_unchecked<2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) o(i, j) = m(i, j);
  return out;
}

}  // namespace sasc::bind
