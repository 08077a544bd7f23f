"""Figures 2-5 of the paper, from a Result, the iteration's convergence, the Monte Carlo comparison,
the robustness map, and an animation of the cart-pole (`animate`). The time axis is k * tau in
seconds (the paper's figures label time steps as seconds; ours are true seconds, 5 s for N = 100 at
tau = 0.05)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ._io import atomic_write
from .labels import LABELS, axis_label, control_labels, output_labels, state_labels

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .compare import Comparison, MethodRow
    from .monte_carlo import MonteCarloResult
    from .problem import Problem
    from .result import Result

#: The file formats the figures can be written in (`save_figure`'s `format`, `sasc run --format`).
FIGURE_FORMATS = ("png", "pdf", "svg")
#: The default format and resolution of every figure file [dots per inch] (`--format`, `--dpi`).
DEFAULT_FORMAT = "png"
DEFAULT_DPI = 120
#: The largest resolution a figure file may ask for [dots per inch].
MAX_DPI = 1200


def check_format(format: Any) -> str:
    """`format` if it is one of `FIGURE_FORMATS`; ValueError naming the parameter otherwise."""
    if not isinstance(format, str) or format not in FIGURE_FORMATS:
        raise ValueError(f"format must be one of {', '.join(map(repr, FIGURE_FORMATS))}, got {format!r:.80}")
    return format


def check_dpi(dpi: Any, name: str = "dpi") -> float:
    """`dpi` as a float if it is a real number in (0, MAX_DPI]; ValueError naming `name` otherwise."""
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number of dots per inch, got {type(dpi).__name__}")
    if not 0 < float(dpi) <= MAX_DPI:  # also NaN
        raise ValueError(f"{name} must be in (0, {MAX_DPI}] dots per inch, got {dpi}")
    return float(dpi)


def figure_file(name: str, format: str = DEFAULT_FORMAT) -> str:
    """A figure's file name in `format`: "fig2_output.png", "svg" -> "fig2_output.svg"."""
    return os.path.splitext(name)[0] + "." + check_format(format)


def save_figure(fig: "Figure", path: str | os.PathLike[str], *, dpi: float = DEFAULT_DPI,
                format: str | None = None) -> str:
    """Write `fig` to `path` atomically; returns the path as a string.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or path-like
        The file; its extension gives the format when `format` is None (one of `FIGURE_FORMATS`).
    dpi : float
        Resolution [dots per inch], in (0, MAX_DPI]: the pixel size of a PNG is the figure's size
        in inches times `dpi` (PDF and SVG are vector formats: it sets the resolution of images
        inside them only).
    format : {"png", "pdf", "svg"}, optional
    """
    path = os.fspath(path)
    if format is None:
        suffix = os.path.splitext(path)[1].lstrip(".").lower()
        if suffix not in FIGURE_FORMATS:
            raise ValueError(f"path: {path!r} does not end in {', '.join('.' + f for f in FIGURE_FORMATS)}; "
                             "give the format")
        format = suffix
    fmt = check_format(format)
    resolution = check_dpi(dpi)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=resolution, format=fmt))
    return path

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


def noise_free_output(result: "Result", problem: "Problem | None" = None) -> np.ndarray | None:
    """h(x_true(k)), the output of the real system without its measurement noise, shape (N+1, ny).

    With `problem` (the one `result` was solved from) it is the model's output map,
    `problem.plant().output`, row by row; without it, the columns a built-in model's h picks
    (`labels.LABELS[model]["measured"]`: the cart-pole's theta and x_cart). None for another model
    without `problem` (its h is not known from the result alone).
    """
    if problem is not None:
        plant = problem.plant()
        return np.array([np.asarray(plant.output(x), dtype=float).reshape(-1) for x in result.x_true])
    known = LABELS.get(result.model)
    if known is None or len(known["states"]) != result.x_true.shape[1]:
        return None
    return result.x_true[:, list(known["measured"])]


