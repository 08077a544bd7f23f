#pragma once
/// \file stop.hpp
/// A run's stop flag, seen by a run-time model's functions: while a RunStopScope lives in a thread
/// (a Monte Carlo worker's), DynamicModel's functions look at the flag before each call and throw
/// RunStopped instead of calling once it is set. A worker of a stopped run then ends at its next
/// model call, not up to 1024 time steps later, and a user's Python function is not called again
/// once the run that calls it was interrupted (issue 22, item 11).

#include <atomic>
#include <stdexcept>

namespace sasc {

/// Thrown in place of a run-time model's function call once the thread's run has been stopped.
class RunStopped : public std::runtime_error {
 public:
  RunStopped() : std::runtime_error("the run was stopped") {}
};

namespace detail {
inline thread_local const std::atomic<bool>* run_stop = nullptr;
}  // namespace detail

/// Makes `stop` this thread's run stop flag while it lives (scopes nest).
class RunStopScope {
 public:
  explicit RunStopScope(const std::atomic<bool>* stop) noexcept : previous_(detail::run_stop) { detail::run_stop = stop; }
  ~RunStopScope() { detail::run_stop = previous_; }
  RunStopScope(const RunStopScope&) = delete;
  RunStopScope& operator=(const RunStopScope&) = delete;

 private:
  const std::atomic<bool>* previous_;
};

/// Throws RunStopped when this thread's run has been stopped.
inline void throw_if_run_stopped() {
  const std::atomic<bool>* stop = detail::run_stop;
  if (stop != nullptr && stop->load(std::memory_order_relaxed)) throw RunStopped();
}

}  // namespace sasc
