"""Receding-horizon control (MPC) with the estimator in the loop: at every step the finite-horizon
problem of length `horizon` is solved again from the current state estimate (SASC or DDP inside,
warm-started from the previous solution shifted by one step) and its first control applied. It runs
inside the C++ Monte Carlo runner like every other policy (`sasc.monte_carlo`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core, _display
from .problem import Problem, _as_int, _as_real, _check_bool, _check_choice

#: The solvers MPC can re-solve with, as the core names them.
MPC_SOLVERS = tuple(_core.MPC_SOLVERS)
#: The core's defaults (horizon, solver, warm start and the inner solvers' settings).
_DEFAULTS = _core.MpcSettings()


@_display.summarised(_display.mpc_summary)
@dataclass(frozen=True)
class MpcPolicy:
    """Receding-horizon control: u(k) = the first control of the horizon-`horizon` problem solved
    from xhat(k), within the control bounds.

    Attributes
    ----------
    horizon : int
        H, the steps of each re-solved problem (its terminal weight is the problem's S, the Riccati
        solution P by default, the cost-to-go of the LQR beyond the horizon).
    solver : {"sasc", "ddp"}
        SASC (noise-free inner problem, the stabilised variant) or iLQR/DDP inside.
    warm_start : bool
        Start each solve from the previous solution shifted by one step (else from scratch).
    max_iter, eps : int, float
        The inner solver's iteration cap and tolerance (eps is SASC's eps or iLQR's tol).
    name : str
    """

    horizon: int = _DEFAULTS.horizon
    solver: str = _DEFAULTS.solver
    warm_start: bool = _DEFAULTS.warm_start
    max_iter: int | None = None
    eps: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "horizon", _as_int("horizon", self.horizon))
        _check_choice("solver", self.solver, MPC_SOLVERS)
        object.__setattr__(self, "warm_start", _check_bool("warm_start", self.warm_start))
        if self.max_iter is not None:
            object.__setattr__(self, "max_iter", _as_int("max_iter", self.max_iter))
        if self.eps is not None:
            object.__setattr__(self, "eps", _as_real("eps", self.eps))
        if not self.name:
            object.__setattr__(self, "name", f"MPC ({'SASC' if self.solver == 'sasc' else 'DDP'} inside, H = "
                                             f"{self.horizon})")
        _core.validate(self.to_core(None))

    def to_core(self, problem: Problem | None) -> Any:
        """The core's MpcSettings (the inner solvers' constraint settings are the problem's)."""
        s = _core.MpcSettings()
        s.horizon = self.horizon
        s.solver = self.solver
        s.warm_start = self.warm_start
        sasc, ddp = s.sasc, s.ddp
        if problem is not None:
            sasc.constraints = problem.settings.constraints_to_core()
            ddp.constraints = problem.settings.constraints_to_core()
        if self.max_iter is not None:
            sasc.max_iter = self.max_iter
            ddp.max_iter = self.max_iter
        if self.eps is not None:
            sasc.eps = self.eps
            ddp.tol = self.eps
        s.sasc, s.ddp = sasc, ddp
        return s


    def controller(self, problem: Problem) -> "MpcController":
        """This receding-horizon law as a controller for your own loop (a simulator of yours, hardware):
        ``u = controller(x_hat)`` at every step. See `MpcController`."""
        return MpcController(problem, self)


