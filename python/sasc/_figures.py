"""The figures behind the results' ``plot()`` methods.

`Result.plot` draws the paper's Figures 2-5 with the functions of `sasc.plot`. `IlqrResult`,
`Simulation` and `MonteCarloResult` carry no sampling time nor model name, so their figures are
drawn here over time steps k, or, given the problem they came from, over k * tau [s] with the
model's names and units. matplotlib is imported when a figure is drawn, and figures are made with
`matplotlib.figure.Figure` (no pyplot, no display needed), as in `sasc.plot`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Callable, Literal, Mapping

import numpy as np

from .labels import axis_label, control_labels, output_labels, state_labels

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .monte_carlo import MonteCarloResult
    from .problem import Problem
    from .result import Result
    from .simulation import Simulation
    from .solvers import IlqrResult

#: The figures of each result's ``plot(which=...)``, in the order ``which="all"`` gives them.
RESULT_FIGURES = ("output", "states", "control", "stationary")
ILQR_FIGURES = ("trajectories", "cost")
MONTE_CARLO_FIGURES = ("cost", "trajectories")
ResultFigure = Literal["output", "states", "control", "stationary"]
IlqrFigure = Literal["trajectories", "cost"]
MonteCarloFigure = Literal["cost", "trajectories"]


def pick(which: Any, makers: Mapping[str, Callable[[], "Figure"]]) -> "Figure | list[Figure]":
    """The figure named `which`, or all of them (a list, in `makers`' order) for "all"."""
    if not isinstance(which, str):
        raise TypeError(f"which must be 'all' or one of {', '.join(map(repr, makers))}, got {type(which).__name__}")
    if which == "all":
        return [make() for make in makers.values()]
    if which not in makers:
        raise ValueError(f"which must be 'all' or one of {', '.join(map(repr, makers))}, got {which!r}")
    return makers[which]()


def result_figures(result: "Result", which: Any, problem: "Problem | None") -> "Figure | list[Figure]":
    """Figures 2-5 of `sasc.plot` for `result` (`problem` gives Figure 2 the noise-free output of a user's
    model for its residual panels, and adds eq. (45) to Figure 5, stabilized variant)."""
    from . import plot

    return pick(which, {"output": lambda: plot.figure_output(result, problem), "states": lambda: plot.figure_states(result),
                        "control": lambda: plot.figure_control(result),
                        "stationary": lambda: plot.figure_stationary(result, problem)})


# --- own figures -------------------------------------------------------------------------------------

def _panels(n: int, title: str) -> tuple["Figure", list["Axes"]]:
    """A figure with exactly n panels (one column up to 2, two beyond) and its axes."""
    from matplotlib.figure import Figure

    rows, cols = (n, 1) if n <= 2 else ((n + 1) // 2, 2)
    fig = Figure(figsize=(5.0 * cols, 2.4 * rows + 0.6), layout="constrained")
    fig.suptitle(title)
    axes = list(np.asarray(fig.subplots(rows, cols, squeeze=False)).ravel())
    for ax in axes[n:]:
        ax.remove()
    return fig, axes[:n]


class _Axis:
    """Time axis and names of a problem's model, or time steps and x[i], u[i], y[i] without one."""

    def __init__(self, problem: "Problem | None") -> None:
        self.tau = 1.0 if problem is None else problem.sampling_time
        self.xlabel = "time step k" if problem is None else "time k * tau [s]"
        self.model = "" if problem is None else problem.plant().name

    def t(self, n: int) -> np.ndarray:
        return np.arange(n) * self.tau

    def names(self, nx: int, nu: int, ny: int = 0) -> tuple[list[str], list[str], list[str]]:
        return ([axis_label(lab) for lab in state_labels(self.model, nx)],
                [axis_label(lab) for lab in control_labels(self.model, nu)],
                [axis_label(lab) for lab in output_labels(self.model, ny)])


def _columns(a: np.ndarray) -> np.ndarray:
    """Controls (N,) or (N, nu) as (N, nu)."""
    return a.reshape(len(a), -1)


def _finish(axes: list["Axes"], labels: list[str], xlabel: str) -> None:
    for ax, label in zip(axes, labels):
        ax.set_ylabel(label)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)


def ilqr_trajectories(r: "IlqrResult", problem: "Problem | None") -> "Figure":
    """One panel per state (x, over k = 0..N) and per input (u, a step over k = 0..N-1)."""
    axis = _Axis(problem)
    u = _columns(r.u)
    nx, nu = r.x.shape[1], u.shape[1]
    fig, axes = _panels(nx + nu, f"iLQR/DDP: the optimised trajectory ({r.status})")
    t = axis.t(r.x.shape[0])
    for i in range(nx):
        axes[i].plot(t, r.x[:, i], lw=1.5)
    for j in range(nu):
        axes[nx + j].step(t[:-1], u[:, j], where="post", lw=1.5)
    states, controls, _ = axis.names(nx, nu)
    _finish(axes, states + controls, axis.xlabel)
    return fig


def ilqr_cost(r: "IlqrResult") -> "Figure":
    """J of the initial rollout and after each completed iteration (log scale when all are > 0)."""
    fig, (ax,) = _panels(1, f"iLQR/DDP: cost per iteration ({r.status})")
    fig.set_figheight(3.2)
    costs = np.asarray(r.cost_history)
    if costs.size:
        ax.plot(np.arange(costs.size), costs, "o-", ms=3, lw=1.2)
        if np.all(costs > 0):
            ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "no iterate: the initial rollout overflowed", ha="center", va="center",
                transform=ax.transAxes)
    _finish([ax], ["cost J"], "iteration (0: the initial rollout)")
    return fig


