"""Policies on the state estimate, u(k) = u_ff(k) - K(k) (xhat(k) - x_ref(k)), and the LQR baseline.

Every gain in sasc follows that one sign convention (python-control's dlqr, crocoddyl): `Policy.K`,
`Lqr.K`, `Lqr.K_t`, `Result.K`, `IlqrResult.K` and the ``K`` of ``sasc._core``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core, _display
from .problem import Problem, _check_array


def _controls(name: str, u: Any) -> np.ndarray:
    """A control sequence: (N,) for one input, (N, nu) for several; N >= 1."""
    try:
        several = np.ndim(u) == 2
    except (TypeError, ValueError, OverflowError):
        several = False  # _check_array words the failure, naming `name`
    arr = _check_array(name, u, ("N", "nu") if several else ("N",))
    if arr.shape[0] < 1 or (several and arr.shape[1] < 1):
        want = "(N, nu) with N, nu >= 1" if several else "(N,) with N >= 1"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


@_display.summarised(_display.policy_summary)
@_display.arrays_compared()
@dataclass(frozen=True)
class Policy:
    """u(k) = u_ff(k) - K(k) (xhat(k) - x_ref(k)), k = 0..N-1.

    Attributes
    ----------
    name : str
    u_ff : (N,) array, or (N, nu) for a model with several inputs
        Feedforward control (the cart-pole's force [N]).
    K : (N, nx) array, or (N, nu, nx)
        Feedback gains on the estimate, applied as u(k) = u_ff(k) - K(k) (xhat(k) - x_ref(k)).
    x_ref : (N, nx) array
        Reference states.
    """

    name: str
    u_ff: np.ndarray
    K: np.ndarray
    x_ref: np.ndarray

    def __post_init__(self) -> None:
        # The checker Problem uses: bool, complex, string and date entries are refused, not cast.
        u_ff = _controls("policy u_ff", self.u_ff)
        N = u_ff.shape[0]
        object.__setattr__(self, "u_ff", u_ff)
        x_ref = _check_array("policy x_ref", self.x_ref, (N, "nx"))
        nx = x_ref.shape[1]
        object.__setattr__(self, "x_ref", x_ref)
        shape = (N, nx) if u_ff.ndim == 1 else (N, u_ff.shape[1], nx)
        object.__setattr__(self, "K", _check_array("policy K", self.K, shape))

    @property
    def N(self) -> int:
        return self.u_ff.shape[0]

    @classmethod
    def feedback(cls, name: str, u_ff: np.ndarray, K: np.ndarray, x_ref: np.ndarray | None = None) -> "Policy":
        """u(k) = u_ff(k) - K (xhat(k) - x_ref) for a constant gain K ((nx,) for one input, else
        (nu, nx)), applied with the same sign as `Policy.K`, and a constant reference x_ref (nx,)
        (default: zeros)."""
        u_ff = _controls("u_ff", u_ff)
        K = np.asarray(K)
        K = _check_array("K", K, ("nx",) if u_ff.ndim == 1 else (u_ff.shape[1], "nx"))
        nx = K.shape[-1]
        ref = np.zeros(nx) if x_ref is None else _check_array("x_ref", x_ref, (nx,))
        N = len(u_ff)
        return cls(name, u_ff, np.broadcast_to(K, (N,) + K.shape).copy(), np.tile(ref, (N, 1)))


@_display.summarised(_display.lqr_summary)
@_display.arrays_compared()
@dataclass(frozen=True)
class Lqr:
    """LQR at the model's equilibrium for stage cost 0.5 dx'Q dx + du'R du (python-control's dlqr
    with weight 2R on u gives the same K), dx = x - x_eq, du = u - u_eq.

    Attributes
    ----------
    K : (nx,) array, or (nu, nx) for a model with several inputs
        Infinite-horizon gain from the DARE, applied as u = u_eq - K (x - x_eq).
    P : (nx, nx) array
        DARE solution: cost-to-go 0.5 dx'P dx.
    K_t : (N, nx) array, or (N, nu, nx)
        Finite-horizon time-varying gains with terminal weight S(N), applied as
        u(k) = u_eq - K_t(k) (x(k) - x_eq).
    P_t : (N+1, nx, nx) array
        Finite-horizon cost-to-go matrices, P_t(N) = S.
    iterations : int
        Riccati iterations the DARE took.
    converged : bool
    x_eq, u_eq : arrays
        The model's equilibrium ((nx,), (nu,)): zeros for the built-in models.
    """

    K: np.ndarray
    P: np.ndarray
    K_t: np.ndarray
    P_t: np.ndarray
    iterations: int
    converged: bool
    x_eq: np.ndarray | None = None
    u_eq: np.ndarray | None = None

    def __post_init__(self) -> None:
        nx = self.P.shape[0]
        nu = 1 if self.K.ndim == 1 else self.K.shape[0]
        if self.x_eq is None:
            object.__setattr__(self, "x_eq", np.zeros(nx))
        if self.u_eq is None:
            object.__setattr__(self, "u_eq", np.zeros(nu))

    def _feedforward(self, n: int) -> np.ndarray:
        u_eq = np.asarray(self.u_eq, dtype=float)
        return np.full(n, u_eq[0]) if self.K.ndim == 1 else np.tile(u_eq, (n, 1))

    def policy(self, N: int | None = None, *, time_varying: bool = False) -> Policy:
        """The LQR law on the estimate, u = u_eq - K (xhat - x_eq) (or with K_t(k), time_varying=True)."""
        if time_varying:
            n = len(self.K_t)
            assert self.x_eq is not None  # for mypy: __post_init__ sets it
            return Policy("LQR (finite horizon)", self._feedforward(n), self.K_t, np.tile(self.x_eq, (n, 1)))
        n = len(self.K_t) if N is None else N
        return Policy.feedback("LQR", self._feedforward(n), self.K, self.x_eq)


def lqr(problem: Problem) -> Lqr:
    """Infinite- and finite-horizon LQR of `problem`'s model linearised at its equilibrium."""
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    dare = problem.lqr()  # refuses, naming the model's parameters, a model whose Jacobians are not finite
    plant = problem.plant()
    finite = _core.equilibrium_finite_horizon(model=plant, Q=problem.Q, R=problem.R, S=problem.terminal_weight(),
                                              N=problem.N)
    return Lqr(K=dare["K"], P=dare["P"], K_t=finite["K"], P_t=finite["P"], iterations=dare["iterations"],
               converged=dare["converged"], x_eq=np.asarray(plant.x_eq), u_eq=np.asarray(plant.u_eq))
