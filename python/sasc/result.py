"""Results: dataclasses of numpy arrays, time-major, with a status that says whether to trust them."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ._io import atomic_write

if TYPE_CHECKING:
    from .policy import Policy

#: The paper's Table 3, for comparison only (never used by the solver).
PAPER_TABLE3 = {"cost": 700.6111, "mse": 2.8634e-6, "iterations": 45, "elapsed_s": 1.439}


@dataclass(frozen=True)
class History:
    """Per-iteration numbers of a SASC run: one entry per completed iteration.

    Each array has `Result.iterations` entries, one fewer for a diverged run (the iteration that
    diverged completed nothing to record); entry i - 1 belongs to iteration i.

    Attributes
    ----------
    cost : J of eq. (33) after each iteration's forward pass.
    grad_norm : max_k |dJ/dv(k)| (open loop: max_k |dH/du(k)|).
    dx : max_k |xhat(k)^(i+1) - xhat(k)^(i)|.
    du : max_k |u(k)^(i) - u(k)^(i-1)| of the applied control (inf at the first iteration).
    dv : max_k |step on v(k)| (open loop: on u(k)).
    a1, a2 : gains used.
    mse : mean squared error of y_hat against the measured y.
    mixing : Anderson acceleration: how many earlier iterates were mixed into the step taken (0: the
        plain step of eq. 46: the first iteration, a restart, or acceleration off).
    """

    cost: np.ndarray
    grad_norm: np.ndarray
    dx: np.ndarray
    du: np.ndarray
    dv: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    mse: np.ndarray
    mixing: np.ndarray


@dataclass(frozen=True)
class Result:
    """A SASC solve of the paper's problem (P).

    Trajectories are time-major: row k is time step k, time k * tau seconds.

    Attributes
    ----------
    x_true : (N+1, 4) array
        The "real" system's states (simulated with eqs. 21-22).
    x_hat : (N+1, 4) array
        State estimate, eq. (31).
    x_bar : (N+1, 4) array
        State sweep forward, eq. (37): xbar(k+1) = f(xhat(k), u(k)), xbar(0) = x0_bar.
    y : (N+1, 2) array
        Measured output y(k) = h(x_true(k)) + eta(k).
    y_hat : (N+1, 2) array
        Output estimate h(xhat(k)), eq. (32).
    u : (N,) array
        Applied force [N]: v(k) - K xhat(k) (stabilized) or the optimised u(k) (open loop).
    v : (N,) array
        The control parameters of this iterate: u = v - K x_hat (open loop: v equals u).
    dH_du : (N,) array
        Stationary condition, eq. (45): dJ/dv(k) (open loop: dH/du(k)).
    costate : (N+1, 4) array
        Costate p(k), eq. (38).
    K : (4,) array
        Feedback gain of the stabilized variant (zeros for open loop).
    history : History
        One entry per completed iteration; ``history.cost[-1] == cost`` when it is not empty.
    cost : float
        J of eq. (33) at the returned iterate. For a diverged run that is the last finite iterate
        (the one the arrays show), never a solution's cost; +inf when there is none (the first
        iteration diverged).
    mse : float
        Mean squared error of y_hat against the measured y (what the paper's Table 3 calls MSE),
        at the returned iterate; +inf when the first iteration diverged.
    mse_true : float
        Mean squared error of y_hat against the noise-free output h(x_true), likewise.
    cost_mean, cost_std : float
        Mean and standard deviation of J over the second half of the completed iterations (std 0
        when that half holds one): with noise="fresh", the SA estimate of the expected cost (25)
        and its spread. Both +inf when the first iteration diverged.
    iterations : int
        The number of iterations started. A message naming "iteration i" counts from 1 and names
        the iteration the run stopped in, so i == iterations; ``len(history.cost)`` is
        `iterations`, or ``iterations - 1`` when the run diverged.
    elapsed_s : float
        Wall time of the C++ solve [s].
    status : str
        "converged", "max_iterations" or "diverged". Only "converged" met the tolerance. Whatever
        the status every array is finite (history.du[0] is inf by definition), and so is every
        number of a converged or max_iterations run. A diverged run carries the last finite
        iterate and its numbers, or, when the first iteration already diverged, the initial
        iterate (x_hat = x0, u = 0, the rest zeros) with cost, mse, mse_true, cost_mean and
        cost_std +inf and an empty history. No number is NaN.
    message : str
        What happened, in words (for "diverged": the iteration and the quantity).
    variant, step_rule, noise : str
    seed : int
    """

    x_true: np.ndarray
    x_hat: np.ndarray
    x_bar: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    u: np.ndarray
    v: np.ndarray
    dH_du: np.ndarray
    costate: np.ndarray
    K: np.ndarray
    history: History
    cost: float
    mse: float
    mse_true: float
    cost_mean: float
    cost_std: float
    iterations: int
    elapsed_s: float
    status: str
    message: str
    variant: str
    step_rule: str
    noise: str
    seed: int
    tau: float

    @property
    def converged(self) -> bool:
        """True when the tolerance was met: the only status whose numbers are a solution."""
        return self.status == "converged"

    @property
    def t(self) -> np.ndarray:
        """Time of each state row, k * tau [s]."""
        return np.arange(self.x_hat.shape[0]) * self.tau

    def policy(self) -> "Policy":
        """The solved control as a policy: u(k) = v(k) - K xhat(k) (open loop: K = 0, u = v)."""
        from .policy import Policy

        return Policy.feedback(f"SASC ({self.variant})", self.v, self.K)

    def table(self) -> str:
        """Table 3 of the paper beside this run's numbers.

        A diverged run has no optimal cost: its row shows "- (diverged)" for the cost and "-" for
        the MSEs (the last finite iterate's numbers stay in `cost`, `mse`, `mse_true`), so that
        nothing in the table can be read as a solution's cost.
        """
        diverged = self.status == "diverged"
        ours = ("- (diverged)", "-", "-") if diverged else (f"{self.cost:.4f}", f"{self.mse:.4e}", f"{self.mse_true:.4e}")
        rows = [
            ("SASC, paper (Table 3)", f"{PAPER_TABLE3['cost']:.4f}", f"{PAPER_TABLE3['mse']:.4e}", "-",
             str(PAPER_TABLE3["iterations"]), f"{PAPER_TABLE3['elapsed_s']:.3f}", "-"),
            (f"SASC, sasc ({self.variant}, {self.step_rule})", *ours, str(self.iterations), f"{self.elapsed_s:.6f}",
             self.status),
        ]
        head = ("Algorithm", "Optimal cost", "MSE (y)", "MSE (h(x))", "Iterations", "Elapsed time (s)", "Status")
        widths = [max(len(r[i]) for r in (head, *rows)) for i in range(len(head))]
        fmt = "  ".join("{:<%d}" % w for w in widths)
        lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r) for r in rows]
        lines.append(f"noise: {self.noise}, seed {self.seed}; {self.message}.")
        lines.append("MSE (y): y_hat against the measured output; MSE (h(x)): against the noise-free output.")
        if self.noise == "fresh" and not diverged:
            lines.append(f"expected cost (eq. 25), SA estimate over the last half: {self.cost_mean:.4f} "
                         f"+- {self.cost_std:.4f} (std)")
        return "\n".join(lines)

    def summary(self) -> dict[str, Any]:
        """The scalar fields, JSON-ready."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if not isinstance(getattr(self, f.name), (np.ndarray, History))}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write every array and scalar to one .npz file, atomically."""
        arrays = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        arrays.update({f"history_{k}": v for k, v in dataclasses.asdict(self.history).items()})
        summary = json.dumps(self.summary())

        def write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez(fh, summary=np.array(summary), **arrays)

        atomic_write(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "Result":
        """Read a file written by `save`."""
        with np.load(path) as data:
            summary = json.loads(str(data["summary"]))
            n_iter = len(data["history_cost"])
            # Files written before `mixing` existed: no mixing recorded means plain steps.
            history = History(**{f.name: data[f"history_{f.name}"] if f"history_{f.name}" in data.files
                                 else np.zeros(n_iter, dtype=int) for f in dataclasses.fields(History)})
            arrays = {k: data[k] for k in data.files if k != "summary" and not k.startswith("history_")}
        return cls(history=history, **arrays, **summary)
