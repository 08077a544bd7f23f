#include "gil.hpp"

#include <chrono>
#include <thread>

namespace sasc::bind {

bool python_finalizing() noexcept {
#if PY_VERSION_HEX >= 0x030D0000
  return Py_IsFinalizing() != 0;
#else
  return _Py_IsFinalizing() != 0;
#endif
}

namespace {
[[noreturn]] void park_until_exit() {
  for (;;) std::this_thread::sleep_for(std::chrono::hours(1));
}

/// The main thread's identifier, read (with the GIL) the first time; later calls need no GIL.
unsigned long main_thread_ident() {
  static const unsigned long ident =
      py::module_::import("threading").attr("main_thread")().attr("ident").cast<unsigned long>();
  return ident;
}

}  // namespace

bool in_main_thread() { return PyThread_get_thread_ident() == main_thread_ident(); }

ReleasedGil::ReleasedGil() : main_(in_main_thread()), state_(PyEval_SaveThread()) {}

ReleasedGil::~ReleasedGil() noexcept(false) {
  // The main thread is the one that finalizes: it always gets the GIL back.
  if (!main_ && python_finalizing()) park_until_exit();
  PyEval_RestoreThread(state_);
}

InterruptCheck python_interrupt() {
  using clock = std::chrono::steady_clock;
  main_thread_ident();  // read it now, with the GIL
  return [last = clock::now()]() mutable {
    if (!in_main_thread()) return python_finalizing();  // the thread that runs the check, not the maker
    const auto now = clock::now();
    if (now - last < std::chrono::milliseconds(50)) return false;
    last = now;
    py::gil_scoped_acquire gil;  // the main thread: the interpreter cannot be finalizing under it
    return PyErr_CheckSignals() != 0;
  };
}

void raise_interrupt() {
  if (!PyErr_Occurred()) PyErr_SetString(PyExc_KeyboardInterrupt, "the computation was interrupted");
  throw py::error_already_set();
}

}  // namespace sasc::bind
