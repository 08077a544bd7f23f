"""Figures 2-5 of the paper, from a Result. The time axis is k * tau in seconds (the paper's
figures label time steps as seconds; ours are true seconds, 5 s for N = 100 at tau = 0.05)."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ._io import atomic_write
from .labels import axis_label, control_labels, output_labels, state_labels

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .compare import Comparison, MethodRow
    from .monte_carlo import MonteCarloResult
    from .problem import Problem
    from .result import Result

FIGURES = {
    "fig2_output.png": "Figure 2: final output trajectory and real output trajectory",
    "fig3_states.png": "Figure 3: final state trajectories and original state trajectories",
    "fig4_control.png": "Figure 4: final control trajectory",
    "fig5_stationary.png": "Figure 5: stationary condition",
}


def _figure(rows: int, cols: int, title: str) -> "Figure":
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.0 * cols, 2.6 * rows + 0.6), layout="constrained")
    fig.suptitle(title)
    return fig


def _grid(n: int) -> tuple[int, int]:
    """Rows and columns for n panels: one column up to 2, two columns beyond."""
    return (n, 1) if n <= 2 else ((n + 1) // 2, 2)


def _draw_bounds(ax: "Axes", lo: np.ndarray | None, hi: np.ndarray | None, i: int) -> None:
    """The finite bounds of entry i as dashed red lines (labelled once per panel)."""
    label: str | None = "bound"
    for b in (lo, hi):
        if b is not None and np.isfinite(b[i]):
            ax.axhline(float(b[i]), color="tab:red", ls="--", lw=1.0, label=label)
            label = None


def figure_output(result: "Result") -> "Figure":
    """Figure 2: y_hat (output estimate) against the measured output y, one panel per output."""
    ny = result.y.shape[1]
    rows, cols = _grid(ny)
    fig = _figure(rows, cols, FIGURES["fig2_output.png"])
    t = result.t
    names = [f"y{i + 1} = {axis_label(lab)}" for i, lab in enumerate(output_labels(result.model, ny))]
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False).ravel())
    for ax in axes[ny:]:
        ax.set_visible(False)
    for i, (ax, name) in enumerate(zip(axes, names)):
        ax.plot(t, result.y[:, i], ".", ms=3, color="0.5", label="real output y (measured)")
        ax.plot(t, result.y_hat[:, i], "-", lw=1.5, label="final output estimate y_hat")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    ax.set_xlabel("time k * tau [s]")
    fig.axes[0].legend(loc="best", fontsize=8)
    return fig


def figure_states(result: "Result") -> "Figure":
    """Figure 3: x_hat against the real system's states, one panel per state."""
    nx = result.x_hat.shape[1]
    rows, cols = _grid(nx)
    fig = _figure(rows, cols, FIGURES["fig3_states.png"])
    t = result.t
    names = [f"x{i + 1} = {axis_label(lab)}" for i, lab in enumerate(state_labels(result.model, nx))]
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False).ravel())
    for ax in axes[nx:]:
        ax.set_visible(False)
    for i, ax in enumerate(axes[:nx]):
        ax.plot(t, result.x_true[:, i], "-", color="0.5", lw=2.5, alpha=0.6, label="original state x")
        ax.plot(t, result.x_hat[:, i], "-", lw=1.2, label="final state estimate x_hat")
        _draw_bounds(ax, result.x_min, result.x_max, i)
        ax.set_ylabel(names[i])
        ax.grid(alpha=0.3)
        if i >= nx - cols:
            ax.set_xlabel("time k * tau [s]")
    fig.axes[0].legend(loc="best", fontsize=8)
    return fig


