#include "gil.hpp"

#include <atomic>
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
std::atomic<bool> gate_closed{false};
std::atomic<long> uses_in_progress{0};
}  // namespace

PythonUse::PythonUse() noexcept {
  // Counted first, then the gate read (both sequentially consistent): either this use sees the
  // gate closed, or the hook sees it counted and waits for it.
  uses_in_progress.fetch_add(1);
  admitted_ = !gate_closed.load() && !python_finalizing();
  if (!admitted_) uses_in_progress.fetch_sub(1);
}

PythonUse::~PythonUse() {
  if (admitted_) uses_in_progress.fetch_sub(1);
}

bool python_exiting() noexcept { return gate_closed.load() || python_finalizing(); }

void register_exit_gate(py::module_&) {
  const py::cpp_function close([]() {
    gate_closed.store(true);
    // With the GIL released, so that a callback in progress can finish. Bounded: a callback that
    // blocks for ever must not hang the exit (after 10 s the exit goes on as before the gate).
    py::gil_scoped_release released;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (uses_in_progress.load() > 0 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  py::module_::import("atexit").attr("register")(close);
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
  // The main thread is the one that finalizes: it always gets the GIL back. Another thread parks
  // once the exit gate is closed: only daemon threads are left then, and none may run Python again
  // (a computation it ran, stopped by a callback the gate refused, ends here, not in a traceback).
  if (!main_ && python_exiting()) park_until_exit();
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
