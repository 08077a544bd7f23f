// The Monte Carlo runner's memory estimate and the machine's threads (monte_carlo.hpp); the runner
// itself, the EKF, the simulation and the finite-horizon LQR are bound per model by bind_plant.hpp.

#include <pybind11/stl.h>

#include <thread>

#include "convert.hpp"
#include "gil.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/validate.hpp"

namespace sasc::bind {

void bind_monte_carlo(py::module_& m) {
  m.def("hardware_threads", [] { return std::max(1u, std::thread::hardware_concurrency()); });

  m.def(
      "monte_carlo_memory_bytes",
      [](int N, long episodes, int threads, int nx, int nu) {
        return monte_carlo_memory_bytes(N, episodes, threads, nx, nu);
      },
      py::kw_only(), py::arg("N"), py::arg("episodes"), py::arg("threads"), py::arg("nx"), py::arg("nu"),
      "Bytes a Monte Carlo run holds in the core at its peak (the caller's copies of the results not counted).");

}

}  // namespace sasc::bind
