// Objects made by T.__new__(T) without T.__init__: pybind11 gives them no C++ value, and on their
// first method call allocates one it never constructs (type_caster_generic::load_value), so the
// method reads raw memory. Every bound class refuses such objects (uninitialised_refused()).
#pragma once

#include <pybind11/pybind11.h>

#include <cstring>

namespace sasc::bind {

namespace py = pybind11;

/// Whether the object's C++ values were constructed: by __init__ (or __setstate__), which makes the
/// holder; an object that refers to a member of another (a settings struct's nested struct) is not
/// owned and has no holder, but its value is the member.
inline bool initialised(PyObject* self) {
  auto* inst = reinterpret_cast<py::detail::instance*>(self);
  if (!inst->owned) return true;
  for (const auto& v_h : py::detail::values_and_holders(inst))
    if (!v_h.holder_constructed()) return false;
  return true;
}

/// The attribute lookup of the bound classes: the usual one, but an object that was not initialised
/// gives only __class__, __init__ and __setstate__ (unpickling makes the object with __new__ and
/// constructs it in __setstate__); every other attribute raises TypeError.
inline PyObject* initialised_getattro(PyObject* self, PyObject* name) {
  if (!initialised(self)) {
    const char* s = PyUnicode_AsUTF8(name);
    if (s == nullptr) return nullptr;
    if (std::strcmp(s, "__class__") != 0 && std::strcmp(s, "__init__") != 0 && std::strcmp(s, "__setstate__") != 0) {
      PyErr_Format(PyExc_TypeError,
                   "this %s object was made by __new__ without __init__ and holds no value: create it by "
                   "calling the class (reading .%s)",
                   Py_TYPE(self)->tp_name, s);
      return nullptr;
    }
  }
  return PyObject_GenericGetAttr(self, name);
}

inline void refuse_uninitialised(PyHeapTypeObject* heap_type) { heap_type->ht_type.tp_getattro = &initialised_getattro; }

/// The py::class_ extra that installs initialised_getattro.
inline py::custom_type_setup uninitialised_refused() { return py::custom_type_setup(&refuse_uninitialised); }

/// The value of `self` for a method Python calls through a type slot (__repr__), which does not
/// pass through the attribute lookup: TypeError when `self` was not initialised.
template <class T>
const T& initialised_value(const py::object& self) {
  if (!initialised(self.ptr()))
    throw py::type_error(std::string("this ") + Py_TYPE(self.ptr())->tp_name +
                         " object was made by __new__ without __init__ and holds no value: create it by calling the class");
  return self.cast<const T&>();
}

}  // namespace sasc::bind
