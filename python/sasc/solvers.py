"""Entry points: `solve` (SASC, section 3.4), `estimate` (eqs. 29-32 alone) and `ilqr` (a second solver)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from . import _core, _display
from ._rng import seed_from
from .policy import Policy
from .problem import _DEFAULTS as _SASC_DEFAULTS
from .problem import NOISE_MODES, Problem, _as_int, _as_real, _check_bool
from .result import History, Result

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ._figures import IlqrFigure

#: The core's defaults of iLQR's settings, which `ilqr` takes for its own.
_ILQR_DEFAULTS = _core.IlqrSettings()


def _noise_mode(noise: Any) -> str:
    """The noise vocabulary of `solve` and `monte_carlo`: True/"common", "fresh", False/None/"none"."""
    if isinstance(noise, (bool, np.bool_)):
        return "common" if noise else "none"
    if noise is None:
        return "none"
    if not isinstance(noise, str):
        raise TypeError(f"noise must be True, False, None or one of {', '.join(map(repr, NOISE_MODES))}, got "
                        f"{type(noise).__name__}")
    if noise in NOISE_MODES:
        return noise
    raise ValueError(f"noise must be True, False or one of {', '.join(map(repr, NOISE_MODES))}, got {noise!r}")


def _check_problem(problem: Any) -> Problem:
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    return problem


def _sasc_solver(problem: Problem, *, noise: str, random_x0: bool,
                 seed: int) -> _core.SascSolverCartPole | _core.SascSolverDoublePendulumCart | _core.SascSolverDynamicModel:
    settings = problem.settings.to_core()
    settings.noise = noise
    settings.random_x0 = random_x0
    settings.seed = seed
    return _core.SascSolver(S=problem.S, settings=settings, **problem.core_arguments())


def solve(problem: Problem, rng: int | np.random.Generator | None = None, *, noise: bool | str = _SASC_DEFAULTS.noise,
          random_x0: bool = _SASC_DEFAULTS.random_x0, v_init: np.ndarray | None = None, **settings: Any) -> Result:
    """Run the SASC algorithm (paper section 3.4) on `problem`.

    Parameters
    ----------
    problem : Problem
        Model, noise, cost and solver settings; `Problem.paper()` is the article's example.
    rng : int, numpy.random.Generator or None
        Seed of the "real" system's noise. None: fresh entropy from the OS (SPEC 7); an int: that
        seed; a Generator: one draw from it. The same seed gives the same result bit for bit, and
        `result.seed` is the seed used: ``solve(problem, rng=result.seed)`` repeats a run made
        with fresh entropy.
    noise : bool or {"common", "fresh", "none"}
        True / "common" (default): one realisation of w, eta reused in every iteration (common
        random numbers, so the iteration has a fixed point). "fresh": a new realisation each
        iteration, SA on the expected cost of eq. (25); use a decaying gain (gain="spall").
        False / "none": noise-free plant; the estimator keeps its weights M0, R_eta.
    random_x0 : bool
        Draw the real x(0) from N(x0_bar, M0) (eq. 24) instead of taking the mean.
    v_init : (N,) or (N, nu) array, optional
        Start the iteration from these control parameters (a warm start, e.g. an earlier
        result's `v`) instead of v = u_eq.
    **settings
        Overrides of `problem.settings` by name: variant, step_rule, a2, eps, max_iter, ...

    Returns
    -------
    Result
        Check `result.status`: only "converged" met the tolerance; "diverged" says where in
        `result.message` and carries the last finite iterate, whose cost is `result.cost` (+inf
        when the first iteration diverged: there is none). Every array is finite, no number is
        NaN. `result.iterations` counts the iterations started; the message's "iteration i" is
        that count (1-based), and the history has one entry per completed iteration.

    Raises
    ------
    ValueError, TypeError
        Bad input, naming the parameter.
    KeyboardInterrupt
        Ctrl-C during the solve (it is polled while the C++ iteration runs).
    """
    problem = _check_problem(problem)
    if settings:
        problem = problem.replace(**settings)
    s = problem.settings
    mode = _noise_mode(noise)
    seed = seed_from(rng)
    solver = _sasc_solver(problem, noise=mode, random_x0=_check_bool("random_x0", random_x0), seed=seed)
    solver.solve(v_init)
    plant = problem.plant()
    return Result(
        x_true=solver.x_true, x_hat=solver.x_hat, x_bar=solver.x_bar, y=solver.y, y_hat=solver.y_hat,
        y_bar=solver.y_bar, u=solver.u, v=solver.v, dH_du=solver.dH_du, costate=solver.costate, K=solver.K,
        history=History(**solver.history),
        cost=solver.cost, mse=solver.mse_measured, mse_true=solver.mse_true, est_rmse=solver.est_rmse,
        est_rmse_total=solver.est_rmse_total, cost_mean=solver.cost_mean,
        cost_std=solver.cost_std, iterations=solver.iterations, elapsed_s=solver.elapsed_s, status=solver.status,
        message=solver.message, variant=s.variant, step_rule=s.step_rule, noise=mode, seed=seed, tau=problem.sampling_time,
        estimator=s.estimator, initial_estimate=s.initial_estimate, model=plant.name, x_eq=np.asarray(plant.x_eq),
        control_violation=solver.control_violation, state_violation=solver.state_violation, **problem.bounds)


def cost_and_gradient(problem: Problem, v: np.ndarray) -> tuple[float, np.ndarray]:
    """Noise-free J(v) (eq. 33) and its costate gradient dJ/dv (eqs. 38, 45) for control parameters v
    ((N,), or (N, nu) for a model with several inputs).

    For variant="stabilized", u(k) = v(k) - K (x(k) - x_eq); for "open_loop", v is u. The estimator sits at
    its fixed point (xhat = x), so J is the cost of the model rollout. Raises ValueError when the
    rollout under v overflows double precision (J is then not defined).
    """
    problem = _check_problem(problem)
    solver = _sasc_solver(problem, noise="none", random_x0=False, seed=0)
    return solver.cost_and_gradient(v)


@_display.summarised(_display.estimate_summary)
@_display.arrays_compared()
@dataclass(frozen=True)
class Estimate:
    """SA state estimation alone (eqs. 29-32) on given outputs and controls.

    Attributes
    ----------
    x_hat : (N+1, nx) array
        State estimate.
    x_bar : (N+1, nx) array
        Prior of each step: xbar(k) = f(xhat(k-1), u(k-1)), xbar(0) = x0_bar.
    y_hat : (N+1, ny) array
        h(x_hat).
    mse : float
        Mean squared error of y_hat against the given y.
    dx : (iterations,) array
        ``max_k |change of xhat(k)|`` per completed iteration ((iterations - 1,) when diverged; empty
        for `ekf`, one filter pass that is not an iteration of eq. 31).
    iterations : int
        The number of iterations started; a message naming "iteration i" (1-based) names the one
        the run stopped in, i == iterations.
    status : str
        "converged", "max_iterations" or "diverged".
    message : str
    """

    x_hat: np.ndarray
    x_bar: np.ndarray
    y_hat: np.ndarray
    mse: float
    dx: np.ndarray
    iterations: int
    status: str
    message: str


def estimate(problem: Problem, y: np.ndarray, u: np.ndarray) -> Estimate:
    """Estimate the states from measured outputs y (N+1, ny) under controls u ((N,), or (N, nu)), with
    `problem`'s model, M0, R_eta, x0_bar and estimator settings (estimator_step, a1, eps, max_iter,
    initial_estimate: by default x_hat(0) = x0_bar, eq. (40), as in `solve`).

    y must be finite with entries of magnitude <= 1e10; an estimate or prior beyond 1e10 (or not
    finite) stops the iteration with status "diverged" and the last finite iterate.
    """
    problem = _check_problem(problem)
    out = _core.estimate(model=problem.plant(), M0=problem.M0, R_eta=problem.R_eta, x0=problem.x0, y=y, u=u,
                         N=problem.N, settings=problem.settings.to_core())
    y_hat = out["y_hat"]  # h(x_hat), the model's output map
    # out["y"] is y as the core read it (finite, (N+1, ny), |y| <= 1e10): y is not converted twice.
    return Estimate(x_hat=out["x_hat"], x_bar=out["x_bar"], y_hat=y_hat, mse=_mse(out["y"], y_hat),
                    dx=np.asarray(out["dx"]), iterations=out["iterations"], status=out["status"],
                    message=out["message"])


def _mse(y: np.ndarray, y_hat: np.ndarray) -> float:
    """mean((y - y_hat)^2); +inf, without a RuntimeWarning, when the squares overflow (a model's
    h(x_hat) near the top of double precision)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return float(np.mean((y - y_hat) ** 2))