@_display.summarised(_display.mpc_controller_summary)
class MpcController:
    """A receding-horizon controller, one step at a time, for a loop you run yourself.

    ``u = controller(x_hat)`` solves the noise-free problem of `policy.horizon` steps from the state
    estimate `x_hat` (projected into the state bounds) with SASC or DDP, warm-started from the
    previous call's solution shifted by one step, and returns its first control, within the control
    bounds. When the inner solve diverges it returns the equilibrium LQR
    law's control instead, clamped, and counts a fallback. The horizon recedes with constant length:
    no call knows the time step. The controller `sasc.monte_carlo` runs for an `MpcPolicy` is this one
    (the C++ ``MpcController``), so a loop of yours that applies ``controller(x_hat(k))`` to the same
    plant and estimate gets the same controls.

    Threads: its calls (and `reset` and the counters) are serialised by a lock, so several threads
    may share one controller safely; but they then share its warm start and counters, and the
    controls depend on how their calls interleave. For reproducible controls give each thread its
    own controller (``policy.controller(problem)``): a controller per thread returns, bit for bit,
    what a single thread returns for the same states.

    Parameters
    ----------
    problem : Problem
        The model, Q, R and bounds of the inner problem (its N and S are not used: the inner
        horizon is `policy.horizon` and its terminal weight the DARE solution P).
    policy : MpcPolicy
        The horizon, the inner solver and its settings (`sasc.mpc(...)`).

    Attributes
    ----------
    solves, iterations, fallbacks : int
        Since construction: the inner solves, their iterations summed, and the fallback steps.
    seconds : float
        Wall time spent in the calls [s].
    last_status : str
        The last inner solve's status ("converged", "max_iterations" or "diverged").
    last_fallback : bool
        Whether the last control came from the fallback law.
    """

    def __init__(self, problem: Problem, policy: MpcPolicy) -> None:
        if not isinstance(problem, Problem):
            raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
        if not isinstance(policy, MpcPolicy):
            raise TypeError(f"policy must be a sasc.MpcPolicy (sasc.mpc(...)), got {type(policy).__name__}")
        self.policy = policy
        arguments = problem.core_arguments()
        self._nx, self._nu = int(arguments["model"].nx), int(arguments["model"].nu)
        self._core = _core.MpcController(mpc=policy.to_core(problem), **arguments)

    def __call__(self, x_hat: Any) -> Any:
        """The control to apply for the state estimate `x_hat` (nx,): a float for a model with one
        input, else an (nu,) array. Raises ValueError naming x_hat for a wrong size or a non-finite
        entry."""
        x = np.asarray(x_hat, dtype=float) if not isinstance(x_hat, np.ndarray) else x_hat
        if x.shape != (self._nx,):
            raise ValueError(f"x_hat must be a state estimate of shape ({self._nx},), got shape {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError(f"x_hat must be finite, got {x}")
        u = self._core.step(0, x)
        if not np.isfinite(u).all():   # without control bounds nothing keeps an overflowed law finite
            raise ValueError(f"x_hat: the control law overflows for this estimate (largest |entry| "
                             f"{float(np.abs(x).max()):.3g}): no finite control; set control bounds to get "
                             f"one within them")
        return float(u[0]) if self._nu == 1 else u

    def reset(self) -> None:
        """Forget the warm start: the next call solves from scratch (as at the start of an episode)."""
        self._core.reset()

    @property
    def solves(self) -> int:
        return int(self._core.solves)

    @property
    def iterations(self) -> int:
        return int(self._core.iterations)

    @property
    def fallbacks(self) -> int:
        return int(self._core.fallbacks)

    @property
    def seconds(self) -> float:
        return float(self._core.seconds)

    @property
    def last_status(self) -> str:
        return str(self._core.last_status)

    @property
    def last_fallback(self) -> bool:
        return bool(self._core.last_fallback)


def mpc(problem: Problem, horizon: int = _DEFAULTS.horizon, solver: str = _DEFAULTS.solver, *,
        warm_start: bool = _DEFAULTS.warm_start, max_iter: int | None = None, eps: float | None = None) -> MpcPolicy:
    """A receding-horizon controller for `problem`: pass it to `sasc.monte_carlo` (or `sasc.compare`),
    or run it in a loop of your own with ``sasc.mpc(problem).controller(problem)`` (`MpcController`).

    At each step k it takes the estimate xhat(k) of the estimator in the loop (the SA estimator or
    the EKF), solves the problem of `horizon` steps from it (xhat projected into the state bounds)
    with SASC or DDP, warm-started from the previous solution shifted by one step, and applies the
    first control within the control bounds. The horizon may exceed the problem's N (1 <= horizon
    <= MAX_HORIZON): the inner problem has its own horizon, with the Riccati solution P as terminal
    weight. The controller is built for the problem `sasc.monte_carlo` is given (its model, Q, R and
    bounds); `problem` here is only checked.
    """
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    return MpcPolicy(horizon=horizon, solver=solver, warm_start=warm_start, max_iter=max_iter, eps=eps)
