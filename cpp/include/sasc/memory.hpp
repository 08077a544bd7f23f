#pragma once
/// \file memory.hpp
/// Up-front memory checks: the bytes a solver's workspace will hold, against the bytes this
/// process can still get. A run-time-sized model makes a solver's workspace grow as N nx^2 (an
/// (nx, nx) Jacobian per time step): nx = 300 and N = 2e4 is 14 GB a matrix per step. Each solver
/// computes what it will allocate and refuses, before allocating it, a workspace that cannot fit,
/// with a std::invalid_argument that says how much it would need.

#include <Eigen/Core>
#include <string>

namespace sasc {

/// Bytes this process can still allocate: the least of /proc/meminfo's MemAvailable, the
/// address-space limit (RLIMIT_AS, `ulimit -v`) less the address space in use, and a cgroup's
/// memory.max less its memory.current; +inf when none is known.
double available_memory_bytes();

/// "1234 MB" (rounded up).
std::string megabytes(double bytes);

/// Throws std::invalid_argument "<params>: <what> needs about X MB, more than the Y MB available;
/// <advice>" when `bytes` exceeds available_memory_bytes().
void require_memory(const std::string& params, const std::string& what, double bytes, const std::string& advice);

/// Bytes of one Eigen object of type T with `rows` x `cols` entries: sizeof(T), and for a
/// run-time-sized one its heap block too (with the allocator's 16-byte header).
template <class T>
double object_bytes(Eigen::Index rows, Eigen::Index cols = 1) noexcept {
  if constexpr (T::SizeAtCompileTime == Eigen::Dynamic) {
    return double(sizeof(T)) + double(rows) * double(cols) * sizeof(typename T::Scalar) + 16.0;
  } else {
    return double(sizeof(T));
  }
}

/// Bytes of a trajectory (std::vector) of n such objects.
template <class T>
double trajectory_bytes(double n, Eigen::Index rows, Eigen::Index cols = 1) noexcept {
  return n * object_bytes<T>(rows, cols);
}

}  // namespace sasc