def _process_noise(problem: Problem) -> np.ndarray:
    """G Q_w G', symmetrised; ValueError naming G and Q_w when it is not finite in double precision."""
    assert problem.G is not None and problem.Q_w is not None  # for mypy: Problem.__post_init__ sets them
    with np.errstate(over="ignore", invalid="ignore"):
        Q_proc = problem.G @ problem.Q_w @ problem.G.T
        Q_proc = 0.5 * Q_proc + 0.5 * Q_proc.T  # not 0.5 (Q + Q'), which overflows near DBL_MAX
    if not np.all(np.isfinite(Q_proc)):
        raise ValueError("G, Q_w: the process noise in state coordinates, G Q_w G', overflows double precision")
    _core.require_covariance("G, Q_w: the process noise G Q_w G'", Q_proc, Q_proc.shape[0], False)  # its eigenvalues too
    return Q_proc


def ekf(problem: Problem, y: np.ndarray, u: np.ndarray, *, model: Any = None) -> Estimate:
    """Extended Kalman filter estimates of the states from outputs y (N+1, ny) under controls u ((N,), or
    (N, nu)): the baseline beside `estimate`, with the same prior N(x0_bar, M0) and noise G Q_w G', R_eta.
    `model` (a model with the problem's sizes, e.g. a linearisation) defaults to `problem.plant()`.

    y must be finite with entries of magnitude <= 1e10; an estimate or prior beyond 1e10 (or not
    finite) gives status "diverged" with arrays of zeros.
    """
    problem = _check_problem(problem)
    plant = problem.plant() if model is None else model
    out = _core.run_ekf(model=plant, M0=problem.M0, Q_proc=_process_noise(problem), R_eta=problem.R_eta,
                        x0=problem.x0, y=y, u=u, N=problem.N)
    x_hat, x_bar, y_arr = out["x_hat"], out["x_bar"], out["y"]  # y as the core read it: |y| <= 1e10
    with np.errstate(over="ignore", invalid="ignore"):
        bounded = all(np.all(np.isfinite(a)) and np.max(np.abs(a)) <= 1e10 for a in (x_hat, x_bar))
    if not bounded:
        zeros = np.zeros_like(x_hat)
        return Estimate(x_hat=zeros, x_bar=zeros.copy(), y_hat=np.zeros_like(y_arr), mse=float(np.mean(y_arr**2)),
                        dx=np.zeros(0), iterations=1, status="diverged",
                        message="the EKF estimate or prior became non-finite or exceeded 1e10; the arrays returned "
                                "are zeros")
    y_hat = out["y_hat"]  # h(x_hat), the model's output map
    return Estimate(x_hat=x_hat, x_bar=x_bar, y_hat=y_hat, mse=_mse(y_arr, y_hat),
                    dx=np.zeros(0), iterations=1, status="converged", message="one filter pass")


