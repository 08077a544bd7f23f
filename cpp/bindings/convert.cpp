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

namespace {

/// The Python objects the conversions use, looked up once. Deliberately leaked: a static
/// py::object would be released after the interpreter is gone.
struct PyNames {
  py::object asarray, bool_, timedelta64, real;
};
const PyNames& names() {
  static const PyNames* n = [] {
    const py::module_ np = py::module_::import("numpy");
    return new PyNames{np.attr("asarray"), np.attr("bool_"), np.attr("timedelta64"),
                       py::module_::import("numbers").attr("Real")};
  }();
  return *n;
}

/// Runs a numpy conversion of the argument `name` (py::array(obj) and Array(obj) keep the Python
/// error, where py::array::ensure clears it). A TypeError, ValueError or OverflowError is a failed
/// conversion: std::invalid_argument naming `name`, with numpy's reason. Anything else
/// (KeyboardInterrupt, SystemExit, MemoryError, an error of the argument's own __array__ or
/// __getitem__) is not a fact about the argument's type and propagates as itself.
template <class Fn>
auto converting(const std::string& name, Fn&& fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (py::error_already_set& e) {
    if (!e.matches(PyExc_TypeError) && !e.matches(PyExc_ValueError) && !e.matches(PyExc_OverflowError)) throw;
    throw std::invalid_argument(name + " must be an array of real numbers: " + py::str(e.value()).cast<std::string>());
  }
}

std::string type_name(py::handle h) { return py::type::of(h).attr("__name__").cast<std::string>(); }

std::string path_str(const std::vector<py::ssize_t>& path) {
  std::string s = "[";
  for (std::size_t i = 0; i < path.size(); ++i) s += (i ? ", " : "") + std::to_string(path[i]);
  return s + "]";
}

/// A bool (Python or numpy, or a bool array) inside nested lists and tuples, which numpy reads
/// as 1.0 or 0.0 when the other entries are numbers, or "". The nesting is as deep as the array's
/// ndim (numpy allows 64), so the recursion is bounded.
std::string hidden_bool(PyObject* seq, std::vector<py::ssize_t>& path) {
  const PyNames& n = names();
  for (py::ssize_t i = 0; i < PySequence_Fast_GET_SIZE(seq); ++i) {
    PyObject* e = PySequence_Fast_GET_ITEM(seq, i);
    if (PyFloat_CheckExact(e)) continue;
    path.push_back(i);
    if (PyList_Check(e) || PyTuple_Check(e)) {
      std::string where = hidden_bool(e, path);
      if (!where.empty()) return where;
    } else if (PyBool_Check(e) || py::isinstance(py::handle(e), n.bool_)) {
      return "a bool (" + py::str(e).cast<std::string>() + ") at " + path_str(path);
    } else if (py::isinstance<py::array>(e) && py::reinterpret_borrow<py::array>(e).dtype().kind() == 'b') {
      return "a bool array at " + path_str(path);
    }
    path.pop_back();
  }
  return "";
}

/// Where an entry that is not a real number hides behind the dtype numpy chose for `obj`, or "".
/// Only Python lists/tuples and object arrays are walked; a numeric ndarray is judged by its dtype.
std::string hidden_entry(const py::object& obj, const py::array& raw) {
  if (raw.dtype().kind() == 'O') {
    // ndarray.ravel (not a subclass's): C order, so the entries are contiguous PyObject*.
    const py::array flat = names().asarray(raw).attr("ravel")();
    const auto* items = static_cast<PyObject* const*>(flat.data());
    for (py::ssize_t i = 0; i < flat.size(); ++i) {
      const std::string why = not_real(items[i]);
      if (!why.empty()) return why + " at flat index " + std::to_string(i);
    }
    return "";
  }
  if (!PyList_Check(obj.ptr()) && !PyTuple_Check(obj.ptr())) return "";
  std::vector<py::ssize_t> path;
  return hidden_bool(obj.ptr(), path);
}

}  // namespace

std::string not_real(PyObject* e) {
  if (PyFloat_CheckExact(e) || PyLong_CheckExact(e)) return "";  // the common case, first
  const py::handle h(e);
  const PyNames& n = names();
  if (PyBool_Check(e) || py::isinstance(h, n.bool_) || py::isinstance(h, n.timedelta64) || !py::isinstance(h, n.real))
    return "a " + type_name(h);
  return "";
}

Array as_array(const py::object& obj, const std::string& name) {
  if (obj.is_none()) throw std::invalid_argument(name + " must be an array of floats, got None");
  if (py::isinstance<py::str>(obj) || py::isinstance<py::bytes>(obj))
    throw std::invalid_argument(name + " must be an array of floats, got a string");
  // Look at the dtype numpy itself would choose (lists and scalars too), so that booleans,
  // complex numbers, strings and dates are refused rather than cast, also when they hide in a
  // list numpy makes float64 or in an object array.
  const py::array raw = converting(name, [&] { return py::array(obj); });
  const char kind = raw.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'O')
    throw std::invalid_argument(name + " must be an array of real numbers, got dtype kind '" + std::string(1, kind) +
                                "' (" + py::str(raw.dtype()).cast<std::string>() + ")");
  const std::string hidden = hidden_entry(obj, raw);
  if (!hidden.empty()) throw std::invalid_argument(name + " must be an array of real numbers, found " + hidden);
  const Array a = converting(name, [&] { return Array(raw); });  // an object array's entries may still raise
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
    // As in as_array: only a failed conversion is ours to word; KeyboardInterrupt, MemoryError
    // and the like raised by the number's __float__ propagate as themselves.
    if (!PyErr_ExceptionMatches(PyExc_TypeError) && !PyErr_ExceptionMatches(PyExc_ValueError) &&
        !PyErr_ExceptionMatches(PyExc_OverflowError))
      throw py::error_already_set();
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
