#pragma once
// Running C++ with the GIL released, safely: in any thread, while the interpreter shuts down, and
// with Ctrl-C polled from the main thread.

#include <pybind11/pybind11.h>

#include <mutex>
#include <utility>

#include "sasc/types.hpp"

namespace sasc::bind {

namespace py = pybind11;

/// True once the interpreter has started to shut down (readable without the GIL).
bool python_finalizing() noexcept;
/// The interpreter's exit, seen from a thread Python did not start (a solver's worker).
///
/// When CPython 3.11 starts to finalize, a thread that waits for the GIL inside Python code (a
/// model's callback, run from a worker) is ended by pthread_exit, and the forced unwind through the
/// callback's GIL guard aborts the process ("PyEval_SaveThread: the function must be called with
/// the GIL held"), or it crashes. So the module registers an atexit hook (which runs before
/// finalization starts) that closes a gate: from then on no foreign use of Python begins, and the
/// hook waits, with the GIL released, for those in progress to end.
///
/// A PythonUse is one such use, by a thread that does not hold the GIL: construct it before taking
/// the GIL, test it (false: the gate is closed, do not touch Python), and let it go after the GIL
/// is released again.
class PythonUse {
 public:
  PythonUse() noexcept;
  ~PythonUse();
  PythonUse(const PythonUse&) = delete;
  PythonUse& operator=(const PythonUse&) = delete;
  explicit operator bool() const noexcept { return admitted_; }

 private:
  bool admitted_;
};
/// True once the atexit hook has run (or the interpreter is finalizing): no new use of Python.
bool python_exiting() noexcept;
/// Registers the atexit hook (module initialisation, with the GIL).
void register_exit_gate(py::module_& m);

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

/// An object several Python threads may call, such as an MpcController (whose warm start, buffers
/// and counters every call changes): each call runs under its lock, with the GIL released while it
/// waits for the lock and while it runs, so a waiting thread never holds the GIL and a running one
/// (a Python model's callbacks take it back) can always get it.
template <class T>
class SharedController {
 public:
  SharedController(T value, Eigen::Index nx) : value_(std::move(value)), nx_(nx) {}
  /// The state size, fixed at construction: read without the lock.
  Eigen::Index nx() const noexcept { return nx_; }
  template <class Fn>
  auto locked(Fn&& fn) {
    ReleasedGil released;
    std::lock_guard<std::mutex> guard(mutex_);  // unlocked before the GIL is taken back
    return fn(value_);
  }

 private:
  T value_;
  Eigen::Index nx_;
  std::mutex mutex_;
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