def simulation_figure(s: "Simulation", problem: "Problem | None") -> "Figure":
    """One panel per state x(k), per measured output y(k) (dots) and per input u(k) (a step)."""
    axis = _Axis(problem)
    u = _columns(s.u)
    nx, ny, nu = s.x.shape[1], s.y.shape[1], u.shape[1]
    seed = "" if s.seed is None else f", seed {s.seed}"
    fig, axes = _panels(nx + ny + nu, f"One realisation of the stochastic system (eqs. 21-22{seed})")
    t = axis.t(s.x.shape[0])
    for i in range(nx):
        axes[i].plot(t, s.x[:, i], lw=1.5, label="state x")
    for i in range(ny):
        axes[nx + i].plot(t, s.y[:, i], ".", ms=3, color="0.4", label="measured y")
    for j in range(nu):
        axes[nx + ny + j].step(t[:-1], u[:, j], where="post", lw=1.5, label="control u")
    states, controls, outputs = axis.names(nx, nu, ny)
    _finish(axes, states + [f"y: {o}" for o in outputs] + controls, axis.xlabel)
    return fig


def _estimator(name: str) -> str:
    return {"sa": "SA", "ekf": "EKF"}.get(name, name)


def monte_carlo_cost(mc: "MonteCarloResult") -> "Figure":
    """A histogram of the finite episodes' costs, with their mean as a dashed line."""
    fig, (ax,) = _panels(1, f"Cost over {mc.episodes} Monte Carlo episodes ({_estimator(mc.estimator)} estimator "
                            "in the loop)")
    fig.set_figheight(3.4)
    costs = mc.cost[mc.finite]
    if costs.size:
        bins = int(min(60, max(10, math.sqrt(costs.size))))
        ax.hist(costs, bins=bins if np.ptp(costs) > 0 else 1, alpha=0.6, label="episodes")
        ax.axvline(mc.mean_finite, color="k", ls="--", lw=1.2, label=f"mean {mc.mean_finite:.6g}")
        ax.legend(fontsize=8)
    if costs.size < mc.episodes:
        ax.set_title(f"{mc.episodes - costs.size} of {mc.episodes} episodes blew up (non-finite): not drawn",
                     fontsize=9)
    _finish([ax], ["episodes"], "episode cost J (eq. 25 integrand on the true state)")
    return fig


def monte_carlo_trajectories(mc: "MonteCarloResult", problem: "Problem | None") -> "Figure":
    """Mean +- one standard deviation over the finite episodes of every state and input."""
    axis = _Axis(problem)
    u_mean, u_std = _columns(mc.u_mean), _columns(mc.u_std)
    nx, nu = mc.x_mean.shape[1], u_mean.shape[1]
    fig, axes = _panels(nx + nu, f"Mean trajectories over {mc.episodes} Monte Carlo episodes (band: +- 1 std)")
    t = axis.t(mc.x_mean.shape[0])
    for i in range(nx):
        mean, std = mc.x_mean[:, i], mc.x_std[:, i]
        axes[i].plot(t, mean, lw=1.5)
        axes[i].fill_between(t, mean - std, mean + std, alpha=0.25)
    for j in range(nu):
        mean, std = u_mean[:, j], u_std[:, j]
        axes[nx + j].step(t[:-1], mean, where="post", lw=1.5)
        axes[nx + j].fill_between(t[:-1], mean - std, mean + std, step="post", alpha=0.25)
    states, controls, _ = axis.names(nx, nu)
    _finish(axes, states + controls, axis.xlabel)
    return fig