def figure_output(result: "Result", problem: "Problem | None" = None) -> "Figure":
    """Figure 2: y_hat (output estimate) against the measured output y, one panel per output, each
    with a residual panel below it against the noise-free output h(x_true):

    - the measurement noise y - h(x_true) (the points), and
    - the estimate's output error y_hat - h(x_true) = h(x_hat) - h(x_true) (the line),

    in the output's unit over the same time axis k * tau [s]. At a small MSE the measured points
    sit on the estimate's line in the top panel; the residuals show which is which. h(x_true) is
    `noise_free_output(result, problem)`; without it (another model and no `problem`) the
    residual panels are left out.
    """
    ny = result.y.shape[1]
    rows, cols = _grid(ny)
    truth = noise_free_output(result, problem)
    with_residuals = truth is not None and truth.shape == result.y.shape
    fig = _figure(rows, cols, FIGURES["fig2_output.png"])
    t = result.t
    labels = output_labels(result.model, ny)
    names = [f"y{i + 1} = {axis_label(lab)}" for i, lab in enumerate(labels)]
    if with_residuals:
        fig.set_figheight(3.9 * rows + 0.6)
        grid = fig.add_gridspec(2 * rows, cols, height_ratios=[2.0, 1.0] * rows)
        axes: list[Axes] = []
        below: list[Axes] = []
        for i in range(rows * cols):
            r, c = divmod(i, cols)
            top = fig.add_subplot(grid[2 * r, c], sharex=axes[0] if axes else None)
            axes.append(top)
            below.append(fig.add_subplot(grid[2 * r + 1, c], sharex=top))
    else:
        axes = list(np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()))
        below = []
    for ax in axes[ny:] + below[ny:]:
        ax.set_visible(False)
    for i, (ax, name) in enumerate(zip(axes, names)):
        ax.plot(t, result.y[:, i], ".", ms=3, color="0.5", label="real output y (measured)")
        ax.plot(t, result.y_hat[:, i], "-", lw=1.5, label="final output estimate y_hat")
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    if with_residuals:
        assert truth is not None
        def rms(a: np.ndarray) -> float:
            return float(np.sqrt(np.mean(a**2)))

        for i, ax in enumerate(below[:ny]):
            ax.axhline(0.0, color="0.6", lw=0.8)
            noise, error = result.y[:, i] - truth[:, i], result.y_hat[:, i] - truth[:, i]
            ax.plot(t, noise, "o", ms=3.5, mfc="none", mew=0.8, color="0.45",
                    label=f"measurement noise y - h(x_true) (RMS {rms(noise):.2e})", gid="measurement_noise")
            ax.plot(t, error, "-", lw=1.0, color="tab:orange",
                    label=f"estimation error y_hat - h(x_true) (RMS {rms(error):.2e})", gid="estimation_error")
            unit = labels[i][1]
            ax.set_ylabel(f"y{i + 1} residual" + (f" [{unit}]" if unit else ""))
            ax.grid(alpha=0.3)
        below[0].legend(loc="best", fontsize=7)
    last = (below if with_residuals else axes)[:ny]
    for ax in last[max(0, ny - cols):]:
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
                 dpi: float = DEFAULT_DPI, format: str = DEFAULT_FORMAT) -> list[str]:
    """Write Figures 2-5 into `folder` (atomically), as PNG or another of `FIGURE_FORMATS` (the
    names of `FIGURES` with that extension); returns the paths. `problem` (the one `result` was
    solved from) adds eq. (45) to Figure 5 for the stabilized variant and gives Figure 2's
    residuals the model's own output map."""
    folder = os.fspath(folder)
    check_format(format)
    check_dpi(dpi)
    os.makedirs(folder, exist_ok=True)
    makers: tuple[Callable[["Result"], "Figure"], ...] = (
        lambda r: figure_output(r, problem), figure_states, figure_control, lambda r: figure_stationary(r, problem))
    return [save_figure(make(result), os.path.join(folder, figure_file(name, format)), dpi=dpi, format=format)
            for name, make in zip(FIGURES, makers)]


#: The file `sasc run` writes `figure_convergence` to (with the extension of --format).
CONVERGENCE_FIGURE = "convergence.png"


