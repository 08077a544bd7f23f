// Bindings for the run-time-sized model (dynamic_model.hpp): DynamicModel (DynamicModel.linear of
// any size) and PythonModel, a DynamicModel whose functions are Python callables.
//
// The solvers run with the GIL released (gil.hpp), possibly in other threads, and copy their
// model. So:
// - each callback takes the GIL (CallbackGil) to call Python, and converts without it nothing;
// - the Python callables live in one Callables holder behind a std::shared_ptr, shared by every
//   copy of the model, whose deleter takes the GIL before dropping the references: copying or
//   destroying a DynamicModel never touches a Python object without the GIL;
// - a Python exception raised by a callback leaves it as a PythonCallbackError, a plain C++
//   exception (std::runtime_error, what() readable without the GIL) that carries the Python
//   exception in the same kind of holder. It unwinds through the solver like any exception and the
//   translator registered below restores the user's own exception object (its type, traceback and,
//   from Python 3.11, a note naming the function and the point) when it reaches Python. So a
//   ZeroDivisionError in f comes back as that ZeroDivisionError, and KeyboardInterrupt stays one.
// - a result of the wrong shape or type, or not finite, is a ModelError (ValueError in Python)
//   naming the function and what it returned.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cxxabi.h>

#include <charconv>
#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "convert.hpp"
#include "gil.hpp"
#include "sasc/dynamic_model.hpp"
#include "sasc/validate.hpp"
#include "initialised.hpp"

namespace sasc::bind {

namespace {

using State = DynamicModel::State;
using Control = DynamicModel::Control;
using Output = DynamicModel::Output;

// ---------------------------------------------------------------------------------------------
// Python objects held by C++ objects that may be copied and destroyed without the GIL.

/// Deletes a holder of Python objects with the GIL held, from any thread. While the interpreter
/// is shutting down, a thread without the GIL leaks the holder instead: asking for the GIL then
/// would end the thread (gil.hpp), and the process is about to release everything anyway; after
/// Py_Finalize (a copy in a C++ static) there is nothing left to release.
template <class T>
struct GilDeleter {
  void operator()(T* p) const noexcept {
    if (!Py_IsInitialized()) return;  // first: PyGILState_Check() is true once the GIL state is gone
    if (PyGILState_Check()) {
      delete p;
      return;
    }
    const PythonUse use;
    if (!use) return;
    py::gil_scoped_acquire gil;
    delete p;
  }
};
/// Constructs T (with the GIL held) behind a shared_ptr that deletes it with the GIL.
template <class T>
std::shared_ptr<const T> gil_safe(T&& value) {
  return std::shared_ptr<const T>(new T(std::move(value)), GilDeleter<T>());
}

/// The user's functions; jacobians and output_jacobian may be None.
struct Callables {
  py::object f, h, jacobians, output_jacobian;
  std::string model;  ///< the model's name, for messages
};

/// A raised Python exception: its type, the (normalized) exception object and its traceback.
struct PyError {
  py::object type, value, trace;
};

/// A Python exception raised by one of a model's functions, on its way through C++ code.
class PythonCallbackError : public std::runtime_error {
 public:
  PythonCallbackError(const std::string& what, std::shared_ptr<const PyError> error)
      : std::runtime_error(what), error_(std::move(error)) {}
  /// With the GIL held: sets the original exception as the current Python error.
  void restore() const {
    const PyError& e = *error_;
    PyErr_Restore(e.type.inc_ref().ptr(), e.value.inc_ref().ptr(), e.trace ? e.trace.inc_ref().ptr() : nullptr);
  }

