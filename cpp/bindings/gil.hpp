#pragma once
// Running C++ with the GIL released, safely: in any thread, while the interpreter shuts down, and
// with Ctrl-C polled from the main thread.

#include <pybind11/pybind11.h>

#include "sasc/types.hpp"

namespace sasc::bind {

namespace py = pybind11;

/// True once the interpreter has started to shut down (readable without the GIL).
bool python_finalizing() noexcept;
/// True in the interpreter's main thread, the only one that handles signals (needs the GIL the
/// first time it is called, not after).
bool in_main_thread();

/// Releases the GIL for its lifetime, like py::gil_scoped_release, with one difference that keeps
/// the process alive. When the interpreter exits while a daemon thread computes, CPython 3.11 ends
/// a thread that asks for the GIL back with pthread_exit, whose forced unwind through a noexcept
/// destructor (py::gil_scoped_release's) calls std::terminate: "terminate called without an active
/// exception", rc 134. Here, a thread that finds the interpreter finalizing does not ask for the GIL
/// again: it parks until the process exits (the interpreter is going away and nothing waits for a
/// daemon thread). The destructor may let a forced unwind through (noexcept(false)) for the window
/// where finalization starts while the thread waits for the GIL.
class ReleasedGil {
 public:
  ReleasedGil();
  ~ReleasedGil() noexcept(false);
  ReleasedGil(const ReleasedGil&) = delete;
  ReleasedGil& operator=(const ReleasedGil&) = delete;

 private:
  bool main_;
  PyThreadState* state_;
};

/// An InterruptCheck for computations that run inside a ReleasedGil. In the main thread, at most
/// every 50 ms it takes the GIL and runs Python's signal handlers (PyErr_CheckSignals): true once
/// one raised, e.g. KeyboardInterrupt on Ctrl-C. Signals reach only the main thread, so in any
/// other thread it never takes the GIL (nothing to poll there) and is true only once the
/// interpreter is finalizing, so that a daemon thread's work stops instead of running on.
/// Construct it with the GIL held; it checks which thread runs it at each call.
InterruptCheck python_interrupt();

/// With the GIL held, after a computation stopped because python_interrupt() returned true: raises
/// the pending Python exception (KeyboardInterrupt if none is pending).
[[noreturn]] void raise_interrupt();

}  // namespace sasc::bind