def figure_convergence(result: "Result", problem: "Problem | None" = None) -> "Figure":
    """The iteration's history (`result.history`), per completed iteration i = 1, 2, ...:

    - the cost J of eq. (33) after the iteration (log scale when it spans a decade or more, else
      linear: the paper's example goes from 752 to 745),
    - the step sizes the stopping test compares with eps (log scale): ``max_k |change of xhat(k)|``
      (dx), ``max_k |change of the applied u(k)|`` (du; none at the first iteration, which has no
      earlier control) and ``max_k |step on v(k)|`` (dv). dx is the largest change over all states,
      in their own units (the cart-pole's rad, rad/s, m, m/s); du and dv are in the control's unit.
      With `problem`, its tolerance `settings.eps` is drawn dashed: the run converged once all three
      were below it.
    - the gradient norm ``max_k |dJ/dv(k)|`` (open loop: ``max_k |dH/du(k)|``; log scale).

    A run without a completed iteration (its first diverged) gives empty panels that say so.
    """
    h = result.history
    n = len(h.cost)
    it = np.arange(1, n + 1)
    fig = _figure(3, 1, f"SASC iteration ({result.variant}, {result.step_rule}):\n{result.status}, "
                        f"{result.iterations} iterations")  # two lines: one is wider than the 5-inch column
    axes = fig.subplots(3, 1, sharex=True)
    unit = control_labels(result.model, 1 if result.u.ndim == 1 else result.u.shape[1])[0][1]
    u_unit = f" [{unit}]" if unit else ""

    def positive(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a, dtype=float)
        return np.where(np.isfinite(a) & (a > 0), a, np.nan)  # log scale: inf (du[0]) and 0 are not drawn

    axes[0].plot(it, positive(h.cost), "o-", ms=3, lw=1.3, label="cost J (eq. 33)", gid="cost")
    axes[0].set_ylabel("cost J")
    for name, values, what in (("dx", h.dx, "max_k |change of x_hat(k)|"),
                               ("du", h.du, f"max_k |change of u(k)|{u_unit}"),
                               ("dv", h.dv, f"max_k |step on v(k)|{u_unit}")):
        axes[1].plot(it, positive(values), "o-", ms=3, lw=1.2, label=f"{name}: {what}", gid=name)
    if problem is not None:
        axes[1].axhline(problem.settings.eps, color="tab:red", ls="--", lw=1.0,
                        label=f"tolerance eps = {problem.settings.eps:g}")
    axes[1].set_ylabel("step size")
    gradient = "max_k |dJ/dv(k)|" if result.variant != "open_loop" else "max_k |dH/du(k)|"
    axes[2].plot(it, positive(h.grad_norm), "o-", ms=3, lw=1.2, color="tab:purple", label=gradient, gid="grad_norm")
    axes[2].set_ylabel(f"gradient {GRADIENT_UNIT}")
    axes[2].set_xlabel("iteration i")
    for i, ax in enumerate(axes):
        drawn = positive(np.concatenate([np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]))
        drawn = drawn[np.isfinite(drawn)]
        # The cost on a log scale when it spans a decade or more (else a linear axis reads better);
        # the step sizes and the gradient always.
        if drawn.size and (i > 0 or drawn.max() >= 10.0 * drawn.min()):
            ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both" if n else "major")
        if n:
            ax.legend(loc="upper right", fontsize=7)
        else:
            ax.text(0.5, 0.5, "no completed iteration (the first diverged)", ha="center", va="center",
                    transform=ax.transAxes)
    if n:
        axes[2].set_xlim(0.5, n + 0.5)
        from matplotlib.ticker import MaxNLocator

        axes[2].xaxis.set_major_locator(MaxNLocator(integer=True))
    return fig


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


#: The cost histogram switches to a log cost axis (log-spaced bins, log counts) when the largest
#: finite cost drawn exceeds the smallest by more than this factor (two decades).
LOG_COST_SPAN = 100.0


def left_out_episodes(comparison: "Comparison") -> list[str]:
    """What `figure_cost_distributions` leaves out, one sentence each: the methods drawn off scale
    (as its title says) and, for each method drawn, the episodes that blew up (non-finite: their
    cost is +inf, `MonteCarloResult.finite` is False), e.g. "12 of 10000 LQR episodes blew up (cost
    inf) and are not drawn". Episodes that fell (``|theta|`` past the fall limit) but stayed finite
    are drawn."""
    shown, left = _on_scale(comparison)
    notes = [f"{r.name}: off scale, not drawn (mean cost of its finite episodes {r.mc.mean_finite:.3g}, fall rate "
             f"{r.mc.fall_rate:.2f})" if r.mc.finite.any() else
             f"{r.name}: all {r.mc.episodes} episodes blew up (cost inf), not drawn" for r in left]
    for r in shown:
        blown = int(r.mc.episodes - np.count_nonzero(r.mc.finite))
        if blown:
            notes.append(f"{blown} of {r.mc.episodes} {r.name} episodes blew up (cost inf) and are not drawn")
    return notes