 private:
  std::shared_ptr<const PyError> error_;
};

/// The Python thread state of a thread Python did not start (a solver's worker), kept from its
/// first callback to the thread's end: py::gil_scoped_acquire alone would create and delete one
/// per call, 10 us each (measured: 10.5 us per f call instead of 0.8 us).
struct KeptThreadState {
  bool kept = false;
  ~KeptThreadState() {
    if (!kept || !Py_IsInitialized()) return;
    const PythonUse use;
    if (!use) return;            // at exit: left to the process
    py::gil_scoped_acquire gil;  // finds the kept state
    gil.dec_ref();               // the reference kept below: the destructor now deletes the state
  }
};

/// Takes the GIL for a callback. Once the exit gate is closed (gil.hpp), a thread that does not
/// hold it gets an exception instead: asking for the GIL during finalization would end the thread
/// in the middle of the callback.
class CallbackGil {
 public:
  explicit CallbackGil(const char* fn) {
    if (Py_IsInitialized() && !PyGILState_Check()) use_.emplace();  // the exit gate (gil.hpp)
    if (!Py_IsInitialized() || (use_ && !*use_))
      throw std::runtime_error(std::string("the model's ") + fn + " cannot be called: Python is shutting down");
    thread_local KeptThreadState keeper;
    const bool foreign = !keeper.kept && PyGILState_GetThisThreadState() == nullptr;
    gil_.emplace();
    if (foreign) {
      gil_->inc_ref();  // one more use of the new state, dropped by ~KeptThreadState
      keeper.kept = true;
    }
  }