@_display.summarised(_display.ilqr_summary, html_table=True)
@_display.arrays_compared(untimed=("elapsed_s",))
@dataclass(frozen=True)
class IlqrResult:
    """iLQR on the noise-free problem.

    Attributes
    ----------
    x : (N+1, nx) array
    u : (N,) array, or (N, nu) for a model with several inputs
    K : (N, nx) array, or (N, nu, nx)
        Time-varying feedback gains, applied as u = u(k) - K(k) (x - x(k)) about the returned x, u.
    cost : float
        J of the returned iterate (x, u): the last accepted one, also for a diverged run (never
        a solution's cost then); +inf when there is none (the initial rollout overflowed: x, u, K
        are zeros).
    cost_history : (iterations + 1,) array
        J of the initial rollout, then J after each completed iteration; ``cost_history[-1] ==
        cost``. A diverged run's last iteration completed nothing: (iterations,) then, and empty
        when the initial rollout overflowed (iterations 0).
    iterations : int
        The number of iterations started; one iteration is the search for one accepted step (the
        backward pass and line search, retried with a larger regularisation). A message naming
        "iteration i" (1-based) names the one the run stopped in, i == iterations.
    elapsed_s : float
    status, message : str
        Every array is finite and no number is NaN whatever the status; only the cost of a run
        without an iterate is +inf. With bounds, "converged" also means every bound is met to
        the tolerance (control bounds exactly, state bounds to `Settings.constraint_tol`).
    control_violation, state_violation : float
        The largest violation of the control bounds by u and of the state bounds by x (0 within
        them, and without bounds).
    """

    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    cost: float
    cost_history: np.ndarray
    iterations: int
    elapsed_s: float
    status: str
    message: str
    control_violation: float = 0.0
    state_violation: float = 0.0

    @overload
    def plot(self, which: Literal["all"] = "all", *, problem: Problem | None = None) -> list[Figure]: ...

    @overload
    def plot(self, which: IlqrFigure, *, problem: Problem | None = None) -> Figure: ...

    def plot(self, which: str = "all", *, problem: Problem | None = None) -> Figure | list[Figure]:
        """Figures of this run (needs matplotlib).

        which : {"all", "trajectories", "cost"}
            "trajectories": one panel per state of x and per input of u; "cost": `cost_history`
            over the iterations (0: the initial rollout). "all" (default): both, in that order.
        problem : Problem, optional
            The problem solved: the time axis in seconds and the model's names and units (else
            time steps k and x[i], u[i]).

        Returns a matplotlib Figure, or a list of both for "all".
        """
        from ._figures import ilqr_cost, ilqr_trajectories, pick

        return pick(which, {"trajectories": lambda: ilqr_trajectories(self, problem), "cost": lambda: ilqr_cost(self)})

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    def policy(self) -> Policy:
        """Nominal control with time-varying feedback: u(k) = u(k) - K(k) (xhat(k) - x(k))."""
        return Policy("iLQR", self.u, self.K, self.x[:-1])