def figure_cost_distributions(comparison: "Comparison") -> "Figure":
    """Histograms of the per-episode cost of each method (SA estimator in the loop), finite episodes.

    The cost axis is logarithmic, with log-spaced bins and a log count axis (a tail of a few
    episodes stays visible), when the drawn costs span more than `LOG_COST_SPAN` (two decades);
    linear otherwise. A note under the title says what is left out (`left_out_episodes`):
    methods that would squash the others, and episodes that blew up (+inf).
    """
    shown, _left = _on_scale(comparison)
    fig = _figure(1, 1, "Cost over Monte Carlo episodes (SA estimator in the loop)")
    fig.set_figwidth(8.0)
    ax = fig.subplots()
    notes = left_out_episodes(comparison)
    if notes:
        ax.set_title("\n".join(notes), fontsize=8)
    costs = [r.mc.cost[r.mc.finite] for r in shown]
    if costs:
        lo, hi = min(float(c.min()) for c in costs), max(float(c.max()) for c in costs)
        log = lo > 0 and hi > LOG_COST_SPAN * lo
        # Any: Axes.hist's stub takes no ndarray
        bins: Any = np.geomspace(lo, hi, 60) if log else (np.linspace(lo, hi, 60) if hi > lo else 10)
        for row, c in zip(shown, costs):
            ax.hist(c, bins=bins, histtype="step", lw=1.5, log=log,
                    label=f"{row.name}: mean {row.mc.mean_finite:.2f} [{row.mc.ci95_finite[0]:.2f}, "
                          f"{row.mc.ci95_finite[1]:.2f}]" + ("" if row.mc.finite.all() else " (finite episodes)"))
        if log:
            ax.set_xscale("log")
        ax.legend(fontsize=8)
    ax.set_xlabel("episode cost J (eq. 25 integrand on the true state)" +
                  (", log scale" if costs and ax.get_xscale() == "log" else ""))
    ax.set_ylabel("episodes" + (" (log scale)" if costs and ax.get_xscale() == "log" else ""))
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


#: The files `save_comparison_figures` writes (with the extension of its `format`).
COMPARISON_FIGURES = ("compare_costs.png", "compare_trajectories.png")


def save_comparison_figures(comparison: "Comparison", folder: str | os.PathLike[str], tau: float, *,
                            dpi: float = DEFAULT_DPI, format: str = DEFAULT_FORMAT) -> list[str]:
    """Write the cost distributions and the mean trajectories into `folder` (`COMPARISON_FIGURES`,
    as PNG or another of `FIGURE_FORMATS`); returns the paths."""
    folder = os.fspath(folder)
    check_format(format)
    check_dpi(dpi)
    os.makedirs(folder, exist_ok=True)
    figures = (figure_cost_distributions(comparison), figure_mean_trajectories(comparison, tau))
    return [save_figure(fig, os.path.join(folder, figure_file(name, format)), dpi=dpi, format=format)
            for name, fig in zip(COMPARISON_FIGURES, figures)]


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
                      select: dict[str, Any] | None = None, dpi: float = DEFAULT_DPI, format: str | None = None) -> str:
    """Write `figure_sweep` to `path` (atomically; the format from its extension when `format` is
    None, see `save_figure`); returns the path."""
    return save_figure(figure_sweep(ds, x, y, select=select), path, dpi=dpi, format=format)


# --- Animation ------------------------------------------------------------------------------------

#: The models `animate` draws, by name: the state index of the cart position and of each link's
#: angle from the upright (absolute angles; the cart-pole's theta, the double pendulum's theta1 and
#: theta2), and the names of the model's link lengths [m] (attributes of the plant).
ANIMATED_MODELS: dict[str, tuple[int, tuple[int, ...], tuple[str, ...]]] = {
    "cartpole": (2, (0,), ("l",)),
    "double_pendulum": (0, (1, 2), ("l1", "l2")),
}
#: `animate`'s defaults: resolution [dots per inch] and figure size [inches] (6 x 3 at 70 dpi:
#: 420 x 210 pixels), the most frames it draws unless `every` says otherwise, and the fastest
#: frame rate (GIF viewers slow delays under 20 ms down to 100 ms).
ANIMATION_DPI = 70
ANIMATION_SIZE = (6.0, 3.0)
ANIMATION_MAX_FRAMES = 101
MAX_FPS = 50.0


@dataclass(frozen=True)
class _Motion:
    """What an animation draws: the model's name, its true and estimated states (N+1, nx), the
    first control (N,), the time step [s], the bounds, the plant (None: the model's defaults) and
    a title."""

    model: str
    x: np.ndarray
    x_hat: np.ndarray | None
    u: np.ndarray
    tau: float
    bounds: dict[str, np.ndarray | None]
    plant: Any
    title: str