 private:
  std::optional<PythonUse> use_;  // ends after the GIL is released (members end in reverse order)
  std::optional<py::gil_scoped_acquire> gil_;
};

// ---------------------------------------------------------------------------------------------
// Messages.

/// Shortest round-trip decimal form of v ("0.1", "1e-05", "nan").
std::string num_str(double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

/// "(0.1, 0, 2.5)"; the first 8 entries of a longer vector, then "..." and the size.
std::string vec_str(const Eigen::VectorXd& v) {
  constexpr Eigen::Index kShown = 8;
  std::string s = "(";
  for (Eigen::Index i = 0; i < std::min(v.size(), kShown); ++i) s += (i ? ", " : "") + num_str(v(i));
  if (v.size() > kShown) s += ", ... (" + std::to_string(v.size()) + " entries)";
  return s + (v.size() == 1 ? ",)" : ")");
}

std::string shape_of(Eigen::Index rows, Eigen::Index cols) {
  return cols < 0 ? "(" + std::to_string(rows) + ",)" : "(" + std::to_string(rows) + ", " + std::to_string(cols) + ")";
}

std::string type_name(py::handle h) { return py::type::handle_of(h).attr("__name__").cast<std::string>(); }

/// One call of one of the model's functions: its name as the messages write it ("f(x, u)") and
/// the point it is evaluated at.
struct Call {
  const char* fn;
  const Callables& cb;
  const State& x;
  const Control* u;  ///< null for h and output_jacobian

  std::string point() const { return "x = " + vec_str(x) + (u ? ", u = " + vec_str(*u) : std::string()); }

  /// With the GIL held, for the Python exception `e` raised by the function (or by converting what
  /// it returned): the C++ exception that carries it, after adding a note to it (Python >= 3.11)
  /// naming the function and the point. KeyboardInterrupt, SystemExit and the like (not Exception
  /// subclasses) travel unchanged.
  PythonCallbackError carry(py::error_already_set& e) const {
    std::string message;
    try {
      message = py::str(e.value()).cast<std::string>();
    } catch (py::error_already_set&) {
      message = "<the exception could not be printed>";
    }
    const std::string type = py::type::handle_of(e.value()).attr("__name__").cast<std::string>();
#if PY_VERSION_HEX >= 0x030B0000
    if (PyObject_IsInstance(e.value().ptr(), PyExc_Exception) == 1) {
      try {
        e.value().attr("add_note")("raised by the model's " + std::string(fn) + " (model '" + cb.model + "') at " +
                                   point());
      } catch (py::error_already_set&) {
        // a note is a courtesy: an exception that refuses one still travels
      }
    }
#endif
    return PythonCallbackError("the model's " + std::string(fn) + " raised " + type +
                                   (message.empty() ? "" : ": " + message) + " (at " + point() + ")",
                               gil_safe(PyError{e.type(), e.value(), e.trace()}));
  }

  [[noreturn]] void fail(const std::string& what) const { throw ModelError(std::string(fn) + " " + what); }
};

// ---------------------------------------------------------------------------------------------
// Conversions: the point to numpy, and what the function returned back into Eigen.

/// A new numpy array holding a copy of v (the solver's buffer stays the solver's: a user's f may
/// keep or modify its argument).
py::array_t<double> numpy_copy(const Eigen::VectorXd& v) { return py::array_t<double>(v.size(), v.data()); }

/// A numpy array owning the matrix's buffer (moved, not copied); (n,) for a vector.
template <class Mat>
py::array to_numpy(Mat&& m, bool vector) {
  auto* owned = new std::decay_t<Mat>(std::move(m));
  py::capsule base(owned, [](void* p) { delete static_cast<std::decay_t<Mat>*>(p); });
  const auto d = static_cast<py::ssize_t>(sizeof(double));
  if (vector) return py::array_t<double>({owned->size()}, {d}, owned->data(), base);
  return py::array_t<double>({owned->rows(), owned->cols()}, {d, d * owned->rows()}, owned->data(), base);
}

/// The objects the checks look up once. Deliberately leaked: a static py::object would be released
/// after the interpreter is gone.
struct Names {
  py::object bool_;
};
const Names& names() {
  static const Names* n = [] { return new Names{py::module_::import("numpy").attr("bool_")}; }();
  return *n;
}

bool is_bool(py::handle h) { return PyBool_Check(h.ptr()) || py::isinstance(h, names().bool_); }

/// Where a bool hides in nested lists and tuples (numpy would read it as 0.0 or 1.0), or "".
std::string hidden_bool(py::handle seq, const std::string& at, int depth) {
  if (depth > 2) return "";
  const py::sequence s = py::reinterpret_borrow<py::sequence>(seq);
  for (py::ssize_t i = 0; i < static_cast<py::ssize_t>(s.size()); ++i) {
    const py::object e = s[i];
    const std::string here = at.empty() ? std::to_string(i) : at + ", " + std::to_string(i);
    if (is_bool(e)) return here;
    if (PyList_Check(e.ptr()) || PyTuple_Check(e.ptr())) {
      std::string inner = hidden_bool(e, here, depth + 1);
      if (!inner.empty()) return inner;
    }
  }
  return "";
}

std::string index_str(py::ssize_t flat, Eigen::Index cols) {
  if (cols < 0) return std::to_string(flat);
  return "(" + std::to_string(flat / cols) + ", " + std::to_string(flat % cols) + ")";
}

/// The first non-finite value one of the functions returned in this thread since the last
/// clear_non_finite(), as a message: "f(x, u) returned a non-finite value at index 2 (nan) for
/// x = (...), u = (...)"; empty if none. Such a value is handed to the solver as it is, as a
/// compiled model's overflow would be (the solvers report it: SASC and iLQR as "diverged", a
/// simulation as a non-finite episode); the bound methods, which hand results to the user, refuse
/// a non-finite one with this message (refuse_non_finite).
thread_local std::string first_non_finite;

void clear_non_finite() { first_non_finite.clear(); }

/// Throws ModelError when `value` (`what`, computed by a bound method at x, u) is not finite: the
/// message of the function's non-finite result that caused it, or, for a model whose functions
/// are not Python's (DynamicModel.linear), what overflowed and where.
template <class Mat>
void refuse_non_finite(const Mat& value, const char* what, const State& x, const Control* u) {
  if (value.allFinite()) return;
  if (!first_non_finite.empty()) throw ModelError(first_non_finite);
  throw ModelError(std::string(what) + " is not finite in double precision for x = " + vec_str(x) +
                   (u ? ", u = " + vec_str(*u) : std::string()) + ": the input is too large for the model");
}

/// Reads r, returned by call.fn (part: "A" or "B" of a pair, or null), into `out`: a vector of
/// `rows` entries (cols < 0) or a column-major (rows, cols) matrix. Accepts a numpy array or
/// anything numpy makes one of, of ints or floats, of exactly that shape (a scalar for a vector
/// of one entry); throws ModelError naming the function otherwise. A non-finite entry is read as
/// it is, and reported in first_non_finite.
void read_result(py::handle r, const Call& call, const char* part, Eigen::Index rows, Eigen::Index cols, double* out) {
  const std::string expected = shape_of(rows, cols);
  const std::string what = part ? std::string(part) + " " : "an array ";
  const std::string in = part ? std::string(" in ") + part : "";
  if (r.is_none()) call.fail("must return " + what + "of shape " + expected + ", got None");
  py::array arr;
  if (py::isinstance<py::array>(r)) {
    arr = py::reinterpret_borrow<py::array>(r);
  } else {
    if (PyList_Check(r.ptr()) || PyTuple_Check(r.ptr())) {
      const std::string at = hidden_bool(r, "", 0);
      if (!at.empty()) call.fail("must return real numbers, got a bool" + in + " at index [" + at + "]");
    }
    try {
      arr = py::array(py::reinterpret_borrow<py::object>(r));
    } catch (py::error_already_set& e) {
      if (!e.matches(PyExc_TypeError) && !e.matches(PyExc_ValueError)) throw;
      call.fail("must return " + what + "of shape " + expected + ", got a " + type_name(r) +
                " that is not an array of numbers (" + py::str(e.value()).cast<std::string>() + ")");
    }
  }
  const char kind = arr.dtype().kind();
  if (kind == 'O') {
    // ndarray.ravel, C order: the entries are contiguous PyObject*.
    const py::array flat = py::module_::import("numpy").attr("asarray")(arr).attr("ravel")();
    const auto* items = static_cast<PyObject* const*>(flat.data());
    for (py::ssize_t i = 0; i < flat.size(); ++i) {
      const py::handle e(items[i]);
      const std::string why = not_real(items[i]);  // convert.hpp: the arguments' check
      if (!why.empty())
        call.fail("must return real numbers, got " + why + " (" + py::repr(e).cast<std::string>() + ")" + in +
                  " at index " + index_str(i, arr.ndim() == 2 ? arr.shape(1) : -1));
    }
  } else if (kind != 'f' && kind != 'i' && kind != 'u') {
    call.fail("must return real numbers, got " + (part ? std::string(part) + " as " : std::string()) +
              "an array of dtype " + py::str(arr.dtype()).cast<std::string>());
  }
  const bool scalar_ok = cols < 0 && rows == 1 && arr.ndim() == 0;
  bool shape_ok = scalar_ok || (cols < 0 ? arr.ndim() == 1 && arr.shape(0) == rows
                                         : arr.ndim() == 2 && arr.shape(0) == rows && arr.shape(1) == cols);
  if (!shape_ok) call.fail("must return " + what + "of shape " + expected + ", got shape " + shape_str(arr));
  if (arr.dtype().num() != py::dtype::of<double>().num() || arr.dtype().byteorder() == '>')
    arr = py::array_t<double, py::array::forcecast>(arr);  // an object array's entries may still raise
  const char* base = static_cast<const char*>(arr.data());
  const py::ssize_t s0 = arr.ndim() > 0 ? arr.strides(0) : 0, s1 = arr.ndim() > 1 ? arr.strides(1) : 0;
  const Eigen::Index nc = cols < 0 ? 1 : cols;
  for (Eigen::Index i = 0; i < rows; ++i)
    for (Eigen::Index j = 0; j < nc; ++j) {
      const double v = *reinterpret_cast<const double*>(base + i * s0 + j * s1);
      if (!std::isfinite(v) && first_non_finite.empty())
        first_non_finite = std::string(call.fn) + " returned a non-finite value" + in + " at index " +
                           index_str(i * nc + j, cols) + " (" + num_str(v) + ") for " + call.point();
      out[i + j * rows] = v;
    }
}

/// Runs body (which calls the Python function and reads its result) with the GIL held; a Python
/// exception from either becomes a PythonCallbackError naming the function.
template <class Body>
void python_call(const Call& call, Body&& body) {
  CallbackGil gil(call.fn);
  try {
    body();
  } catch (py::error_already_set& e) {
    throw call.carry(e);
  }
}

// ---------------------------------------------------------------------------------------------
// Arguments of PythonModel(...) and of the methods.

long long as_size(const py::object& obj, const char* name) {
  if (PyBool_Check(obj.ptr()) || !PyIndex_Check(obj.ptr()))
    throw py::type_error(std::string(name) + " must be an int, got " + type_name(obj));
  const py::object i = py::reinterpret_steal<py::object>(PyNumber_Index(obj.ptr()));
  if (!i) throw py::error_already_set();
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
  if (overflow)
    throw std::invalid_argument(std::string(name) + " must be " + (overflow > 0 ? "<= " + std::to_string(kMaxModelSize)
                                                                              : std::string(">= 1")) +
                                ", got " + py::str(i).cast<std::string>());
  require_in_range(name, v, 1, kMaxModelSize);
  return v;
}

py::object as_callable(const py::object& obj, const char* name, const char* signature, bool optional) {
  if (optional && obj.is_none()) return obj;
  if (!PyCallable_Check(obj.ptr()))
    throw py::type_error(std::string(name) + " must be callable as " + signature + (optional ? " or None" : "") +
                         ", got " + type_name(obj));
  return obj;
}

/// A vector of n entries; for n = 1 a scalar too (a cart-pole's force).
Eigen::VectorXd read_vec(const py::object& obj, const std::string& name, Eigen::Index n) {
  if (n == 1) {
    const Array a = as_array(obj, name);
    if (a.ndim() == 0) return Eigen::VectorXd::Constant(1, a.data()[0]);
  }
  return as_vector(obj, name, n);
}

std::string model_repr(const char* cls, const DynamicModel& m) {
  std::string s = std::string(cls) + "(name=" + py::repr(py::str(m.name())).cast<std::string>() +
                  ", nx=" + std::to_string(m.nx()) + ", nu=" + std::to_string(m.nu()) + ", ny=" + std::to_string(m.ny());
  if (m.linear_output()) return s + ", linear)";
  s += std::string(", jacobians=") + (m.has_jacobians() ? "given" : "central differences");
  s += std::string(", output_jacobian=") + (m.has_output_jacobian() ? "given" : "central differences");
  return s + ")";
}

/// A DynamicModel whose functions are Python callables (the C++ type of sasc._core.PythonModel).
/// It adds no members: a solver's copy of its DynamicModel part is the whole model.
class PythonModel : public DynamicModel {
 public:
  explicit PythonModel(DynamicModel model) : DynamicModel(std::move(model)) {}
};

PythonModel make_python_model(const py::object& f_obj, const py::object& h_obj, const py::object& nx_obj,
                              const py::object& nu_obj, const py::object& ny_obj, const py::object& jac_obj,
                              const py::object& outjac_obj, const py::object& eq_obj, const py::object& name_obj) {
  Callables c;
  c.f = as_callable(f_obj, "f", "f(x, u) -> x_next", false);
  c.h = as_callable(h_obj, "h", "h(x) -> y", false);
  c.jacobians = as_callable(jac_obj, "jacobians", "jacobians(x, u) -> (A, B)", true);
  c.output_jacobian = as_callable(outjac_obj, "output_jacobian", "output_jacobian(x) -> C", true);
  const long long nx = as_size(nx_obj, "nx"), nu = as_size(nu_obj, "nu"), ny = as_size(ny_obj, "ny");
  if (!py::isinstance<py::str>(name_obj)) throw py::type_error("name must be a str, got " + type_name(name_obj));
  c.model = name_obj.cast<std::string>();
  std::optional<std::pair<State, Control>> eq;
  if (!eq_obj.is_none()) {
    if (!(PyTuple_Check(eq_obj.ptr()) || PyList_Check(eq_obj.ptr())) || py::len(eq_obj) != 2)
      throw std::invalid_argument("equilibrium must be a pair (x_eq, u_eq) or None, got " + type_name(eq_obj) +
                                  (py::hasattr(eq_obj, "__len__") ? " of length " + std::to_string(py::len(eq_obj)) : ""));
    const py::sequence pair = py::reinterpret_borrow<py::sequence>(eq_obj);
    eq.emplace(read_vec(pair[0], "equilibrium: x_eq", nx), read_vec(pair[1], "equilibrium: u_eq", nu));
  }
  const bool given_jac = !c.jacobians.is_none(), given_outjac = !c.output_jacobian.is_none();
  const auto cb = gil_safe(std::move(c));
  const Eigen::Index n_x = nx, n_u = nu, n_y = ny;

  DynamicModel::Functions fns;
  fns.f = [cb, n_x](const State& x, const Control& u, State& next) {
    const Call call{"f(x, u)", *cb, x, &u};
    python_call(call, [&] {
      const py::object r = cb->f(numpy_copy(x), numpy_copy(u));
      read_result(r, call, nullptr, n_x, -1, next.data());
    });
  };
  fns.h = [cb, n_y](const State& x, Output& y) {
    const Call call{"h(x)", *cb, x, nullptr};
    python_call(call, [&] {
      const py::object r = cb->h(numpy_copy(x));
      read_result(r, call, nullptr, n_y, -1, y.data());
    });
  };
  if (given_jac)
    fns.jacobians = [cb, n_x, n_u](const State& x, const Control& u, DynamicModel::MatXX& A, DynamicModel::MatXU& B) {
      const Call call{"jacobians(x, u)", *cb, x, &u};
      python_call(call, [&] {
        const py::object r = cb->jacobians(numpy_copy(x), numpy_copy(u));
        if (!(PyTuple_Check(r.ptr()) || PyList_Check(r.ptr())) || py::len(r) != 2)
          call.fail("must return a pair (A, B), got " +
                    (PyTuple_Check(r.ptr()) || PyList_Check(r.ptr()) ? "a " + type_name(r) + " of length " +
                                                                           std::to_string(py::len(r))
                                                                     : "a " + type_name(r)));
        const py::sequence pair = py::reinterpret_borrow<py::sequence>(r);
        read_result(pair[0], call, "A", n_x, n_x, A.data());
        read_result(pair[1], call, "B", n_x, n_u, B.data());
      });
    };
  if (given_outjac)
    fns.output_jacobian = [cb, n_x, n_y](const State& x, DynamicModel::MatYX& C) {
      const Call call{"output_jacobian(x)", *cb, x, nullptr};
      python_call(call, [&] {
        const py::object r = cb->output_jacobian(numpy_copy(x));
        read_result(r, call, nullptr, n_y, n_x, C.data());
      });
    };
  clear_non_finite();
  try {
    return PythonModel(DynamicModel(nx, nu, ny, std::move(fns), cb->model, std::move(eq)));
  } catch (const ModelError&) {
    if (first_non_finite.empty()) throw;
    throw ModelError("equilibrium: (x_eq, u_eq) is not an equilibrium: " + first_non_finite);
  }
}

/// A matrix of any shape (r, c), finite (the factory checks the sizes).
Eigen::MatrixXd read_any_matrix(const py::object& obj, const char* name) {
  const Array a = as_array(obj, name);
  if (a.ndim() != 2) throw std::invalid_argument(std::string(name) + " must be a 2-d array, got shape " + shape_str(a));
  return as_matrix(obj, name, a.shape(0), a.shape(1));
}

// ---------------------------------------------------------------------------------------------
// _exercise_model: the model evaluated by C++ with the GIL released, as a solver would (tests, bench).

struct Exercised {
  Eigen::VectorXd v;
  Eigen::MatrixXd A, B;
  double ns_per_call = 0;
};

Exercised exercise(std::unique_ptr<DynamicModel> model, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                   long long calls, char kind) {
  Exercised out;
  const auto t0 = std::chrono::steady_clock::now();
  for (long long i = 0; i < calls; ++i) {
    switch (kind) {
      case 's': out.v = model->step(x, u); break;
      case 'j': model->step_jacobians(x, u, out.v, out.A, out.B); break;
      case 'o': out.v = model->output(x); break;
      default: out.A = model->output_jacobian(x); break;
    }
  }
  const auto t1 = std::chrono::steady_clock::now();
  out.ns_per_call = std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(calls);
  model.reset();  // here: without the GIL, in the thread that ran the calls
  return out;
}

}  // namespace

void bind_dynamic_model(py::module_& m) {
  py::register_local_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const PythonCallbackError& e) {
      e.restore();
    }
  });

  py::class_<DynamicModel>(m, "DynamicModel", uninitialised_refused(), R"doc(
A model whose sizes are chosen at run time: nx states, nu controls, ny outputs.

Built by DynamicModel.linear(A, B, C) (x(k+1) = A x(k) + B u(k), y = C x(k)) or, from Python
functions, by PythonModel. x is (nx,), u is (nu,) (a scalar when nu = 1).
)doc")
      .def_static(
          "linear",
          [](const py::object& A, const py::object& B, const py::object& C, const py::object& name) {
            if (!py::isinstance<py::str>(name)) throw py::type_error("name must be a str, got " + type_name(name));
            return DynamicModel::linear(read_any_matrix(A, "A"), read_any_matrix(B, "B"), read_any_matrix(C, "C"),
                                        name.cast<std::string>());
          },
          py::arg("A"), py::arg("B"), py::arg("C"), py::arg("name") = "linear",
          "The linear model x(k+1) = A x(k) + B u(k), y = C x(k): A (nx, nx), B (nx, nu), C (ny, nx).")
      .def_property_readonly("nx", &DynamicModel::nx)
      .def_property_readonly("nu", &DynamicModel::nu)
      .def_property_readonly("ny", &DynamicModel::ny)
      .def_property_readonly("name", &DynamicModel::name)
      .def_property_readonly("x_eq", [](const DynamicModel& d) { return to_numpy(State(d.x_eq()), true); },
                             "Equilibrium state (nx,): zeros unless given.")
      .def_property_readonly("u_eq", [](const DynamicModel& d) { return to_numpy(Control(d.u_eq()), true); },
                             "Equilibrium control (nu,): zeros unless given.")
      .def_property_readonly("has_equilibrium", &DynamicModel::has_equilibrium,
                             "Whether (x_eq, u_eq) was given and checked (f(x_eq, u_eq) = x_eq), not the default zeros.")
      .def_property_readonly("linear_output", &DynamicModel::linear_output, "Whether h(x) = C x with a constant C.")
      .def(
          "step",
          [](const DynamicModel& d, const py::object& x, const py::object& u) {
            const State xs = read_vec(x, "x", d.nx());
            const Control us = read_vec(u, "u", d.nu());
            clear_non_finite();
            State next = d.step(xs, us);
            refuse_non_finite(next, "x, u: f(x, u)", xs, &us);
            return to_numpy(std::move(next), true);
          },
          py::arg("x"), py::arg("u"), "x(k+1) = f(x, u): x (nx,), u (nu,) -> (nx,).")
      .def(
          "jacobians",
          [](const DynamicModel& d, const py::object& x, const py::object& u) {
            const State xs = read_vec(x, "x", d.nx());
            const Control us = read_vec(u, "u", d.nu());
            State next;
            DynamicModel::MatXX A;
            DynamicModel::MatXU B;
            clear_non_finite();
            d.step_jacobians(xs, us, next, A, B);
            refuse_non_finite(A, "x, u: the Jacobian A = df/dx", xs, &us);
            refuse_non_finite(B, "x, u: the Jacobian B = df/du", xs, &us);
            return py::make_tuple(to_numpy(std::move(A), false), to_numpy(std::move(B), false));
          },
          py::arg("x"), py::arg("u"),
          "(A, B) = (df/dx (nx, nx), df/du (nx, nu)): the model's, or central differences of f.")
      .def(
          "output",
          [](const DynamicModel& d, const py::object& x) {
            const State xs = read_vec(x, "x", d.nx());
            clear_non_finite();
            Output y = d.output(xs);
            refuse_non_finite(y, "x: h(x)", xs, nullptr);
            return to_numpy(std::move(y), true);
          },
          py::arg("x"), "y = h(x): x (nx,) -> (ny,).")
      .def(
          "output_jacobian",
          [](const DynamicModel& d, const py::object& x) {
            const State xs = read_vec(x, "x", d.nx());
            clear_non_finite();
            DynamicModel::MatYX C = d.output_jacobian(xs);
            refuse_non_finite(C, "x: the Jacobian C = dh/dx", xs, nullptr);
            return to_numpy(std::move(C), false);
          },
          py::arg("x"), "C = dh/dx (ny, nx): the model's, or central differences of h.")
      .def("__repr__", [](const py::object& self) { return model_repr("DynamicModel", initialised_value<DynamicModel>(self)); });

  py::class_<PythonModel, DynamicModel>(m, "PythonModel", uninitialised_refused(), R"doc(
A model defined by Python functions, for every solver.

    f(x, u) -> x_next (nx,)        jacobians(x, u) -> (A (nx, nx), B (nx, nu)), optional
    h(x) -> y (ny,)                output_jacobian(x) -> C (ny, nx), optional

x and u arrive as new float64 arrays (nx,), (nu,). A Jacobian not given is computed by central
differences (step cbrt(eps) * max(1, |z_i|) per entry: 2 (nx + nu) calls of f, 2 nx of h).
equilibrium = (x_eq, u_eq), checked to satisfy f(x_eq, u_eq) = x_eq (to 1e-8 (1 + |x_eq|)); without
it x_eq and u_eq are zeros, unchecked. The solvers call the functions with the GIL taken back for
each call. A result of the wrong shape or type raises ValueError naming the function. A
non-finite result reaches the solver as it is, as a compiled model's overflow would (SASC and iLQR
report it as "diverged"); the methods step, jacobians, output and output_jacobian raise ValueError
for it, naming the function, the entry and the point. An exception raised by a function comes back
as itself (with a note, from Python 3.11, naming the function and the point).
)doc")
      .def(py::init(&make_python_model), py::arg("f"), py::arg("h"), py::arg("nx"), py::arg("nu"), py::arg("ny"),
           py::kw_only(), py::arg("jacobians") = py::none(), py::arg("output_jacobian") = py::none(),
           py::arg("equilibrium") = py::none(), py::arg("name") = "python")
      .def("__repr__", [](const py::object& self) { return model_repr("PythonModel", initialised_value<PythonModel>(self)); });

  m.def(
      "_exercise_model",
      [](const py::object& model, const py::object& x, const py::object& u, long long calls, const std::string& what,
         bool thread) {
        require_in_range("calls", calls, 1, 1000000000LL);
        const char kind = what == "step"              ? 's'
                          : what == "jacobians"       ? 'j'
                          : what == "output"          ? 'o'
                          : what == "output_jacobian" ? 'c'
                                                      : '?';
        if (kind == '?')
          throw std::invalid_argument("what must be 'step', 'jacobians', 'output' or 'output_jacobian', got '" + what + "'");
        // A factory's model is dropped here, so that the copy below holds the last reference.
        std::unique_ptr<DynamicModel> copy;
        if (py::isinstance<DynamicModel>(model)) {
          copy = std::make_unique<DynamicModel>(model.cast<const DynamicModel&>());
        } else {
          py::object made = model();
          copy = std::make_unique<DynamicModel>(made.cast<const DynamicModel&>());
        }
        const Eigen::VectorXd xv = read_vec(x, "x", copy->nx()), uv = read_vec(u, "u", copy->nu());
        Exercised out;
        {
          ReleasedGil released;
          if (!thread) {
            out = exercise(std::move(copy), xv, uv, calls, kind);
          } else {
            std::exception_ptr error;
            std::thread worker([&, owned = std::move(copy)]() mutable {
              try {
                out = exercise(std::move(owned), xv, uv, calls, kind);
              } catch (abi::__forced_unwind&) {
                throw;  // a thread ended by the interpreter's exit (gil.hpp) must unwind
              } catch (...) {
                error = std::current_exception();
              }
            });
            worker.join();
            if (error) std::rethrow_exception(error);
          }
        }
        py::object result;
        if (kind == 'j')
          result = py::make_tuple(to_numpy(std::move(out.A), false), to_numpy(std::move(out.B), false));
        else if (kind == 'c')
          result = to_numpy(std::move(out.A), false);
        else
          result = to_numpy(std::move(out.v), true);
        return py::make_tuple(result, out.ns_per_call);
      },
      py::arg("model"), py::arg("x"), py::arg("u"), py::arg("calls") = 1, py::arg("what") = "step",
      py::arg("thread") = false,
      R"doc(Testing and benchmark hook: evaluates a copy of `model` (a DynamicModel, or a callable returning
one, whose result is dropped before the copy is used) `calls` times from C++ with the GIL released,
as a solver would, in a new C++ thread if `thread`; the copy is destroyed there. Returns (the last
result, nanoseconds per call).)doc");
}

}  // namespace sasc::bind
