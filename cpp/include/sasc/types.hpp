#pragma once
/// \file types.hpp
/// What every part of the core shares: the forced-inline marker, trajectories of fixed-size Eigen
/// vectors and the interrupt check. Each model's own types come from ModelTypes (model.hpp).

#include <Eigen/Core>
#include <functional>
#include <vector>

/// For the few small functions of the hot loops that GCC leaves out of line even with link-time
/// optimisation (the model evaluation, sin_cos); the profile showed the calls themselves.
#if defined(__GNUC__) || defined(__clang__)
#define SASC_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define SASC_ALWAYS_INLINE inline
#endif

namespace sasc {

/// Aligned std::vector for fixed-size Eigen members (one entry per time step).
template <class T>
using Trajectory = std::vector<T, Eigen::aligned_allocator<T>>;

/// Polled by the solvers once per iteration; returning true stops the solve with status
/// "interrupted" (the Python bindings poll Python's signal handlers here, so Ctrl-C works).
using InterruptCheck = std::function<bool()>;

}  // namespace sasc
