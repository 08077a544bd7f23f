// Bindings for the baselines' pieces that run on data or in the loop: the linear model, the EKF
// (ekf.hpp), the finite-horizon LQR (lqr.hpp) and the Monte Carlo runner (monte_carlo.hpp).

#include <pybind11/stl.h>

#include <thread>

#include "convert.hpp"
#include "gil.hpp"
#include "sasc/ekf.hpp"
#include "sasc/linear_model.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/validate.hpp"

namespace sasc::bind {

namespace {

Trajectory<RowX> read_rows(const py::object& obj, const std::string& name, int N) {
  const Eigen::MatrixXd m = as_matrix(obj, name, N, kNx);
  Trajectory<RowX> rows(N);
  for (int k = 0; k < N; ++k) rows[k] = m.row(k);
  return rows;
}

Trajectory<State> read_states(const py::object& obj, const std::string& name, int rows) {
  const Eigen::MatrixXd m = as_matrix(obj, name, rows, kNx);
  Trajectory<State> out(rows);
  for (int k = 0; k < rows; ++k) out[k] = m.row(k).transpose();
  return out;
}

/// The filter's estimates xhat(0..N) and its priors xbar(0) = x0bar, xbar(k) = f(xhat(k-1), u(k-1)).
template <class Model>
std::pair<Trajectory<State>, Trajectory<State>> ekf_run(const Model& model, Ekf& ekf, const State& x0bar,
                                                         const Trajectory<Output>& y, const Eigen::VectorXd& u) {
  Trajectory<State> xhat(y.size()), xbar(y.size());
  xbar[0] = x0bar;
  xhat[0] = ekf.start(x0bar, y[0]);
  for (std::size_t k = 1; k < y.size(); ++k) {
    xbar[k] = model.step(xhat[k - 1], u(k - 1));
    xhat[k] = ekf.step(model, u(k - 1), y[k]);
  }
  return {xhat, xbar};
}

template <class Fn>
auto with_model(const py::object& model, Fn&& fn) {
  if (py::isinstance<CartPole>(model)) return fn(model.cast<const CartPole&>());
  if (py::isinstance<LinearModel>(model)) return fn(model.cast<const LinearModel&>());
  throw std::invalid_argument("model must be a sasc.CartPole or sasc.LinearModel");
}

}  // namespace

void bind_monte_carlo(py::module_& m) {
  py::class_<LinearModel>(m, "LinearModel", "Linear discrete model x(k+1) = A x(k) + B u(k) (A (4, 4), B (4,) or (4, 1)).")
      .def(py::init([](const py::object& A, const py::object& B) {
             Array b = as_array(B, "B");
             const Eigen::VectorXd bv = b.ndim() == 2 ? Eigen::VectorXd(as_matrix(B, "B", 4, 1).col(0)) : as_vector(B, "B", 4);
             return LinearModel(as_matrix(A, "A", 4, 4), bv);
           }),
           py::arg("A"), py::arg("B"))
      .def_static(
          "linearize",
          [](const CartPole& model, const py::object& x, const py::object& u) {
            return LinearModel::linearize(model, as_state(x, "x"), as_scalar(u, "u"));
          },
          py::arg("model"), py::arg("x"), py::arg("u"), "The linearisation of a CartPole's discrete map at (x, u).")
      .def_property_readonly("A", [](const LinearModel& l) { return to_array(Eigen::MatrixXd(l.A())); })
      .def_property_readonly("B", [](const LinearModel& l) { return to_array(Eigen::MatrixXd(l.B())); })
      .def(
          "step",
          [](const LinearModel& l, const py::object& x, const py::object& u) {
            return to_array(Eigen::VectorXd(l.step(as_state(x, "x"), as_scalar(u, "u"))));
          },
          py::arg("x"), py::arg("u"));

  m.def(
      "solve_finite_horizon",
      [](const py::object& A, const py::object& B, const py::object& Q, double r, const py::object& S, int N) {
        const FiniteHorizonLqr sol =
            solve_finite_horizon(as_matrix(A, "A", 4, 4), as_matrix(B, "B", 4, 1), as_matrix(Q, "Q", 4, 4), r,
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

  m.def(
      "run_ekf",
      [](const py::object& model, const py::object& M0, const py::object& Q_proc, const py::object& R_eta,
         const py::object& x0, const py::object& y, const py::object& u, long long N) {
        const MeasuredRun data = read_measured_run(y, u, N);
        for (std::size_t k = 0; k < data.y.size(); ++k)
          require_bounded("y(" + std::to_string(k) + ")", data.y[k], SascSettings{}.explode);
        // Q_proc is the user's G Q_w G', named so in the messages.
        Ekf ekf(as_matrix(M0, "M0", 4, 4), as_matrix(Q_proc, "G Q_w G'", 4, 4), as_matrix(R_eta, "R_eta", 2, 2));
        const State x0bar = as_state(x0, "x0");
        const auto [xhat, xbar] =
            with_model(model, [&](const auto& mdl) { return ekf_run(mdl, ekf, x0bar, data.y, data.u); });
        py::dict d;
        d["x_hat"] = to_array(xhat);
        d["x_bar"] = to_array(xbar);
        d["y"] = data.y_array;
        return d;
      },
      py::kw_only(), py::arg("model"), py::arg("M0"), py::arg("Q_proc"), py::arg("R_eta"), py::arg("x0"), py::arg("y"),
      py::arg("u"), py::arg("N") = -1,
      "EKF of the outputs y (N+1, 2) under controls u (N,), process noise Q_proc = G Q_w G': dict of x_hat and "
      "x_bar (N+1, 4) and y (as read). N, when given (the problem's horizon), only decides which of y and u a "
      "length mismatch blames.");

  m.def("hardware_threads", [] { return std::max(1u, std::thread::hardware_concurrency()); });

  m.def(
      "monte_carlo_memory_bytes",
      [](int N, long episodes, int threads) { return monte_carlo_memory_bytes(N, episodes, threads); },
      py::arg("N"), py::arg("episodes"), py::arg("threads"),
      "Bytes a Monte Carlo run holds in the core at its peak (the caller's copies of the results not counted).");

  m.def(
      "monte_carlo",
      [](const py::object& model, const py::object& G, const py::object& Q_w, const py::object& R_eta,
         const py::object& M0, const py::object& x0, int N, const py::object& Q, double R, const py::object& S,
         const py::object& u_ff, const py::object& K, const py::object& x_ref, const MonteCarloSettings& settings,
         const py::object& progress) {
        if (N < 1) throw std::invalid_argument("N must be >= 1, got " + std::to_string(N));
        SascProblem p = read_problem(CartPoleParams{}, x0, N, Q, R, S);  // the plant is `model`
        p.noise = read_noise(G, Q_w, R_eta, M0);
        AffinePolicy policy{as_vector(u_ff, "policy u_ff", N), read_rows(K, "policy K", N),
                            read_states(x_ref, "policy x_ref", N)};
        MonteCarloSettings s = settings;
        s.interrupt = python_interrupt();
        // Progress only from the main thread: elsewhere the GIL is not taken during the run at all.
        if (!progress.is_none() && in_main_thread())
          s.progress = [&progress](long done) {
            py::gil_scoped_acquire gil;
            progress(done);
          };
        MonteCarloResult r = with_model(model, [&](const auto& mdl) {
          ReleasedGil released;
          return run_monte_carlo(mdl, p, policy, s);
        });
        if (r.interrupted) raise_interrupt();
        py::dict d;
        d["cost"] = to_array(r.cost);
        d["est_rmse"] = to_array(r.est_rmse);
        py::array_t<bool> fell(s.episodes), finite(s.episodes);
        std::copy(r.fell.begin(), r.fell.end(), fell.mutable_data());
        std::copy(r.finite.begin(), r.finite.end(), finite.mutable_data());
        d["fell"] = fell;
        d["finite"] = finite;
        d["sum_x"] = to_array(r.sum_x);
        d["sum_x2"] = to_array(r.sum_x2);
        d["sum_u"] = to_array(r.sum_u);
        d["sum_u2"] = to_array(r.sum_u2);
        d["finite_count"] = r.finite_count;
        return d;
      },
      py::kw_only(), py::arg("model"), py::arg("G"), py::arg("Q_w"), py::arg("R_eta"), py::arg("M0"), py::arg("x0"),
      py::arg("N"), py::arg("Q"), py::arg("R"), py::arg("S"), py::arg("u_ff"), py::arg("K"), py::arg("x_ref"),
      py::arg_v("settings", MonteCarloSettings{}, "MonteCarloSettings()"), py::arg("progress") = py::none(),
      "Run the episodes in the core with the GIL released; `progress(done)` is called about every 50 ms "
      "(main thread only) and Ctrl-C raises KeyboardInterrupt within about 0.1 s.");
}

}  // namespace sasc::bind
