"""Policies on the state estimate, u(k) = u_ff(k) + K(k) (xhat(k) - x_ref(k)), and the LQR baseline."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from .problem import Problem, _check_array


@dataclass(frozen=True)
class Policy:
    """u(k) = u_ff(k) + K(k) (xhat(k) - x_ref(k)), k = 0..N-1.

    Attributes
    ----------
    name : str
    u_ff : (N,) array
        Feedforward force [N].
    K : (N, 4) array
        Feedback gains on the estimate (note the sign: u = u_ff + K (xhat - x_ref)).
    x_ref : (N, 4) array
        Reference states.
    """

    name: str
    u_ff: np.ndarray
    K: np.ndarray
    x_ref: np.ndarray

    def __post_init__(self) -> None:
        # The checker Problem uses: bool, complex, string and date entries are refused, not cast.
        u_ff = _check_array("policy u_ff", self.u_ff, ("N",))
        N = u_ff.shape[0]
        if N < 1:
            raise ValueError(f"policy u_ff must have shape (N,) with N >= 1, got {u_ff.shape}")
        object.__setattr__(self, "u_ff", u_ff)
        for name in ("K", "x_ref"):
            object.__setattr__(self, name, _check_array(f"policy {name}", getattr(self, name), (N, 4)))

    @property
    def N(self) -> int:
        return self.u_ff.shape[0]

    @classmethod
    def feedback(cls, name: str, u_ff: np.ndarray, K: np.ndarray) -> "Policy":
        """u(k) = u_ff(k) - K xhat(k) for a constant gain K (4,)."""
        u_ff = _check_array("u_ff", u_ff, ("N",))
        K = _check_array("K", K, (4,))
        N = len(u_ff)
        return cls(name, u_ff, -np.tile(K, (N, 1)), np.zeros((N, 4)))


@dataclass(frozen=True)
class Lqr:
    """LQR at the upright equilibrium for stage cost 0.5 x'Qx + R u^2 (python-control's dlqr with
    weight 2R on u gives the same K).

    Attributes
    ----------
    K : (4,) array
        Infinite-horizon gain from the DARE: u = -K x.
    P : (4, 4) array
        DARE solution: cost-to-go 0.5 x'Px.
    K_t : (N, 4) array
        Finite-horizon time-varying gains with terminal weight S(N): u(k) = -K_t(k) x(k).
    P_t : (N+1, 4, 4) array
        Finite-horizon cost-to-go matrices, P_t(N) = S.
    iterations : int
        Riccati iterations the DARE took.
    converged : bool
    """

    K: np.ndarray
    P: np.ndarray
    K_t: np.ndarray
    P_t: np.ndarray
    iterations: int
    converged: bool

    def policy(self, N: int | None = None, *, time_varying: bool = False) -> Policy:
        """The LQR law on the estimate, u = -K xhat (or -K_t(k) xhat with time_varying=True)."""
        if time_varying:
            return Policy("LQR (finite horizon)", np.zeros(len(self.K_t)), -self.K_t, np.zeros_like(self.K_t))
        n = len(self.K_t) if N is None else N
        return Policy.feedback("LQR", np.zeros(n), self.K)


def lqr(problem: Problem) -> Lqr:
    """Infinite- and finite-horizon LQR of `problem`'s linearisation at the upright equilibrium."""
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    dare = problem.lqr()  # refuses, naming M, m, l, g, tau, a model whose Jacobians are not finite
    A, B = problem.model().jacobians(np.zeros(4), 0.0)
    finite = _core.solve_finite_horizon(A, B, problem.Q, 2.0 * problem.R, problem.terminal_weight(), problem.N)
    return Lqr(K=dare["K"], P=dare["P"], K_t=finite["K"], P_t=finite["P"], iterations=dare["iterations"],
               converged=dare["converged"])
