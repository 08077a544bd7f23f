// Bindings for the solvers: SASC (sasc.hpp), iLQR (ilqr.hpp), the DARE (lqr.hpp) and the
// estimator alone (estimator.hpp). The Python layer (sasc.solve, sasc.estimate) builds results from these.

#include <pybind11/stl.h>

#include <iterator>

#include "convert.hpp"
#include "gil.hpp"
#include "sasc/estimator.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/sasc.hpp"
#include "sasc/validate.hpp"

namespace sasc::bind {

namespace {

py::dict history_dict(const std::vector<IterationRecord>& h) {
  const auto n = static_cast<py::ssize_t>(h.size());
  py::array_t<double> cost(n), grad(n), dx(n), du(n), dv(n), a1(n), a2(n), mse(n);
  py::array_t<int> mixing(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    cost.mutable_data()[i] = h[i].cost;
    grad.mutable_data()[i] = h[i].grad_norm;
    dx.mutable_data()[i] = h[i].dx;
    du.mutable_data()[i] = h[i].du;
    dv.mutable_data()[i] = h[i].dv;
    a1.mutable_data()[i] = h[i].a1;
    a2.mutable_data()[i] = h[i].a2;
    mse.mutable_data()[i] = h[i].mse;
    mixing.mutable_data()[i] = h[i].mixing;
  }
  py::dict d;
  d["cost"] = cost;
  d["grad_norm"] = grad;
  d["dx"] = dx;
  d["du"] = du;
  d["dv"] = dv;
  d["a1"] = a1;
  d["a2"] = a2;
  d["mse"] = mse;
  d["mixing"] = mixing;
  return d;
}

py::array_t<double> rows_to_array(const Trajectory<RowX>& rows) {
  py::array_t<double> out({static_cast<py::ssize_t>(rows.size()), py::ssize_t(kNx)});
  for (std::size_t k = 0; k < rows.size(); ++k)
    for (int j = 0; j < kNx; ++j) out.mutable_data()[k * kNx + j] = rows[k](j);
  return out;
}

}  // namespace

void bind_solvers(py::module_& m) {
  py::class_<SascSolver>(m, "SascSolver", "The SASC iteration of paper section 3.4 (use sasc.solve).")
      .def(py::init([](const CartPole& model, const py::object& G, const py::object& Q_w, const py::object& R_eta,
                       const py::object& M0, const py::object& x0, int N, const py::object& Q, double R,
                       const py::object& S, const SascSettings& settings) {
             SascSettings s = settings;
             s.interrupt = python_interrupt();
             SascProblem p = read_problem(model.params(), x0, N, Q, R, S);
             p.noise = read_noise(G, Q_w, R_eta, M0);
             return SascSolver(p, s);
           }),
           py::kw_only(), py::arg("model"), py::arg("G"), py::arg("Q_w"), py::arg("R_eta"), py::arg("M0"),
           py::arg("x0"), py::arg("N"), py::arg("Q"), py::arg("R"), py::arg("S"),
           py::arg_v("settings", SascSettings{}, "SascSettings()"),
           "The problem's arrays (checked here) and a SascSettings (checked by validate).")
      .def(
          "solve",
          [](SascSolver& s) {
            SascStatus status;
            {
              ReleasedGil released;
              status = s.solve();
            }
            if (status == SascStatus::kInterrupted) raise_interrupt();
            return std::string(status_name(status));
          },
          "Run the iteration with the GIL released; Ctrl-C raises KeyboardInterrupt within about 50 ms "
          "plus one iteration.")
      .def(
          "cost_and_gradient",
          [](SascSolver& s, const py::object& v) {
            Eigen::VectorXd grad;
            const double J = s.cost_and_gradient(as_vector(v, "v", -1), grad);
            return py::make_tuple(J, to_array(grad));
          },
          py::arg("v"), "Noise-free J(v) and its costate gradient dJ/dv (estimator at its fixed point).")
      .def_property_readonly("x_true", [](const SascSolver& s) { return to_array(s.pass().x_true); })
      .def_property_readonly("x_hat", [](const SascSolver& s) { return to_array(s.pass().x_hat); })
      .def_property_readonly("x_bar", [](const SascSolver& s) { return to_array(s.pass().x_bar); })
      .def_property_readonly("costate", [](const SascSolver& s) { return to_array(s.pass().p); })
      .def_property_readonly("y", [](const SascSolver& s) { return to_array(s.pass().y); })
      .def_property_readonly("y_hat", [](const SascSolver& s) { return to_array(s.pass().y_hat); })
      .def_property_readonly(
          "y_bar",
          [](const SascSolver& s) {
            // Output equation (39): ybar(k) = h(xbar(k)), the model's output map over the state sweep.
            const Trajectory<State>& x_bar = s.pass().x_bar;
            Trajectory<Output> y_bar(x_bar.size());
            for (std::size_t k = 0; k < x_bar.size(); ++k) y_bar[k] = CartPole::output(x_bar[k]);
            return to_array(y_bar);
          },
          "Output equation (39): h(x_bar(k)), (N+1, 2).")
      .def_property_readonly("u", [](const SascSolver& s) { return to_array(s.pass().u); })
      .def_property_readonly("dH_du", [](const SascSolver& s) { return to_array(s.pass().grad); })
      .def_property_readonly("v", [](const SascSolver& s) { return to_array(s.v()); })
      .def_property_readonly("cost", [](const SascSolver& s) { return s.pass().cost; })
      .def_property_readonly("K", [](const SascSolver& s) { return to_array(Eigen::VectorXd(s.K().transpose())); })
      .def_property_readonly("P", [](const SascSolver& s) { return to_array(Eigen::MatrixXd(s.lqr().P)); })
      .def_property_readonly("mse_measured", &SascSolver::mse_measured)
      .def_property_readonly("mse_true", &SascSolver::mse_true)
      .def_property_readonly("est_rmse", [](const SascSolver& s) { return to_array(Eigen::VectorXd(s.est_rmse())); })
      .def_property_readonly("est_rmse_total", &SascSolver::est_rmse_total)
      .def_property_readonly("cost_mean", &SascSolver::cost_mean)
      .def_property_readonly("cost_std", &SascSolver::cost_std)
      .def_property_readonly("iterations", &SascSolver::iterations)
      .def_property_readonly("elapsed_s", &SascSolver::elapsed_s)
      .def_property_readonly("status", [](const SascSolver& s) { return std::string(status_name(s.status())); })
      .def_property_readonly("message", &SascSolver::message)
      .def_property_readonly("history", [](const SascSolver& s) { return history_dict(s.history()); });

  py::class_<IlqrSolver>(m, "IlqrSolver", "iLQR (Gauss-Newton DDP) on the noise-free problem.")
      .def(py::init([](const CartPole& model, const py::object& x0, int N, const py::object& Q, double R,
                       const py::object& S, const IlqrSettings& settings) {
             const SascProblem p = read_problem(model.params(), x0, N, Q, R, S);
             IlqrSettings s = settings;
             s.interrupt = python_interrupt();
             return IlqrSolver(p, s);
           }),
           py::kw_only(), py::arg("model"), py::arg("x0"), py::arg("N"), py::arg("Q"), py::arg("R"), py::arg("S"),
           py::arg_v("settings", IlqrSettings{}, "IlqrSettings()"))
      .def(
          "solve",
          [](IlqrSolver& s, const py::object& u_init) {
            Eigen::VectorXd u;
            if (!u_init.is_none()) u = as_vector(u_init, "u_init", -1);
            SascStatus status;
            {
              ReleasedGil released;
              status = s.solve(u_init.is_none() ? nullptr : &u);
            }
            if (status == SascStatus::kInterrupted) raise_interrupt();
            return std::string(status_name(status));
          },
          py::arg("u_init") = py::none())
      .def_property_readonly("x", [](const IlqrSolver& s) { return to_array(s.x()); })
      .def_property_readonly("u", [](const IlqrSolver& s) { return to_array(s.u()); })
      .def_property_readonly("K", [](const IlqrSolver& s) { return rows_to_array(s.K()); })
      .def_property_readonly("cost", &IlqrSolver::cost)
      .def_property_readonly("cost_history", &IlqrSolver::cost_history)
      .def_property_readonly("iterations", &IlqrSolver::iterations)
      .def_property_readonly("elapsed_s", &IlqrSolver::elapsed_s)
      .def_property_readonly("status", [](const IlqrSolver& s) { return std::string(status_name(s.status())); })
      .def_property_readonly("message", &IlqrSolver::message);

  m.def(
      "solve_dare",
      [](const py::object& A, const py::object& B, const py::object& Q, double r) {
        const LqrSolution sol = solve_dare(as_matrix(A, "A", 4, 4), as_matrix(B, "B", 4, 1), as_matrix(Q, "Q", 4, 4), r);
        py::dict d;
        d["P"] = to_array(Eigen::MatrixXd(sol.P));
        d["K"] = to_array(Eigen::VectorXd(sol.K.transpose()));
        d["iterations"] = sol.iterations;
        d["converged"] = sol.converged;
        return d;
      },
      py::arg("A"), py::arg("B"), py::arg("Q"), py::arg("r"),
      "DARE for x+ = Ax + Bu with stage cost 0.5 x'Qx + 0.5 r u^2: dict of P (4, 4), K (4,) (u = -K x), "
      "iterations, converged.");

  m.def(
      "estimate",
      [](const CartPole& model, const py::object& M0, const py::object& R_eta, const py::object& x0,
         const py::object& y, const py::object& u, long long N, const SascSettings& s) {
        const MeasuredRun data = read_measured_run(y, u, N);
        Estimator est(as_matrix(M0, "M0", 4, 4), as_matrix(R_eta, "R_eta", 2, 2), static_cast<int>(data.u.size()),
                      s.estimator_rule, s.adam);
        const State x0bar = as_state(x0, "x0");
        EstimateRun run;
        {
          ReleasedGil released;
          run = run_estimator(model, est, x0bar, data.y, data.u, s.a1, s.eps, s.max_iter, s.explode,
                              python_interrupt(), s.initial_estimate);
        }
        if (run.interrupted) raise_interrupt();
        py::dict d;
        d["x_hat"] = to_array(run.x_hat);
        d["x_bar"] = to_array(run.x_bar);
        d["y"] = data.y_array;
        d["dx"] = run.dx;
        d["iterations"] = run.iterations;
        d["status"] = run.diverged ? "diverged" : (run.converged ? "converged" : "max_iterations");
        d["message"] = run.message;
        return d;
      },
      py::kw_only(), py::arg("model"), py::arg("M0"), py::arg("R_eta"), py::arg("x0"), py::arg("y"), py::arg("u"),
      py::arg("N") = -1, py::arg_v("settings", SascSettings{}, "SascSettings()"),
      "SA estimation alone (eqs. 29-32) of y (N+1, 2) under u (N,) with the estimator fields of `settings` "
      "(estimator_rule, adam, a1, eps, max_iter, explode, initial_estimate: xhat(0), eq. 40 for 'prior'); N, "
      "when given (the problem's horizon), only decides which of y and u a length mismatch blames. Returns x_hat, "
      "x_bar, y (as read), dx, iterations, status, message.");
}

}  // namespace sasc::bind
