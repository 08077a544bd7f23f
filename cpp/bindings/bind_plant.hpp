#pragma once
// The solvers for one model, bound once as a template: `bind_plant<Model>(m, "CartPole")` adds the
// classes SascSolverCartPole and IlqrSolverCartPole and one overload, taking that model, of each
// factory function (SascSolver, IlqrSolver, estimate, run_ekf, simulate, monte_carlo,
// equilibrium_lqr). pybind11 picks the overload by the type of `model`, so a new plant is one call
// here and no dispatch on types anywhere.

#include <pybind11/stl.h>

#include <string>
#include <type_traits>

#include "gil.hpp"
#include "plant.hpp"
#include "sasc/ekf.hpp"
#include "sasc/estimator.hpp"
#include "sasc/ilqr.hpp"
#include "sasc/lqr.hpp"
#include "sasc/monte_carlo.hpp"
#include "sasc/mpc.hpp"
#include "sasc/sasc.hpp"
#include "sasc/validate.hpp"
#include "initialised.hpp"

namespace sasc::bind {

py::dict history_dict(const std::vector<IterationRecord>& h);

/// h(x(k)) for each state of a trajectory, (T, ny).
template <class Model>
py::array_t<double> outputs_of(const Model& model, const Trajectory<typename Model::State>& x) {
  Trajectory<typename Model::Output> y(x.size());
  for (std::size_t k = 0; k < x.size(); ++k) y[k] = model.output(x[k]);
  return trajectory_to_array(y, model.ny());
}

/// The per-episode state violations, zeros when the run kept none (no state bounds).
template <class Model>
py::array_t<double> state_violation_array(const MonteCarloResult<Model>& r, long episodes) {
  if (r.state_violation.size() == episodes) return to_array(r.state_violation);
  return to_array(Eigen::VectorXd(Eigen::VectorXd::Zero(episodes)));
}

/// Runs the Monte Carlo episodes of `policy` (an AffinePolicy or an MpcController) from Python:
/// Ctrl-C polled, `progress(done)` from the main thread only (elsewhere the GIL is not taken during
/// the run at all), the GIL released; returns the results as the dict monte_carlo documents.
template <class Model, class Policy>
py::dict run_monte_carlo_from_python(const SascProblem<Model>& p, const Policy& policy,
                                     const MonteCarloSettings& settings, const py::object& progress) {
  const int nx = p.model.nx(), nu = p.model.nu();
  MonteCarloSettings s = settings;
  s.interrupt = python_interrupt();
  if (!progress.is_none() && in_main_thread())
    s.progress = [&progress](long done) {
      py::gil_scoped_acquire gil;
      progress(done);
    };
  MonteCarloResult<Model> r;
  {
    ReleasedGil released;
    r = run_monte_carlo(p, policy, s);
  }
  if (r.interrupted) raise_interrupt();
  py::dict d;
  d["cost"] = to_array(r.cost);
  d["est_rmse"] = to_array(r.est_rmse);
  py::array_t<bool> fell(s.episodes), finite(s.episodes);
  std::copy(r.fell.begin(), r.fell.end(), fell.mutable_data());
  std::copy(r.finite.begin(), r.finite.end(), finite.mutable_data());
  d["fell"] = fell;
  d["finite"] = finite;
  d["sum_x"] = trajectory_to_array(r.sum_x, nx);
  d["ssd_x"] = trajectory_to_array(r.ssd_x, nx);
  d["sum_u"] = controls_to_array(r.sum_u, nu);
  d["ssd_u"] = controls_to_array(r.ssd_u, nu);
  d["finite_count"] = r.finite_count;
  d["state_violation"] = state_violation_array(r, s.episodes);
  if constexpr (!std::is_same_v<Policy, AffinePolicy<Model>>) {
    d["mpc_solves"] = r.policy.solves;
    d["mpc_iterations"] = r.policy.iterations;
    d["mpc_fallbacks"] = r.policy.fallbacks;
    d["mpc_seconds"] = r.policy.seconds;
  }
  return d;
}

template <class Model>
void bind_plant(py::module_& m, const std::string& suffix) {
  SASC_MODEL_TYPES(Model);
  using Solver = SascSolver<Model>;
  using Ilqr = IlqrSolver<Model>;
  const auto nx_of = [](const Solver& s) { return s.problem().model.nx(); };
  const auto nu_of = [](const Solver& s) { return s.problem().model.nu(); };

  py::class_<Solver>(m, ("SascSolver" + suffix).c_str(), uninitialised_refused(),
                     ("The SASC iteration of paper section 3.4 for the " + suffix + " model (use sasc.solve).").c_str())
      .def(
          "solve",
          [](Solver& s, const py::object& v_init) {
            Eigen::VectorXd v;
            if (!v_init.is_none()) v = read_controls(v_init, "v_init", s.problem().N, s.problem().model.nu());
            SascStatus status;
            {
              ReleasedGil released;
              status = s.solve(v_init.is_none() ? nullptr : &v);
            }
            if (status == SascStatus::kInterrupted) raise_interrupt();
            return std::string(status_name(status));
          },
          py::arg("v_init") = py::none(),
          "Run the iteration (from v = v_init, a warm start, when given) with the GIL released; Ctrl-C raises KeyboardInterrupt within about 50 ms "
          "plus one iteration.")
      .def(
          "cost_and_gradient",
          [](Solver& s, const py::object& v) {
            Eigen::VectorXd grad;
            const double J = s.cost_and_gradient(read_controls(v, "v", s.problem().N, s.problem().model.nu()), grad);
            return py::make_tuple(J, controls_to_array(grad, s.problem().model.nu()));
          },
          py::arg("v"), "Noise-free J(v) and its costate gradient dJ/dv (estimator at its fixed point).")
      .def_property_readonly("x_true", [nx_of](const Solver& s) { return trajectory_to_array(s.pass().x_true, nx_of(s)); })
      .def_property_readonly("x_hat", [nx_of](const Solver& s) { return trajectory_to_array(s.pass().x_hat, nx_of(s)); })
      .def_property_readonly("x_bar", [nx_of](const Solver& s) { return trajectory_to_array(s.pass().x_bar, nx_of(s)); })
      .def_property_readonly("costate", [nx_of](const Solver& s) { return trajectory_to_array(s.pass().p, nx_of(s)); })
      .def_property_readonly("y", [](const Solver& s) { return trajectory_to_array(s.pass().y, s.problem().model.ny()); })
      .def_property_readonly("y_hat", [](const Solver& s) { return trajectory_to_array(s.pass().y_hat, s.problem().model.ny()); })
      .def_property_readonly(
          "y_bar",
          [](const Solver& s) {
            // Output equation (39): ybar(k) = h(xbar(k)), the model's output map over the state sweep.
            const Trajectory<State>& x_bar = s.pass().x_bar;
            Trajectory<Output> y_bar(x_bar.size());
            for (std::size_t k = 0; k < x_bar.size(); ++k) y_bar[k] = s.problem().model.output(x_bar[k]);
            return trajectory_to_array(y_bar, s.problem().model.ny());
          },
          "Output equation (39): h(x_bar(k)), (N+1, ny).")
      .def_property_readonly("u", [nu_of](const Solver& s) { return controls_to_array(s.pass().u, nu_of(s)); })
      .def_property_readonly("dH_du", [nu_of](const Solver& s) { return controls_to_array(s.pass().grad, nu_of(s)); })
      .def_property_readonly("v", [nu_of](const Solver& s) { return controls_to_array(s.v(), nu_of(s)); })
      .def_property_readonly("cost", [](const Solver& s) { return s.pass().cost; })
      .def_property_readonly("K",
                             [nu_of](const Solver& s) {
                               // One input: the row K as an (nx,) vector (u = v - K . (xhat - x_eq)).
                               if (nu_of(s) == 1) return to_array(Eigen::VectorXd(s.K().row(0).transpose()));
                               return matrix_to_array(s.K());
                             },
                             "Feedback gain of the stabilized variant (zeros for open loop), applied as "
                             "u = v - K (x_hat - x_eq): (nx,) for one input, else (nu, nx).")
      .def_property_readonly("P", [](const Solver& s) { return matrix_to_array(s.lqr().P); })
      .def_property_readonly("mse_measured", &Solver::mse_measured)
      .def_property_readonly("mse_true", &Solver::mse_true)
      .def_property_readonly("est_rmse", [](const Solver& s) { return to_array(Eigen::VectorXd(s.est_rmse())); })
      .def_property_readonly("est_rmse_total", &Solver::est_rmse_total)
      .def_property_readonly("cost_mean", &Solver::cost_mean)
      .def_property_readonly("cost_std", &Solver::cost_std)
      .def_property_readonly("iterations", &Solver::iterations)
      .def_property_readonly("elapsed_s", &Solver::elapsed_s)
      .def_property_readonly("status", [](const Solver& s) { return std::string(status_name(s.status())); })
      .def_property_readonly("message", &Solver::message)
      .def_property_readonly("control_violation", &Solver::control_violation,
                             "Largest violation of the control bounds by u (0 within them).")
      .def_property_readonly("state_violation", &Solver::state_violation,
                             "Largest violation of the state bounds by x_bar, the state sweep (0 within them).")
      .def_property_readonly("history", [](const Solver& s) { return history_dict(s.history()); });

  m.def(
      "SascSolver",
      [](const Model& model, const py::object& G, const py::object& Q_w, const py::object& R_eta, const py::object& M0,
         const py::object& x0, int N, const py::object& Q, const py::object& R, const py::object& S,
         const SascSettings& settings, const py::object& u_min, const py::object& u_max, const py::object& x_min,
         const py::object& x_max) {
        SascSettings s = settings;
        s.interrupt = python_interrupt();
        SascProblem<Model> p = read_problem(model, x0, N, Q, R, S, G, Q_w, R_eta, M0);
        read_bounds(p, u_min, u_max, x_min, x_max);
        return Solver(p, s);
      },
      py::kw_only(), py::arg("model"), py::arg("G"), py::arg("Q_w"), py::arg("R_eta"), py::arg("M0"), py::arg("x0"),
      py::arg("N"), py::arg("Q"), py::arg("R"), py::arg("S"), py::arg_v("settings", SascSettings{}, "SascSettings()"),
      py::arg("u_min") = py::none(), py::arg("u_max") = py::none(), py::arg("x_min") = py::none(),
      py::arg("x_max") = py::none(),
      "The problem's arrays (checked here, with the model's sizes), a SascSettings (checked by validate) and the "
      "bounds (None: none; a number, or (nu,) / (nx,) arrays with +-inf for no bound).");

  py::class_<Ilqr>(m, ("IlqrSolver" + suffix).c_str(), uninitialised_refused(),
                   ("iLQR (Gauss-Newton DDP) on the noise-free problem for the " + suffix + " model.").c_str())
      .def(
          "solve",
          [](Ilqr& s, const py::object& u_init) {
            Eigen::VectorXd u;
            if (!u_init.is_none()) u = read_controls(u_init, "u_init", -1, s.problem().model.nu());
            SascStatus status;
            {
              ReleasedGil released;
              status = s.solve(u_init.is_none() ? nullptr : &u);
            }
            if (status == SascStatus::kInterrupted) raise_interrupt();
            return std::string(status_name(status));
          },
          py::arg("u_init") = py::none())
      .def_property_readonly("x", [](const Ilqr& s) { return trajectory_to_array(s.x(), s.problem().model.nx()); })
      .def_property_readonly("u", [](const Ilqr& s) { return controls_to_array(s.u(), s.problem().model.nu()); })
      .def_property_readonly(
          "K", [](const Ilqr& s) { return gains_to_array(s.K(), s.problem().model.nu(), s.problem().model.nx()); },
          "Time-varying feedback gains, applied as u = u(k) - K(k) (x - x(k)) about the returned x, u: (N, nx) for "
          "one input, else (N, nu, nx).")
      .def_property_readonly("cost", &Ilqr::cost)
      .def_property_readonly("cost_history", &Ilqr::cost_history)
      .def_property_readonly("iterations", &Ilqr::iterations)
      .def_property_readonly("elapsed_s", &Ilqr::elapsed_s)
      .def_property_readonly("status", [](const Ilqr& s) { return std::string(status_name(s.status())); })
      .def_property_readonly("message", &Ilqr::message)
      .def_property_readonly("control_violation", &Ilqr::control_violation,
                             "Largest violation of the control bounds by u (0 within them).")
      .def_property_readonly("state_violation", &Ilqr::state_violation,
                             "Largest violation of the state bounds by x (0 within them).");

  m.def(
      "IlqrSolver",
      [](const Model& model, const py::object& x0, int N, const py::object& Q, const py::object& R, const py::object& S,
         const IlqrSettings& settings, const py::object& u_min, const py::object& u_max, const py::object& x_min,
         const py::object& x_max) {
        IlqrSettings s = settings;
        s.interrupt = python_interrupt();
        SascProblem<Model> p = read_problem(model, x0, N, Q, R, S);
        read_bounds(p, u_min, u_max, x_min, x_max);
        return Ilqr(p, s);
      },
      py::kw_only(), py::arg("model"), py::arg("x0"), py::arg("N"), py::arg("Q"), py::arg("R"), py::arg("S"),
      py::arg_v("settings", IlqrSettings{}, "IlqrSettings()"), py::arg("u_min") = py::none(),
      py::arg("u_max") = py::none(), py::arg("x_min") = py::none(), py::arg("x_max") = py::none());

  m.def(
      "validate_bounds",
      [](const Model& model, const py::object& x0, const py::object& u_min, const py::object& u_max,
         const py::object& x_min, const py::object& x_max) {
        SascProblem<Model> p{model};
        p.x0bar = read_vector<State>(x0, "x0", model.nx());
        read_bounds(p, u_min, u_max, x_min, x_max);
        p.bounds.validate(model.nx(), model.nu(), p.x0bar);
      },
      py::kw_only(), py::arg("model"), py::arg("x0"), py::arg("u_min") = py::none(), py::arg("u_max") = py::none(),
      py::arg("x_min") = py::none(), py::arg("x_max") = py::none(),
      "The core's check of a problem's bounds (Bounds::validate): sizes, no NaN, min < max, x0 within the state "
      "bounds; ValueError naming the bound.");

  m.def(
      "equilibrium_lqr",
      [](const Model& model, const py::object& Q, const py::object& R) {
        const int nx = model.nx(), nu = model.nu();
        const LqrSolution<Model> sol =
            equilibrium_lqr(model, read_matrix<MatXX>(Q, "Q", nx, nx), read_control_weight<Model>(R, nu), false);
        py::dict d;
        d["P"] = matrix_to_array(sol.P);
        d["K"] = nu == 1 ? to_array(Eigen::VectorXd(sol.K.row(0).transpose())) : matrix_to_array(sol.K);
        d["iterations"] = sol.iterations;
        d["converged"] = sol.converged;
        return d;
      },
      py::kw_only(), py::arg("model"), py::arg("Q"), py::arg("R"),
      "DARE of the model linearised at its equilibrium, stage cost 0.5 dx'Q dx + du'R du: dict of P (nx, nx), "
      "K ((nx,) for one input, else (nu, nx); u = u_eq - K (x - x_eq)), iterations, converged.");

  m.def(
      "equilibrium_finite_horizon",
      [](const Model& model, const py::object& Q, const py::object& R, const py::object& S, int N) {
        const int nx = model.nx(), nu = model.nu();
        State next = sized<State>(nx);
        MatXX A = sized<MatXX>(nx, nx);
        MatXU B = sized<MatXU>(nx, nu);
        model.step_jacobians(model.x_eq(), model.u_eq(), next, A, B);
        if (!A.allFinite() || !B.allFinite())
          throw std::invalid_argument(model_parameter_names(model) +
                                      ": the model's Jacobians at its equilibrium are not finite in double precision");
        const FiniteHorizonLqr<Model> sol = solve_finite_horizon<Model>(
            A, B, read_matrix<MatXX>(Q, "Q", nx, nx), MatUU(2.0 * read_control_weight<Model>(R, nu)),
            read_matrix<MatXX>(S, "S", nx, nx), N);
        py::array_t<double> P({py::ssize_t(N + 1), py::ssize_t(nx), py::ssize_t(nx)});
        for (int k = 0; k <= N; ++k)
          for (int i = 0; i < nx; ++i)
            for (int j = 0; j < nx; ++j) P.mutable_data()[(k * nx + i) * nx + j] = sol.P[k](i, j);
        py::dict d;
        d["K"] = gains_to_array(sol.K, nu, nx);
        d["P"] = P;
        return d;
      },
      py::kw_only(), py::arg("model"), py::arg("Q"), py::arg("R"), py::arg("S"), py::arg("N"),
      "Finite-horizon LQR of the model linearised at its equilibrium, stage cost 0.5 dx'Q dx + du'R du, terminal "
      "0.5 dx'S dx: K ((N, nx) for one input, else (N, nu, nx); u = u_eq - K(k) (x - x_eq)), P (N+1, nx, nx).");

  m.def(
      "estimate",
      [](const Model& model, const py::object& M0, const py::object& R_eta, const py::object& x0, const py::object& y,
         const py::object& u, long long N, const SascSettings& s) {
        const MeasuredOutputs<Model> data = read_outputs(model, y, u, N);
        const int nx = model.nx(), ny = model.ny();
        Estimator<Model> est(model, read_matrix<MatXX>(M0, "M0", nx, nx), read_matrix<MatYY>(R_eta, "R_eta", ny, ny),
                             static_cast<int>(data.u.size() / model.nu()), s.estimator_rule, s.adam);
        const State x0bar = read_vector<State>(x0, "x0", nx);
        EstimateRun<Model> run;
        {
          ReleasedGil released;
          run = run_estimator(model, est, x0bar, data.y, data.u, s.a1, s.eps, s.max_iter, s.explode,
                              python_interrupt(), s.initial_estimate);
        }
        if (run.interrupted) raise_interrupt();
        py::dict d;
        d["x_hat"] = trajectory_to_array(run.x_hat, nx);
        d["x_bar"] = trajectory_to_array(run.x_bar, nx);
        d["y_hat"] = outputs_of(model, run.x_hat);
        d["y"] = data.y_array;
        d["dx"] = run.dx;
        d["iterations"] = run.iterations;
        d["status"] = run.diverged ? "diverged" : (run.converged ? "converged" : "max_iterations");
        d["message"] = run.message;
        return d;
      },
      py::kw_only(), py::arg("model"), py::arg("M0"), py::arg("R_eta"), py::arg("x0"), py::arg("y"), py::arg("u"),
      py::arg("N") = -1, py::arg_v("settings", SascSettings{}, "SascSettings()"),
      "SA estimation alone (eqs. 29-32) of y (N+1, ny) under u with the estimator fields of `settings` "
      "(estimator_rule, adam, a1, eps, max_iter, explode, initial_estimate: xhat(0), eq. 40 for 'prior'); N, "
      "when given (the problem's horizon), only decides which of y and u a length mismatch blames. Returns x_hat, "
      "x_bar, y_hat, y (as read), dx, iterations, status, message.");

  m.def(
      "run_ekf",
      [](const Model& model, const py::object& M0, const py::object& Q_proc, const py::object& R_eta,
         const py::object& x0, const py::object& y, const py::object& u, long long N) {
        const MeasuredOutputs<Model> data = read_outputs(model, y, u, N);
        for (std::size_t k = 0; k < data.y.size(); ++k)
          require_bounded("y(" + std::to_string(k) + ")", data.y[k], SascSettings{}.explode);
        const int nx = model.nx(), nu = model.nu(), ny = model.ny();
        // Q_proc is the user's G Q_w G', named so in the messages.
        Ekf<Model> ekf(model, read_matrix<MatXX>(M0, "M0", nx, nx), read_matrix<MatXX>(Q_proc, "G Q_w G'", nx, nx),
                       read_matrix<MatYY>(R_eta, "R_eta", ny, ny));
        const State x0bar = read_vector<State>(x0, "x0", nx);
        // The filter's estimates xhat(0..N) and its priors xbar(0) = x0bar, xbar(k) = f(xhat(k-1), u(k-1)).
        Trajectory<State> xhat(data.y.size()), xbar(data.y.size());
        {
          ReleasedGil released;
          xbar[0] = x0bar;
          xhat[0] = ekf.start(x0bar, data.y[0]);
          for (std::size_t k = 1; k < data.y.size(); ++k) {
            const Control uk = Eigen::Map<const Control>(data.u.data() + (k - 1) * nu, nu);
            xbar[k] = model.step(xhat[k - 1], uk);
            xhat[k] = ekf.step(uk, data.y[k]);
          }
        }
        py::dict d;
        d["x_hat"] = trajectory_to_array(xhat, nx);
        d["x_bar"] = trajectory_to_array(xbar, nx);
        // h(x_hat) only where every estimate is finite (the Python layer reports the others as diverged).
        bool finite = true;
        for (const State& x : xhat) finite = finite && x.allFinite();
        d["y_hat"] = finite ? py::object(outputs_of(model, xhat)) : py::object(py::none());
        d["y"] = data.y_array;
        return d;
      },
      py::kw_only(), py::arg("model"), py::arg("M0"), py::arg("Q_proc"), py::arg("R_eta"), py::arg("x0"), py::arg("y"),
      py::arg("u"), py::arg("N") = -1,
      "EKF of the outputs y (N+1, ny) under controls u, process noise Q_proc = G Q_w G': dict of x_hat and "
      "x_bar (N+1, nx) and y (as read). N, when given (the problem's horizon), only decides which of y and u a "
      "length mismatch blames.");

  m.def(
      "simulate",
      [](const Model& model, const py::object& G, const py::object& Q_w, const py::object& R_eta, const py::object& M0,
         const py::object& x0, const py::object& u, Eigen::Index N_expected, std::uint64_t seed, bool random_x0,
         bool noise) {
        const int nx = model.nx(), nu = model.nu(), ny = model.ny();
        NoiseParams<Model> params;
        params.G = read_matrix<MatXX>(G, "G", nx, nx);
        params.Q_w = read_matrix<MatXX>(Q_w, "Q_w", nx, nx);
        params.R_eta = read_matrix<MatYY>(R_eta, "R_eta", ny, ny);
        params.M0 = read_matrix<MatXX>(M0, "M0", nx, nx);
        const NoiseModel<Model> nm(params, nx, ny);
        const State x0bar = read_vector<State>(x0, "x0", nx);
        const Eigen::VectorXd uv = read_controls(u, "u", N_expected, nu);
        if (uv.size() < 1) throw std::invalid_argument("u must have at least one entry (N >= 1), got 0");
        require_horizon("N (the length of u)", uv.size() / nu);
        const int N = static_cast<int>(uv.size() / nu);
        NoiseDraw<Model> draw;
        draw.resize(N, nx, ny);
        if (noise) {
          Rng rng(seed);
          draw.draw(nm, x0bar, random_x0, rng);
        } else {
          draw.clear(x0bar);
        }
        Trajectory<State> x;
        Trajectory<Output> y;
        {
          ReleasedGil released;
          simulate(model, nm.params().G, draw, uv, x, y);
        }
        for (std::size_t k = 0; k < x.size(); ++k)
          if (!x[k].allFinite())
            throw std::invalid_argument(std::string(noise ? "u, x0, G, Q_w" : "u, x0") +
                                        ": the simulated state is not finite in double precision from k = " +
                                        std::to_string(k) + " (the model overflows under this control" +
                                        (noise ? " or this noise G w" : "") +
                                        "; simulate returns finite trajectories only)");
        py::dict out;
        out["x"] = trajectory_to_array(x, nx);
        out["y"] = trajectory_to_array(y, ny);
        out["w"] = trajectory_to_array(draw.w, nx);
        out["eta"] = trajectory_to_array(draw.eta, ny);
        return out;
      },
      py::arg("model"), py::arg("G"), py::arg("Q_w"), py::arg("R_eta"), py::arg("M0"), py::arg("x0"), py::arg("u"),
      py::arg("N"), py::arg("seed"), py::arg("random_x0"), py::arg("noise"),
      "Simulate eqs. (21)-(22) under the control sequence u ((N,) or (N, nu); N = -1: any length); returns a dict "
      "of x (N+1, nx), y (N+1, ny), w (N, nx), eta (N+1, ny). ValueError when the trajectory overflows.");

  m.def(
      "monte_carlo",
      [](const Model& model, const py::object& G, const py::object& Q_w, const py::object& R_eta, const py::object& M0,
         const py::object& x0, int N, const py::object& Q, const py::object& R, const py::object& S,
         const py::object& u_ff, const py::object& K, const py::object& x_ref, const MonteCarloSettings& settings,
         const py::object& progress, const py::object& u_min, const py::object& u_max, const py::object& x_min,
         const py::object& x_max) {
        if (N < 1) throw std::invalid_argument("N must be >= 1, got " + std::to_string(N));
        const int nx = model.nx(), nu = model.nu();
        SascProblem<Model> p = read_problem(model, x0, N, Q, R, S, G, Q_w, R_eta, M0);
        read_bounds(p, u_min, u_max, x_min, x_max);
        const AffinePolicy<Model> policy{read_controls(u_ff, "policy u_ff", N, nu),
                                         read_gains<MatUX>(K, "policy K", N, nu, nx),
                                         read_trajectory<State>(x_ref, "policy x_ref", N, nx)};
        return run_monte_carlo_from_python(p, policy, settings, progress);
      },
      py::kw_only(), py::arg("model"), py::arg("G"), py::arg("Q_w"), py::arg("R_eta"), py::arg("M0"), py::arg("x0"),
      py::arg("N"), py::arg("Q"), py::arg("R"), py::arg("S"), py::arg("u_ff"), py::arg("K"), py::arg("x_ref"),
      py::arg_v("settings", MonteCarloSettings{}, "MonteCarloSettings()"), py::arg("progress") = py::none(),
      py::arg("u_min") = py::none(), py::arg("u_max") = py::none(), py::arg("x_min") = py::none(),
      py::arg("x_max") = py::none(),
      "Run the episodes of the affine policy u(k) = u_ff(k) - K(k) (xhat(k) - x_ref(k)) in the core with the GIL "
      "released: u_ff (N,) or (N, nu), K (N, nx) or (N, nu, nx), x_ref (N, nx). `progress(done)` is called about "
      "every 50 ms (main thread only) and Ctrl-C raises KeyboardInterrupt within about 0.1 s.");

  m.def(
      "monte_carlo_mpc",
      [](const Model& model, const py::object& G, const py::object& Q_w, const py::object& R_eta, const py::object& M0,
         const py::object& x0, int N, const py::object& Q, const py::object& R, const py::object& S,
         const MpcSettings& mpc, const MonteCarloSettings& settings, const py::object& progress,
         const py::object& u_min, const py::object& u_max, const py::object& x_min, const py::object& x_max) {
        if (N < 1) throw std::invalid_argument("N must be >= 1, got " + std::to_string(N));
        SascProblem<Model> p = read_problem(model, x0, N, Q, R, S, G, Q_w, R_eta, M0);
        read_bounds(p, u_min, u_max, x_min, x_max);
        return run_monte_carlo_from_python(p, MpcController<Model>(p, mpc), settings, progress);
      },
      py::kw_only(), py::arg("model"), py::arg("G"), py::arg("Q_w"), py::arg("R_eta"), py::arg("M0"), py::arg("x0"),
      py::arg("N"), py::arg("Q"), py::arg("R"), py::arg("S"), py::arg_v("mpc", MpcSettings{}, "MpcSettings()"),
      py::arg_v("settings", MonteCarloSettings{}, "MonteCarloSettings()"), py::arg("progress") = py::none(),
      py::arg("u_min") = py::none(), py::arg("u_max") = py::none(), py::arg("x_min") = py::none(),
      py::arg("x_max") = py::none(),
      "monte_carlo with an MPC controller (one copy per worker thread, reset at each episode) in the loop; the "
      "same dict plus mpc_solves, mpc_iterations, mpc_fallbacks (summed over the episodes) and mpc_seconds (the "
      "workers' summed wall time inside the controller). The plant saturates at the control bounds.");

  using Mpc = MpcController<Model>;
  using Shared = SharedController<Mpc>;
  py::class_<Shared>(m, ("MpcController" + suffix).c_str(), uninitialised_refused(),
                     ("Receding-horizon controller for the " + suffix +
                      " model (one step at a time). Its calls are serialised by a lock: several threads may "
                      "share it without harm, but they share its warm start and counters too.")
                         .c_str())
      .def(
          "reset", [](Shared& c) { c.locked([](Mpc& mpc) { mpc.reset(); }); },
          "Forget the warm start (the next step solves cold).")
      .def(
          "step",
          [](Shared& c, int k, const py::object& xhat) {
            const State x = read_vector<State>(xhat, "xhat", c.nx());
            InterruptCheck check = python_interrupt();  // made with the GIL, run without it
            bool interrupted = false;
            const Control u = c.locked([&](Mpc& mpc) {
              struct Installed {  // this call's check, removed on every way out (a model's exception too)
                Mpc& mpc;
                ~Installed() { mpc.set_interrupt(nullptr); }
              } installed{mpc};
              mpc.set_interrupt(std::move(check));
              Control out = mpc(k, x);
              interrupted = mpc.last_status() == SascStatus::kInterrupted;
              return out;
            });
            if (interrupted) raise_interrupt();
            return to_array(Eigen::VectorXd(u));
          },
          py::arg("k"), py::arg("xhat"), "The control (nu,) to apply at step k for the estimate xhat (nx,).")
      .def_property_readonly("solves", [](Shared& c) { return c.locked([](Mpc& mpc) { return mpc.counters().solves; }); })
      .def_property_readonly("iterations",
                             [](Shared& c) { return c.locked([](Mpc& mpc) { return mpc.counters().iterations; }); })
      .def_property_readonly("fallbacks",
                             [](Shared& c) { return c.locked([](Mpc& mpc) { return mpc.counters().fallbacks; }); })
      .def_property_readonly("seconds", [](Shared& c) { return c.locked([](Mpc& mpc) { return mpc.counters().seconds; }); })
      .def_property_readonly(
          "last_status",
          [](Shared& c) { return std::string(status_name(c.locked([](Mpc& mpc) { return mpc.last_status(); }))); })
      .def_property_readonly("last_fallback",
                             [](Shared& c) { return c.locked([](Mpc& mpc) { return mpc.last_fallback(); }); })
      .def_property_readonly(
          "S", [](Shared& c) { return matrix_to_array(c.locked([](Mpc& mpc) { return MatXX(mpc.problem().S); })); },
          "The inner problem's terminal weight, the DARE solution P.");

  m.def(
      "MpcController",
      [](const Model& model, const py::object& G, const py::object& Q_w, const py::object& R_eta, const py::object& M0,
         const py::object& x0, int N, const py::object& Q, const py::object& R, const py::object& S,
         const MpcSettings& mpc, const py::object& u_min, const py::object& u_max, const py::object& x_min,
         const py::object& x_max) {
        SascProblem<Model> p = read_problem(model, x0, N, Q, R, S, G, Q_w, R_eta, M0);
        read_bounds(p, u_min, u_max, x_min, x_max);
        return std::make_unique<Shared>(Mpc(p, mpc), p.model.nx());
      },
      py::kw_only(), py::arg("model"), py::arg("G") = py::none(), py::arg("Q_w") = py::none(),
      py::arg("R_eta") = py::none(), py::arg("M0") = py::none(), py::arg("x0"), py::arg("N"), py::arg("Q"),
      py::arg("R"), py::arg("S") = py::none(), py::arg_v("mpc", MpcSettings{}, "MpcSettings()"),
      py::arg("u_min") = py::none(), py::arg("u_max") = py::none(), py::arg("x_min") = py::none(),
      py::arg("x_max") = py::none(),
      "A receding-horizon controller: x0 (the first initial state, checked against the bounds), N (checked, not "
      "used: the horizon is mpc.horizon), Q, R, the bounds; S is not used (the inner terminal weight is the DARE "
      "solution); the noise arrays only matter for an inner SASC with noise other than \"none\".");
}

}  // namespace sasc::bind