def _panels(result: "Result", title: str, panels: list[tuple[np.ndarray, str, str]],
            bounds: tuple[np.ndarray | None, np.ndarray | None] = (None, None)) -> "Figure":
    """One panel per (values (N,) or (N, nu): one line per input, legend, y label), each a step plot
    over k * tau (no legend box when the legend is empty); `bounds` (lo, hi), one entry per panel,
    drawn where finite."""
    fig = _figure(len(panels), 1, title)
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0])
    for i, (ax, (values, legend, label)) in enumerate(zip(axes, panels)):
        ax.step(result.t[:-1], values, where="post", lw=1.5, label=legend)
        ax.axhline(0.0, color="0.6", lw=0.8)
        _draw_bounds(ax, bounds[0], bounds[1], i)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if legend or ax.get_legend_handles_labels()[1]:
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time k * tau [s]")
    return fig


def figure_control(result: "Result") -> "Figure":
    """Figure 4: the applied control u(k) (the cart-pole's force), one panel per input."""
    u = result.u.reshape(len(result.u), -1)
    labels = control_labels(result.model, u.shape[1])
    unit: Callable[[tuple[str, str]], str] = lambda lab: f" [{lab[1]}]" if lab[1] else ""  # noqa: E731
    return _panels(result, FIGURES["fig4_control.png"],
                   [(u[:, j], "", f"u{'' if u.shape[1] == 1 else j + 1}{unit(lab)}") for j, lab in enumerate(labels)],
                   bounds=(result.u_min, result.u_max))


#: The unit of a derivative of the cost J (dimensionless, the paper's "units") by a force [N].
GRADIENT_UNIT = "[cost per N of force]"


def hamiltonian_gradient(result: "Result", problem: "Problem") -> np.ndarray:
    """dH/du(k) of eq. (45) along the iterate of `result`, with the costate of eq. (38), shape (N,).

    The paper's sweep, written out on the returned x_bar, x_hat and applied u (deviations from the
    model's equilibrium, zero for the built-in models):
    p(N) = S x_bar(N) (eqs. 40-41), dH/du(k) = 2R u(k) + B(k)' p(k+1) and
    p(k) = Q x_bar(k) + A(k)' p(k+1), with A(k), B(k) the Jacobians of f at (x_hat(k), u(k)) and
    S = `problem.terminal_weight()`; `problem` must be the one `result` was solved from.

    For the open-loop variant this is `result.dH_du`. For the stabilized variant `result.dH_du` is
    dJ/dv instead: its costate p_cl runs on A(k) - B(k) K and gains -2R u(k) K', so
    p_cl(k) = Q x_bar(k) + A(k)' p_cl(k+1) - K' dJ/dv(k), and the difference d = p - p_cl obeys
    d(k) = A(k)' d(k+1) + K' dJ/dv(k), d(N) = 0. In exact arithmetic the two vanish together; in
    practice the open-loop sweep amplifies whatever residual dJ/dv has left by the open-loop growth
    (about 1.32 per step on the paper's example, 1.32^100 ~ 1e12 over the horizon), so at a
    converged stabilized iterate dH/du is that residual times up to about 1e11, not zero.
    """
    N = result.u.shape[0]
    plant = problem.plant()
    x_eq, u_eq = np.asarray(plant.x_eq), np.asarray(plant.u_eq)
    u = result.u.reshape(N, -1)
    R = np.atleast_2d(problem.R)
    S = problem.terminal_weight()
    p = S @ (result.x_bar[N] - x_eq)
    grad = np.empty_like(u)
    for k in range(N - 1, -1, -1):
        A, B = plant.jacobians(result.x_hat[k], u[k] if u.shape[1] > 1 else u[k, 0])
        grad[k] = 2.0 * R @ (u[k] - u_eq) + B.T @ p
        p = problem.Q @ (result.x_bar[k] - x_eq) + A.T @ p
    return grad.reshape(result.u.shape)