def _motion(result: Any, problem: "Problem | None") -> _Motion:
    """The trajectory of a Result, Simulation, IlqrResult or one-episode MonteCarloResult."""
    from .monte_carlo import MonteCarloResult
    from .problem import Problem
    from .result import Result
    from .simulation import Simulation
    from .solvers import IlqrResult

    if problem is not None and not isinstance(problem, Problem):
        raise ValueError(f"problem must be a sasc.Problem or None, got {type(problem).__name__}")
    plant = None if problem is None else problem.plant()
    bounds: dict[str, np.ndarray | None] = {} if problem is None else problem.bounds
    if isinstance(result, Result):
        if plant is not None and plant.name != result.model:
            raise ValueError(f"problem: its model is {plant.name!r} but the result's is {result.model!r}")
        bounds = {name: getattr(result, name) for name in ("u_min", "u_max", "x_min", "x_max")}
        return _Motion(result.model, result.x_true, result.x_hat, result.u, result.tau, bounds, plant,
                       f"SASC ({result.variant}, seed {result.seed}): the real system and its estimate (dashed)")
    if isinstance(result, (Simulation, IlqrResult, MonteCarloResult)):
        what = type(result).__name__
        if problem is None or plant is None:
            raise ValueError(f"problem: a {what} does not record its model or time step; pass the problem it "
                             "comes from (problem=...)")
        if isinstance(result, MonteCarloResult):
            if result.episodes != 1 or not bool(result.finite[0]):
                raise ValueError(f"result: a MonteCarloResult of one finite episode is a trajectory (x_mean); this "
                                 f"one has {result.episodes} episodes, {int(np.count_nonzero(result.finite))} finite")
            x, u, title = result.x_mean, result.u_mean, "One closed-loop episode (the real system)"
        elif isinstance(result, Simulation):
            x, u, title = result.x, result.u, "Simulation (the real system)"
        else:
            x, u, title = result.x, result.u, f"iLQR ({result.status}): the noise-free trajectory"
        return _Motion(plant.name, x, None, u, problem.sampling_time, bounds, plant, title)
    raise ValueError("result must be a sasc.Result, Simulation, IlqrResult or a MonteCarloResult of one episode, "
                     f"got {type(result).__name__}")


def _link_lengths(model: str, plant: Any) -> tuple[float, ...]:
    """The link lengths [m]: the plant's, or the built-in model's defaults (no plant given)."""
    from . import _core

    if model not in ANIMATED_MODELS:
        raise ValueError(f"model {model!r}: animate draws only {' and '.join(map(repr, ANIMATED_MODELS))}")
    names = ANIMATED_MODELS[model][2]
    default = _core.CartPole() if model == "cartpole" else _core.DoublePendulumCart()
    return tuple(float(getattr(plant, n, getattr(default, n))) for n in names)


def pendulum_points(model: str, x: np.ndarray, lengths: tuple[float, ...]) -> np.ndarray:
    """The drawn points of a cart with its links: the pivot (the cart's centre, at height 0), then
    each link's end, shape (..., 1 + links, 2) for states x (..., nx): link j ends at
    (its start's x + l_j sin(theta_j), its start's height + l_j cos(theta_j)) [m], theta_j from the
    upright (positive towards +x)."""
    cart, angles, _ = ANIMATED_MODELS[model]
    x = np.asarray(x, dtype=float)
    points = np.zeros((*x.shape[:-1], 1 + len(angles), 2))
    points[..., 0, 0] = x[..., cart]
    for j, (i, length) in enumerate(zip(angles, lengths)):
        points[..., j + 1, 0] = points[..., j, 0] + length * np.sin(x[..., i])
        points[..., j + 1, 1] = points[..., j, 1] + length * np.cos(x[..., i])
    return points


@dataclass(frozen=True)
class AnimationFrames:
    """The animation of `figure_animation`, frame by frame.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    update : callable
        update(i) draws frame i (0 <= i < len(steps)) and returns the artists it changed.
    steps : (frames,) int array
        The time step k of each frame: 0, every, 2 every, ..., and N last.
    tau : float
        The time step [s]: frame i shows time steps[i] * tau.
    lengths : tuple of float
        The link lengths drawn [m].
    force_scale : float
        The force arrow's length per unit of u(k) [m per N]: it spans half the links' total length
        at the largest ``|u(k)|``.
    artists : dict
        By name: "cart", "links" (the true state), "cart_estimate", "links_estimate" (the ghost;
        absent without an estimate), "force" (the arrow), "force_text", "time_text", "track_limit"
        (absent without a finite bound on the cart position).
    """

    figure: "Figure"
    update: Callable[[int], list["Artist"]]
    steps: np.ndarray
    tau: float
    lengths: tuple[float, ...]
    force_scale: float
    artists: dict[str, Any]


