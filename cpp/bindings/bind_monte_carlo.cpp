// The Monte Carlo runner's limits and memory estimate (monte_carlo.hpp) and the finite-horizon LQR
// (lqr.hpp); the runner itself, the EKF and the simulation are bound per model by bind_plant.hpp.

#include <pybind11/stl.h>

#include <thread>

#include "convert.hpp"
#include "gil.hpp"
#include "sasc/cartpole.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/validate.hpp"

namespace sasc::bind {

void bind_monte_carlo(py::module_& m) {
  m.def(
      "solve_finite_horizon",
      [](const py::object& A, const py::object& B, const py::object& Q, double r, const py::object& S, int N) {
        const FiniteHorizonLqr<CartPole> sol = solve_finite_horizon<CartPole>(
            as_matrix(A, "A", 4, 4), as_matrix(B, "B", 4, 1), as_matrix(Q, "Q", 4, 4), CartPole::MatUU::Constant(r),
            as_matrix(S, "S", 4, 4), N);
        py::array_t<double> K({py::ssize_t(N), py::ssize_t(kNx)});
        py::array_t<double> P({py::ssize_t(N + 1), py::ssize_t(kNx), py::ssize_t(kNx)});
        for (int k = 0; k < N; ++k) Eigen::Map<RowX>(K.mutable_data() + k * kNx) = sol.K[k];
        for (int k = 0; k <= N; ++k) Eigen::Map<MatXX>(P.mutable_data() + k * kNx * kNx) = sol.P[k];  // symmetric
        py::dict d;
        d["K"] = K;
        d["P"] = P;
        return d;
      },
      py::arg("A"), py::arg("B"), py::arg("Q"), py::arg("r"), py::arg("S"), py::arg("N"),
      "Finite-horizon LQR, stage cost 0.5 x'Qx + 0.5 r u^2, terminal 0.5 x'Sx: K (N, 4), P (N+1, 4, 4).");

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