def figure_stationary(result: "Result", problem: "Problem | None" = None) -> "Figure":
    """Figure 5: the stationary condition.

    Open-loop variant: dH/du(k) of eq. (45), which is `result.dH_du`. Stabilized variant:
    `result.dH_du` is dJ/dv(k), the gradient the iteration steps on, and is labelled so; given
    `problem` (the one solved), a second panel shows the paper's dH/du of eq. (45) with the costate
    of eq. (38) on the same iterate (see `hamiltonian_gradient` for why it is not zero there).
    """
    title = FIGURES["fig5_stationary.png"]
    if result.variant == "open_loop":
        return _panels(result, title, [(result.dH_du, "dH/du(k), eq. (45), costate (38)",
                                        f"dH/du {GRADIENT_UNIT}")])
    panels = [(result.dH_du, "dJ/dv(k), stabilized sweep (u = v - K x_hat)",
               f"dJ/dv {GRADIENT_UNIT}")]
    if problem is not None:
        panels.append((hamiltonian_gradient(result, problem),
                       "dH/du(k), eq. (45), costate (38)",
                       f"dH/du {GRADIENT_UNIT}"))
    return _panels(result, title, panels)


def save_figures(result: "Result", folder: str | os.PathLike[str], *, problem: "Problem | None" = None,
                 dpi: int = 120) -> list[str]:
    """Write Figures 2-5 as PNG into `folder` (atomically); returns the paths. `problem` (the one
    `result` was solved from) adds eq. (45) to Figure 5 for the stabilized variant."""
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    makers: tuple[Callable[["Result"], "Figure"], ...] = (figure_output, figure_states, figure_control,
                                                          lambda r: figure_stationary(r, problem))
    paths = []
    for name, make in zip(FIGURES, makers):
        fig = make(result)
        path = os.path.join(folder, name)
        atomic_write(path, lambda tmp, fig=fig: fig.savefig(tmp, dpi=dpi, format="png"))  # type: ignore[misc]
        paths.append(path)
    return paths


def _on_scale(comparison: "Comparison") -> tuple[list["MethodRow"], list["MethodRow"]]:
    """Rows to draw and rows left out: a method that mostly fell or costs over ten times the best
    would squash the others onto one bin, so it is named in the title instead."""
    finite = [r for r in comparison.rows if r.mc.finite.any()]
    best = min((r.mc.mean_finite for r in finite), default=np.inf)
    shown = [r for r in finite if r.mc.fall_rate <= 0.5 and r.mc.mean_finite <= 10 * best]
    return shown, [r for r in comparison.rows if r not in shown]


def _note_left_out(ax: "Axes", rows: list["MethodRow"]) -> None:
    if rows:
        ax.set_title("off scale, not drawn: " + "; ".join(
            f"{r.name} (mean cost of the finite episodes {r.mc.mean_finite:.3g}, fall rate {r.mc.fall_rate:.2f})"
            for r in rows), fontsize=8)


def figure_cost_distributions(comparison: "Comparison") -> "Figure":
    """Histograms of the per-episode cost of each method (finite episodes, SA estimator in the loop)."""
    shown, left = _on_scale(comparison)
    fig = _figure(1, 1, "Cost over Monte Carlo episodes (SA estimator in the loop)")
    fig.set_figwidth(8.0)
    ax = fig.subplots()
    _note_left_out(ax, left)
    costs = [r.mc.cost[r.mc.finite] for r in shown]
    if costs:
        lo, hi = min(c.min() for c in costs), max(c.max() for c in costs)
        bins: Any = np.linspace(lo, hi, 60) if hi > lo else 10  # Any: Axes.hist's stub takes no ndarray
        for row, c in zip(shown, costs):
            ax.hist(c, bins=bins, histtype="step", lw=1.5,
                    label=f"{row.name}: mean {row.mc.mean_finite:.2f} [{row.mc.ci95_finite[0]:.2f}, "
                          f"{row.mc.ci95_finite[1]:.2f}]" + ("" if row.mc.finite.all() else
                                                              f" ({row.mc.nonfinite_rate:.1%} blew up, not drawn)"))
        ax.legend(fontsize=8)
    ax.set_xlabel("episode cost J (eq. 25 integrand on the true state)")
    ax.set_ylabel("episodes")
    ax.grid(alpha=0.3)
    return fig