def _check_every(every: Any, N: int) -> int:
    if every is None:
        return max(1, math.ceil(N / (ANIMATION_MAX_FRAMES - 1)))
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every must be an integer >= 1 (draw every every-th time step), got {every!r:.80}")
    return int(every)


def figure_animation(result: Any, *, problem: "Problem | None" = None, every: int | None = None) -> AnimationFrames:
    """The frames of `animate`: a figure and the function that draws frame i; see `animate` for
    what is drawn and what `result`, `problem` and `every` may be."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyArrow, Rectangle

    motion = _motion(result, problem)
    lengths = _link_lengths(motion.model, motion.plant)
    u = np.asarray(motion.u, dtype=float)
    u = u.reshape(len(u), -1)[:, 0]  # the force on the cart: the models drawn have one input
    N = len(u)
    step = _check_every(every, N)
    steps = np.arange(0, N + 1, step)
    if steps[-1] != N:
        steps = np.append(steps, N)
    true_points = pendulum_points(motion.model, motion.x, lengths)
    hat_points = None if motion.x_hat is None else pendulum_points(motion.model, motion.x_hat, lengths)
    total = sum(lengths)
    width, height = 0.6 * total, 0.3 * total
    arrow_y = -0.5 * height - 0.15 * total
    peak = float(np.max(np.abs(u), initial=0.0))
    force_scale = 0.5 * total / peak if peak > 0 else 0.0
    cart_index = ANIMATED_MODELS[motion.model][0]
    limits = [float(b[cart_index]) for b in (motion.bounds.get("x_min"), motion.bounds.get("x_max"))
              if b is not None and np.isfinite(b[cart_index])]

    drawn = [true_points] + ([hat_points] if hat_points is not None else [])
    xs = np.concatenate([p[..., 0].ravel() for p in drawn] + [np.asarray(limits)])
    ys = np.concatenate([p[..., 1].ravel() for p in drawn])
    margin = 0.5 * width + 0.1 * total
    x_lo, x_hi = float(xs.min()) - margin, float(xs.max()) + margin
    y_lo = min(float(ys.min()), arrow_y) - 0.15 * total
    y_hi = max(float(ys.max()), 0.5 * height) + 0.45 * total  # room for the two lines of text above the links

    # A fixed layout (no layout engine: one draw per frame, and the axes never move), with limits
    # that fill the axes box at equal scales on both axes.
    fig = Figure(figsize=ANIMATION_SIZE)
    box = (0.03, 0.15, 0.97, 0.80)  # left, bottom, right, top of the axes, in figure fractions
    ax = fig.add_axes((box[0], box[1], box[2] - box[0], box[3] - box[1]))
    box_ratio = (ANIMATION_SIZE[0] * (box[2] - box[0])) / (ANIMATION_SIZE[1] * (box[3] - box[1]))
    if (x_hi - x_lo) / (y_hi - y_lo) < box_ratio:  # widen the cart's range
        grow = 0.5 * ((y_hi - y_lo) * box_ratio - (x_hi - x_lo))
        x_lo, x_hi = x_lo - grow, x_hi + grow
    else:  # add height, above the links (room for the texts)
        y_hi = y_lo + (x_hi - x_lo) / box_ratio
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_yticks([])  # heights are the links' lengths; the cart position is the axis that matters
    ax.set_xlabel("cart position [m]", fontsize=8, labelpad=1)
    ax.tick_params(labelsize=7, pad=1)
    fig.text(0.5, 0.98, motion.title, ha="center", va="top", fontsize=8)
    ax.axhline(-0.5 * height, color="0.45", lw=1.0, zorder=0)  # the track
    artists: dict[str, Any] = {}
    handles = [Line2D([], [], color="k", lw=2.0, label="true state")]
    for i, b in enumerate(limits):
        line = ax.axvline(b, color="tab:red", ls="--", lw=1.2,
                          label="track limit (bound on the cart position)" if i == 0 else None)
        artists.setdefault("track_limit", line)
    if limits:
        handles.append(artists["track_limit"])
    cart = Rectangle((0.0, -0.5 * height), width, height, facecolor="tab:blue", edgecolor="k", lw=1.0, zorder=2)
    ax.add_patch(cart)
    (links,) = ax.plot([], [], "-o", color="k", lw=2.5, ms=4, zorder=3, gid="links")
    artists.update(cart=cart, links=links)
    if hat_points is not None:
        ghost_cart = Rectangle((0.0, -0.5 * height), width, height, facecolor="none", edgecolor="tab:orange",
                               ls="--", lw=1.2, alpha=0.8, zorder=4)
        ax.add_patch(ghost_cart)
        (ghost_links,) = ax.plot([], [], "--o", color="tab:orange", lw=1.5, ms=3, alpha=0.7, zorder=4,
                                 gid="links_estimate")
        artists.update(cart_estimate=ghost_cart, links_estimate=ghost_links)
        handles.append(Line2D([], [], color="tab:orange", ls="--", lw=1.5, alpha=0.7, label="estimate x_hat"))
    head = 0.12 * total
    arrow = FancyArrow(0.0, arrow_y, 0.0, 0.0, width=0.03 * total, head_width=0.1 * total, head_length=head,
                       length_includes_head=True, color="tab:red", zorder=5)
    ax.add_patch(arrow)
    handles.append(Line2D([], [], color="tab:red", lw=3.0, label="force u(k)"))
    name, unit = control_labels(motion.model, 1)[0]
    bound = _force_bound_text(motion.bounds.get("u_min"), motion.bounds.get("u_max"), unit)
    force_text = ax.text(0.01, 0.86, "", transform=ax.transAxes, fontsize=8, color="tab:red", va="top")
    time_text = ax.text(0.01, 0.97, "", transform=ax.transAxes, fontsize=8, va="top")
    artists.update(force=arrow, force_text=force_text, time_text=time_text)
    ax.legend(handles=handles, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=len(handles), fontsize=7,
              frameon=False, borderaxespad=0.2, handlelength=2.5)
    for key in _MOVING:
        if key in artists:
            artists[key].set_gid(key)  # what `_freeze_background` keeps drawing

    def update(i: int) -> list["Artist"]:
        k = int(steps[i])
        points = true_points[k]
        cart.set_x(points[0, 0] - 0.5 * width)
        links.set_data(points[:, 0], points[:, 1])
        changed: list[Artist] = [cart, links, arrow, force_text, time_text]
        if hat_points is not None:
            ghost = hat_points[k]
            artists["cart_estimate"].set_x(ghost[0, 0] - 0.5 * width)
            artists["links_estimate"].set_data(ghost[:, 0], ghost[:, 1])
            changed += [artists["cart_estimate"], artists["links_estimate"]]
        force = float(u[k]) if k < N else 0.0
        dx = force_scale * force
        arrow.set_data(x=points[0, 0], y=arrow_y, dx=dx, dy=0.0, head_length=min(head, abs(dx)))
        arrow.set_visible(k < N)
        value = f"{name} u({k}) = {force:+.2f} {unit}".rstrip() if k < N else f"{name}: none at k = N (the end)"
        force_text.set_text(value + bound)
        time_text.set_text(f"t = {k * motion.tau:.2f} s (k = {k} of N = {N})")
        return changed

    update(0)
    return AnimationFrames(figure=fig, update=update, steps=steps, tau=motion.tau, lengths=lengths,
                           force_scale=force_scale, artists=artists)


def _force_bound_text(lo: np.ndarray | None, hi: np.ndarray | None, unit: str) -> str:
    """", force limit [-6, 6] N" for finite control bounds on the first input, "" without."""
    low = -math.inf if lo is None else float(np.ravel(lo)[0])
    high = math.inf if hi is None else float(np.ravel(hi)[0])
    if not (math.isfinite(low) or math.isfinite(high)):
        return ""
    return f", force limit [{low:g}, {high:g}] {unit}".rstrip()


#: The artists of `figure_animation` that frames change (`AnimationFrames.artists`' names).
_MOVING = ("cart", "links", "cart_estimate", "links_estimate", "force", "force_text", "time_text")


def _freeze_background(frames: AnimationFrames, dpi: float) -> None:
    """Render what no frame changes (axes, ticks, legend, title, track, limits) once, at `dpi`, as
    an image behind the moving artists, and stop drawing it: each frame then draws only the carts,
    the links, the arrow and two texts (about 4x faster; the frames look the same)."""
    import io

    fig = frames.figure
    moving = {id(a) for key, a in frames.artists.items() if key in _MOVING}
    (ax,) = fig.axes
    width, height = (int(n * dpi) for n in fig.get_size_inches())  # the frame size PillowWriter takes
    shown = [(a, a.get_visible()) for a in frames.artists.values() if id(a) in moving]
    for a, _ in shown:
        a.set_visible(False)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="rgba", dpi=dpi)
    for a, visible in shown:
        a.set_visible(visible)
    if len(buffer.getbuffer()) != 4 * width * height:  # not the frame's size: draw everything each frame
        return
    background = np.frombuffer(buffer.getbuffer(), dtype=np.uint8).reshape(height, width, 4).copy()
    for child in [*ax.get_children(), *fig.texts]:
        if id(child) not in moving and child is not ax.patch:
            child.set_visible(False)
    ax.patch.set_visible(False)
    fig.figimage(background, xo=0, yo=0, origin="upper", zorder=-1)


def animate(result: Any, path: str | os.PathLike[str] = "cartpole.gif", *, problem: "Problem | None" = None,
            fps: float | None = None, every: int | None = None, dpi: float = ANIMATION_DPI) -> str:
    """Write an animated GIF of the cart-pole (or the double pendulum on a cart) along a trajectory.

    Each frame shows, at one time step k: the cart (a rectangle) and its rod(s) in the true state,
    solid; the estimated state x_hat(k) as a dashed, translucent ghost (a Result only); an arrow
    from the cart's centre, under it, whose length is proportional to the force u(k) (half the
    total rod length at the largest ``|u|``; none at k = N), labelled with its value and the force
    limit when the problem has control bounds; the time k * tau; and the track limits (dashed
    red) when the problem bounds the cart position.

    Parameters
    ----------
    result : Result, Simulation, IlqrResult or MonteCarloResult
        A `Result` (x_true, x_hat, u; its model, tau and bounds), a `Simulation` (x, u), an
        `IlqrResult` (x, u) or the `MonteCarloResult` of one episode (x_mean, u_mean: that episode's
        true state and control). The last three need `problem`.
    path : str or path-like
        The GIF to write (atomically); must end in ".gif".
    problem : Problem, optional
        The problem `result` comes from: its model (the link lengths), time step and bounds.
        Without it a Result is drawn with the built-in model's default link lengths (Table 1's
        l = 0.35 m for the cart-pole).
    fps : float, optional
        Frames per second, in (0, MAX_FPS]; default: real time, 1 / (tau * every), within
        [1, MAX_FPS] (20 for the paper's tau = 0.05 s). A GIF's frame delay is a whole number of
        centiseconds: the delay written is 100 / fps rounded, at least 2 (20 fps: 50 ms; the double
        pendulum's 1 / 0.03 s: 30 ms).
    every : int, optional
        Draw every `every`-th time step (and always the last, N); default: the smallest that keeps
        the frames at most ANIMATION_MAX_FRAMES (1 for N = 100: 101 frames).
    dpi : float
        Resolution [dots per inch] of the ANIMATION_SIZE (6 x 3 inch) figure, in (0, MAX_DPI]:
        70 gives 420 x 210 pixels.

    Returns
    -------
    str
        `path`.

    Raises
    ------
    ValueError
        Naming the parameter: fps, every or dpi out of range, a path not ending in ".gif", a
        `result` of another type (or a MonteCarloResult of several episodes), a Simulation,
        IlqrResult or MonteCarloResult without `problem`, or a model other than the cart-pole and
        the double pendulum on a cart (naming the model).
    """
    path = os.fspath(path)
    if not path.lower().endswith(".gif"):
        raise ValueError(f"path must end in .gif (an animated GIF), got {path!r}")
    if fps is not None:
        if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) \
                or not 0 < float(fps) <= MAX_FPS:
            raise ValueError(f"fps must be a number in (0, {MAX_FPS:g}] frames per second (GIF viewers slow faster "
                             f"frames down), got {fps!r:.80}")
    resolution = check_dpi(dpi)
    frames = figure_animation(result, problem=problem, every=every)
    step = int(frames.steps[1] - frames.steps[0]) if len(frames.steps) > 1 else 1
    rate = float(fps) if fps is not None else min(max(1.0 / (frames.tau * step), 1.0), MAX_FPS)
    delay = 10 * max(2, round(100.0 / rate))  # [ms]: a GIF's frame delay is whole centiseconds
    from matplotlib.animation import FuncAnimation, PillowWriter

    _freeze_background(frames, resolution)
    movie = FuncAnimation(frames.figure, frames.update, frames=len(frames.steps), blit=False, repeat=False,
                          cache_frame_data=False)
    # PillowWriter writes int(1000 / fps) ms per frame: 1000 / (delay + 0.5) gives `delay` exactly
    # (1000 / (1 / 0.03) rounds to 29 ms, which the GIF would truncate to 20).
    rate_written: Any = 1000.0 / (delay + 0.5)  # a float: PillowWriter's annotation says int; it takes any number
    writer = PillowWriter(fps=rate_written)
    atomic_write(path, lambda tmp: movie.save(tmp, writer=writer, dpi=resolution))
    return path