def ilqr(problem: Problem, u_init: np.ndarray | None = None, *, max_iter: int = _ILQR_DEFAULTS.max_iter,
         tol: float = _ILQR_DEFAULTS.tol, second_order: bool = _ILQR_DEFAULTS.second_order) -> IlqrResult:
    """Solve the noise-free problem by iLQR, from `u_init` or from the rollout of the LQR policy at the
    model's equilibrium.

    second_order=True runs DDP instead: the backward pass adds the analytic second derivatives of
    the model's map weighted by the value gradient, so it converges quadratically near the optimum
    (the same optimum). Only models with second derivatives have it (the cart-pole with the Euler
    integrator); ValueError otherwise.
    iLQR accepts only steps that lower the cost (to within 1e-12 of it once the predicted decrease
    is below that resolution), so every array of the result is finite.
    "diverged" means no descent was found even at the largest regularisation (the result is the
    last accepted iterate and its cost), or the initial rollout overflowed (then x, u, K are
    zeros, cost is +inf and cost_history is empty); the message says which.
    max_iter must be in [1, MAX_ITERATIONS] and tol > 0.
    The problem's bounds are honoured: control bounds by box-constrained DDP, state bounds by an
    augmented Lagrangian with the problem's settings (constraint_tol, penalty, ...).
    """
    problem = _check_problem(problem)
    settings = _core.IlqrSettings()  # the other fields at the core's defaults; IlqrSolver checks them all
    settings.max_iter = _as_int("max_iter", max_iter)
    settings.tol = _as_real("tol", tol)
    settings.second_order = _check_bool("second_order", second_order)
    settings.constraints = problem.settings.constraints_to_core()
    solver = _core.IlqrSolver(model=problem.plant(), x0=problem.x0, N=problem.N, Q=problem.Q, R=problem.R,
                              S=problem.S, settings=settings, **problem.bounds)
    solver.solve(u_init)
    return IlqrResult(x=solver.x, u=solver.u, K=solver.K, cost=solver.cost,
                      cost_history=np.asarray(solver.cost_history), iterations=solver.iterations,
                      elapsed_s=solver.elapsed_s, status=solver.status, message=solver.message,
                      control_violation=solver.control_violation, state_violation=solver.state_violation)