def figure_mean_trajectories(comparison: "Comparison", tau: float) -> "Figure":
    """Mean +- one standard deviation of theta and x_cart over the episodes, per method."""
    shown, left = _on_scale(comparison)
    fig = _figure(2, 1, "Mean trajectories over Monte Carlo episodes (band: +- 1 std)")
    fig.set_figwidth(8.0)
    axes = fig.subplots(2, 1, sharex=True)
    _note_left_out(axes[0], left)
    for row in shown:
        t = np.arange(row.mc.x_mean.shape[0]) * tau
        for ax, i in zip(axes, (0, 2)):
            mean, std = row.mc.x_mean[:, i], row.mc.x_std[:, i]
            (line,) = ax.plot(t, mean, lw=1.5, label=row.name)
            ax.fill_between(t, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    axes[0].set_ylabel("theta [rad]")
    axes[1].set_ylabel("x [m]")
    axes[1].set_xlabel("time k * tau [s]")
    if shown:
        axes[0].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    return fig


def figure_closed_loop(episodes: "dict[str, MonteCarloResult]", tau: float, model: str = "cartpole", *,
                       bounds: "dict[str, np.ndarray | None] | None" = None) -> "Figure":
    """One closed-loop episode per controller ({name: the MonteCarloResult of a one-episode run}):
    every state and the applied control over time, with the finite bounds dashed."""
    first = next(iter(episodes.values()))
    nx = first.x_mean.shape[1]
    u0 = first.u_mean.reshape(len(first.u_mean), -1)
    nu = u0.shape[1]
    names = [axis_label(lab) for lab in state_labels(model, nx)] + [axis_label(lab) for lab in control_labels(model, nu)]
    rows, cols = _grid(nx + nu)
    fig = _figure(rows, cols, "One closed-loop episode (the real system, the estimator in the loop)")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False).ravel())
    for ax in axes[nx + nu:]:
        ax.set_visible(False)
    b = bounds or {}
    for name, mc in episodes.items():
        t = np.arange(mc.x_mean.shape[0]) * tau
        u = mc.u_mean.reshape(len(mc.u_mean), -1)
        for i in range(nx):
            axes[i].plot(t, mc.x_mean[:, i], lw=1.3, label=name)
        for j in range(nu):
            axes[nx + j].step(t[:-1], u[:, j], where="post", lw=1.3, label=name)
    for i in range(nx):
        _draw_bounds(axes[i], b.get("x_min"), b.get("x_max"), i)
    for j in range(nu):
        _draw_bounds(axes[nx + j], b.get("u_min"), b.get("u_max"), j)
    for ax, name in zip(axes, names):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    for ax in axes[max(0, nx + nu - cols):nx + nu]:
        ax.set_xlabel("time k * tau [s]")
    axes[0].legend(fontsize=8)
    return fig


def save_comparison_figures(comparison: "Comparison", folder: str | os.PathLike[str], tau: float, *,
                            dpi: int = 120) -> list[str]:
    """Write the cost distributions and the mean trajectories as PNG into `folder`."""
    folder = os.fspath(folder)
    os.makedirs(folder, exist_ok=True)
    out = []
    for name, fig in (("compare_costs.png", figure_cost_distributions(comparison)),
                      ("compare_trajectories.png", figure_mean_trajectories(comparison, tau))):
        path = os.path.join(folder, name)
        atomic_write(path, lambda tmp, fig=fig: fig.savefig(tmp, dpi=dpi, format="png"))  # type: ignore[misc]
        out.append(path)
    return out


def figure_sweep(ds: Any, x: str, y: str, *, select: dict[str, Any] | None = None) -> "Figure":
    """A robustness map of a `sasc.sweep` Dataset: per policy (one row each), the expected cost
    (eq. 25, log colour scale; cells where an episode blew up, +inf, in their own colour) and the
    fall rate, over the grid fields `x` and `y`. Other grid dimensions must have one value, or be
    fixed by `select` ({field: value})."""
    from matplotlib.colors import ListedColormap, LogNorm, Normalize
    from matplotlib.patches import Patch

    for name in (x, y):
        if not isinstance(name, str):
            raise TypeError(f"x and y must be grid field names, got {type(name).__name__}")
        if name not in ds.dims or name == "policy":
            raise ValueError(f"{'x' if name == x else 'y'}: {name!r} is not a grid dimension of this sweep "
                             f"(dimensions: {', '.join(d for d in ds.dims if d != 'policy')})")
    if x == y:
        raise ValueError(f"x and y must differ, both are {x!r}")
    if select:
        ds = ds.sel(select)
    rest = [d for d in ds.dims if d not in (x, y, "policy")]
    for d in rest:
        if ds.sizes[d] != 1:
            raise ValueError(f"select: dimension {d!r} has {ds.sizes[d]} values; fix one with select={{{d!r}: ...}}")
    ds = ds.isel({d: 0 for d in rest})
    policies = [str(p) for p in ds["policy"].values]
    cost = ds["expected_cost"].transpose("policy", y, x).values
    fall = ds["fall_rate"].transpose("policy", y, x).values
    finite = cost[np.isfinite(cost) & (cost > 0)]
    norm = LogNorm(finite.min(), finite.max()) if finite.size and finite.max() > finite.min() else (
        LogNorm(finite.min() / 2, finite.min() * 2) if finite.size else Normalize(0, 1))
    fig = _figure(len(policies), 2, f"Robustness map over {x} and {y}")
    fig.set_figheight(3.0 * len(policies) + 0.8)
    axes = np.atleast_2d(fig.subplots(len(policies), 2, squeeze=False))
    xs, ys = [f"{v:g}" if isinstance(v, float) else str(v) for v in ds[x].values], \
        [f"{v:g}" if isinstance(v, float) else str(v) for v in ds[y].values]
    inf_colour = ListedColormap(["crimson"])
    for row, name in enumerate(policies):
        ax_c, ax_f = axes[row]
        c = np.ma.masked_invalid(np.where(np.isfinite(cost[row]), cost[row], np.nan))
        mesh = ax_c.pcolormesh(c, norm=norm, cmap="viridis")
        blown = np.ma.masked_where(np.isfinite(cost[row]), np.ones_like(cost[row]))
        ax_c.pcolormesh(blown, cmap=inf_colour, vmin=0, vmax=1)
        fig.colorbar(mesh, ax=ax_c, label="expected cost (log)")
        mesh_f = ax_f.pcolormesh(fall[row], cmap="magma_r", vmin=0.0, vmax=1.0)
        fig.colorbar(mesh_f, ax=ax_f, label="fall rate")
        for ax, what in ((ax_c, "expected cost"), (ax_f, "fall rate")):
            ax.set_title(f"{name}: {what}", fontsize=9)
            ax.set_xticks(np.arange(len(xs)) + 0.5, xs, fontsize=7)
            ax.set_yticks(np.arange(len(ys)) + 0.5, ys, fontsize=7)
            ax.set_xlabel(x)
            ax.set_ylabel(y)
        if not np.isfinite(cost[row]).all():
            ax_c.legend(handles=[Patch(color="crimson", label="inf: an episode blew up")], fontsize=7, loc="upper right")
    return fig


def save_sweep_figure(ds: Any, path: str | os.PathLike[str], x: str, y: str, *,
                      select: dict[str, Any] | None = None,
                      dpi: int = 120) -> str:
    """Write `figure_sweep` as PNG to `path` (atomically); returns the path."""
    fig = figure_sweep(ds, x, y, select=select)
    path = os.fspath(path)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    return path
