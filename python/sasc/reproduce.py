"""A reproduction study of the paper's Table 3 and Figures 2-5: which of the choices the article
leaves open (G, S(N), the cost convention, the "real" data, the integrator, the variant, ...) give
its numbers?

Each hypothesis is one line of `HYPOTHESES`: a name, a description, overrides of the problem and of
`solve`, and which trajectory J is read on. `study` solves every hypothesis for seeds 0..n-1
(rng = seed) and `write` puts the report (report.md) and its data (results.csv, results.json,
runs.csv) in a folder. Nothing here is tuned toward the paper: a hypothesis is a choice the article
permits, and the paper's numbers are only compared with, never used.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ._io import atomic_write_text
from .problem import Problem
from .result import PAPER_TABLE3, Result
from .solvers import solve

#: Where J is read: eq. (33) on the state sweep x_bar (what `Result.cost` is), on the estimate
#: x_hat, on the simulated "real" state x_true, or the mean of J over the second half of the
#: iterations (`Result.cost_mean`, the SA estimate of the expected cost (25) under fresh noise).
COST_READINGS = ("x_bar", "x_hat", "x_true", "cost_mean")


def _input_direction(problem: Problem) -> np.ndarray:
    """G = b b' / b'b with b = B(0), the force's input direction at the upright equilibrium: the
    noise acts like a disturbing force, with variance Q_w along that unit direction."""
    _, B = problem.plant().jacobians(np.zeros(4), 0.0)
    b = np.asarray(B, dtype=float).ravel()
    return np.outer(b, b) / float(b @ b)


Override = Any  # a value, or a callable of the paper's Problem returning the value


@dataclass(frozen=True)
class Hypothesis:
    """One reading of what the article leaves open.

    Attributes
    ----------
    name : str
        Short identifier (a row of the report and of results.csv).
    description : str
        What it means, in words.
    problem : dict or callable
        `Problem.replace` overrides (problem fields or settings); a value may be a callable of the
        paper's Problem (for G built from the model). A callable instead of the dict maps the
        paper's Problem to the hypothesis's (for a preset that is a function).
    solve : dict
        Keyword arguments of `solve`: noise, random_x0.
    cost_on : str
        Where J is read, one of `COST_READINGS`.
    """

    name: str
    description: str
    problem: dict[str, Override] | Callable[[Problem], Problem] = field(default_factory=dict)
    solve: dict[str, Any] = field(default_factory=dict)
    cost_on: str = "x_bar"

    def build(self, base: Problem) -> Problem:
        if callable(self.problem):
            return self.problem(base)
        changes = {k: (v(base) if callable(v) else v) for k, v in self.problem.items()}
        return base.replace(**changes) if changes else base


_Q = np.diag([10.0, 1.0, 100.0, 1.0])  # Table 2's Q, for S = Q

#: The hypotheses, one line each. The first is the default: the article as written plus our
#: documented choices (docs/method.md).
HYPOTHESES: tuple[Hypothesis, ...] = (
    Hypothesis("default", "our defaults: G = I, S = P (DARE), L = 0.5 x'Qx + u'Ru, J on x_bar, common noise, "
               "x(0) = x0_bar, Euler, stabilized"),
    Hypothesis("G_velocities", "G = diag(0, 1, 0, 1): noise on the velocities only",
               {"G": np.diag([0.0, 1.0, 0.0, 1.0])}),
    Hypothesis("G_input", "G = b b'/b'b, b = B(0): noise along the force's input direction",
               {"G": _input_direction}),
    Hypothesis("S_Q", "S(N) = Q", {"S": _Q}),
    Hypothesis("S_0", "S(N) = 0: no terminal cost", {"S": np.zeros((4, 4))}),
    Hypothesis("R_half", "L = 0.5 x'Qx + 0.5 u'Ru (R -> R/2; S = P of that cost)", {"R": 0.05}),
    Hypothesis("J_on_x_hat", "J of eq. (33) read on the estimate x_hat", cost_on="x_hat"),
    Hypothesis("J_on_x_true", "J of eq. (33) read on the simulated real state x_true", cost_on="x_true"),
    Hypothesis("noise_none", "y_p from the noise-free model (noise 'none')", solve={"noise": "none"}),
    Hypothesis("noise_fresh", "fresh noise every iteration, Spall gains; J at the last iterate",
               {"gain": "spall"}, {"noise": "fresh"}),
    Hypothesis("noise_fresh_mean", "fresh noise, Spall gains; J = mean over the last half of the iterations",
               {"gain": "spall"}, {"noise": "fresh"}, cost_on="cost_mean"),
    Hypothesis("random_x0", "real x(0) drawn from N(x0_bar, M0) (eq. 24)", solve={"random_x0": True}),
    Hypothesis("rk4", "RK4 instead of the Euler step of eqs. (15)-(18)", {"integrator": "rk4"}),
    Hypothesis("open_loop", "the open-loop force sequence of eq. (46) (Newton step, a2 = 0.5)",
               {"variant": "open_loop"}),
    Hypothesis("estimator_gradient", "the plain SA step (31) in the estimator, a1 = 1e-5 (stable below 2e-5)",
               {"estimator_step": "gradient", "a1": 1e-5}),
    Hypothesis("R_half_S_Q", "R -> R/2 and S(N) = Q", {"R": 0.05, "S": _Q}),
    Hypothesis("R_half_J_on_x_true", "R -> R/2, J read on x_true", {"R": 0.05}, cost_on="x_true"),
    Hypothesis("R_half_noise_none", "R -> R/2, noise-free y_p", {"R": 0.05}, {"noise": "none"}),
    Hypothesis("x_hat0_measured", "x_hat(0) from an SA step on y(0) instead of eq. (40)'s x_hat(0) = x0_bar",
               {"initial_estimate": "measured"}),
    Hypothesis("estimator_ekf", "the extended Kalman filter as the estimator inside SASC", {"estimator": "ekf"}),
    Hypothesis("rk4_ekf", "RK4 with the extended Kalman filter inside SASC", {"integrator": "rk4", "estimator": "ekf"}),
    Hypothesis("literal", "section 3.4 as written: Problem.literal() (plain steps (31), (46) on u, S = Q)",
               lambda base: Problem.literal()),
)

#: What the paper's text says about Figures 2-5 (section 4). Magnitudes are compared within
#: `AGREE_RTOL`; steps ("in the first 6 seconds", the figures' axes count time steps) as bounds.
PAPER_FIGURES: tuple[tuple[str, str, float], ...] = (
    ("theta_max", "peak tilt x1 [rad] (Figs. 2a, 3: 'amplitude of 0.5')", 0.5),
    ("theta_min", "tilt trough after the peak [rad] ('negative ... 0.3')", -0.3),
    ("theta_dot_max", "peak angular velocity x2 [rad/s] ('4 units per second')", 4.0),
    ("theta_dot_min", "angular velocity trough [rad/s] ('2.5')", -2.5),
    ("cart_min", "cart travel x3 [m] ('to the left at the position of 1.14')", -1.14),
    ("cart_vel_min", "cart velocity minimum x4 [m/s] ('1.2 ... to the left')", -1.2),
    ("cart_vel_max", "cart velocity maximum x4 [m/s] ('2.2 ... to the right')", 2.2),
    ("u_first", "initial force u(0) [N] ('taken from the negative value of 15.9')", -15.9),
    ("u_max", "force maximum [N] ('increased to ... 10.6')", 10.6),
    ("u_dip", "force minimum after the maximum [N] ('reduced to ... 4.5')", -4.5),
    ("dH_du_min", "stationary condition minimum (Fig. 5: 'the negative value of 1.45')", -1.45),
)
#: Time steps the text bounds: (feature, description, the paper's bound k <= bound).
PAPER_STEPS: tuple[tuple[str, str, int], ...] = (
    ("k_cart_min", "step of the cart's leftmost point ('in the first 6 seconds')", 6),
    ("k_u_max", "step of the force maximum ('in the first 5 seconds')", 5),
    ("k_u_dip", "step of the force dip ('before 20 seconds')", 20),
    ("k_dH_du_min", "step of the stationary condition minimum ('in the first 6 seconds')", 6),
    ("k_settle_cart", "cart settled: |x3| <= 5% of its peak from this step on ('after 20 seconds')", 20),
    ("k_settle_theta", "tilt settled: |x1| <= 5% of its peak from this step on ('after 40 seconds')", 40),
)
AGREE_RTOL = 0.10
SETTLE_FRACTION = 0.05


def cost_on(problem: Problem, result: Result, where: str) -> float:
    """J of eqs. (33), (41), (42) on one of the result's trajectories (`COST_READINGS`).

    On "x_bar" this is `result.cost` recomputed; the study takes `result.cost` itself there.
    """
    if where == "cost_mean":
        return float(result.cost_mean)
    x = {"x_bar": result.x_bar, "x_hat": result.x_hat, "x_true": result.x_true}[where]
    S = problem.terminal_weight()
    assert problem.Q is not None  # for mypy: Problem.__post_init__ sets it
    stage = 0.5 * np.einsum("ki,ij,kj->", x[:-1], problem.Q, x[:-1]) + problem.R * float(np.sum(result.u**2))
    return float(stage + 0.5 * x[-1] @ S @ x[-1])


def _settle_step(a: np.ndarray) -> int:
    """The first step from which |a| stays within SETTLE_FRACTION of its peak."""
    outside = np.nonzero(np.abs(a) > SETTLE_FRACTION * np.max(np.abs(a)))[0]
    return int(outside[-1] + 1) if outside.size else 0


def figure_values(result: Result) -> dict[str, float]:
    """The values the paper's text reads off Figures 2-5, measured on one result (x_hat, u, dH/du)."""
    th, thd, xc, xcd = (result.x_hat[:, i] for i in range(4))
    u, g = result.u, result.dH_du
    k_th = int(np.argmax(th))
    k_u = int(np.argmax(u))
    k_dip = k_u + int(np.argmin(u[k_u:]))
    return {
        "theta_max": float(th[k_th]), "theta_min": float(np.min(th[k_th:])),
        "theta_dot_max": float(np.max(thd)), "theta_dot_min": float(np.min(thd)),
        "cart_min": float(np.min(xc)), "cart_vel_min": float(np.min(xcd)), "cart_vel_max": float(np.max(xcd)),
        "u_first": float(u[0]), "u_max": float(u[k_u]), "u_dip": float(u[k_dip]),
        "dH_du_min": float(np.min(g)),
        "k_cart_min": int(np.argmin(xc)), "k_u_max": k_u, "k_u_dip": k_dip, "k_dH_du_min": int(np.argmin(g)),
        "k_settle_cart": _settle_step(xc), "k_settle_theta": _settle_step(th),
    }


def figure_agreement(values: dict[str, float]) -> tuple[int, int, list[str]]:
    """(agreeing, total, names that disagree) under AGREE_RTOL and the step bounds."""
    off = [n for n, _, ref in PAPER_FIGURES if abs(values[n] - ref) > AGREE_RTOL * abs(ref)]
    off += [n for n, _, bound in PAPER_STEPS if values[n] > bound]
    total = len(PAPER_FIGURES) + len(PAPER_STEPS)
    return total - len(off), total, off


@dataclass(frozen=True)
class Run:
    """One seed of one hypothesis."""

    seed: int
    status: str
    cost: float
    mse: float
    mse_true: float
    iterations: int


@dataclass(frozen=True)
class Row:
    """The statistics of one hypothesis over its seeds (cost, MSE, iterations over the runs that did
    not diverge; a diverged run's numbers belong to its last finite iterate, not to a solution)."""

    hypothesis: Hypothesis
    overrides: dict[str, Any]
    runs: tuple[Run, ...]
    figure_seed: int | None
    figures: dict[str, float] | None

    @property
    def used(self) -> list[Run]:
        return [r for r in self.runs if r.status != "diverged"]

    def stats(self) -> dict[str, Any]:
        used = self.used
        n = len(self.runs)
        out: dict[str, Any] = {"name": self.hypothesis.name, "seeds": n, "runs_in_stats": len(used)}
        if used:
            c = np.array([r.cost for r in used])
            m = np.array([r.mse for r in used])
            out.update(cost_mean=float(np.mean(c)), cost_std=float(np.std(c, ddof=1)) if len(c) > 1 else 0.0,
                       cost_min=float(np.min(c)), cost_max=float(np.max(c)),
                       mse_mean=float(np.mean(m)), mse_min=float(np.min(m)), mse_max=float(np.max(m)),
                       mse_true_mean=float(np.mean([r.mse_true for r in used])),
                       iterations_mean=float(np.mean([r.iterations for r in used])),
                       iterations_min=min(r.iterations for r in used), iterations_max=max(r.iterations for r in used))
        else:
            out.update({k: None for k in ("cost_mean", "cost_std", "cost_min", "cost_max", "mse_mean", "mse_min",
                                          "mse_max", "mse_true_mean", "iterations_mean", "iterations_min",
                                          "iterations_max")})
        out["share_converged"] = sum(r.status == "converged" for r in self.runs) / n
        out["share_diverged"] = sum(r.status == "diverged" for r in self.runs) / n
        out["paper_cost_in_range"] = bool(used) and out["cost_min"] <= PAPER_TABLE3["cost"] <= out["cost_max"]
        out["paper_cost_quantile"] = (sum(r.cost <= PAPER_TABLE3["cost"] for r in used) / len(used)) if used else None
        out["paper_mse_in_range"] = bool(used) and out["mse_min"] <= PAPER_TABLE3["mse"] <= out["mse_max"]
        if self.figures is not None:
            agree, total, off = figure_agreement(self.figures)
            out.update(figure_seed=self.figure_seed, figures_agree=agree, figures_total=total,
                       figures_off=" ".join(off))
        else:
            out.update(figure_seed=None, figures_agree=None, figures_total=None, figures_off="")
        out["description"] = self.hypothesis.description
        return out


def study(seeds: int = 100, hypotheses: tuple[Hypothesis, ...] = HYPOTHESES,
          base: Problem | None = None, progress: Callable[[str], None] | None = None) -> list[Row]:
    """Solve every hypothesis for seeds 0..seeds-1 (rng = seed). Hypotheses that differ only in
    where J is read share their solves. Figure values come from the lowest seed that did not
    diverge (seed 0 unless it diverged)."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    base = Problem.paper() if base is None else base
    cache: dict[str, tuple[Problem, list[Result]]] = {}
    rows = []
    for h in hypotheses:
        if h.cost_on not in COST_READINGS:
            raise ValueError(f"hypothesis {h.name}: cost_on must be one of {COST_READINGS}, got {h.cost_on!r}")
        problem = h.build(base)
        # what the hypothesis changed, as values (a preset function: every field that differs)
        changed = h.problem if isinstance(h.problem, dict) else [
            k for k, v in problem.to_dict().items() if k != "settings" and v != base.to_dict().get(k)] + [
            k for k, v in problem.to_dict()["settings"].items() if v != base.to_dict()["settings"][k]]
        overrides = {k: getattr(problem, k) if hasattr(problem, k) else getattr(problem.settings, k)
                     for k in changed}
        key = json.dumps([problem.to_dict(), h.solve], sort_keys=True)
        if key not in cache:
            cache[key] = (problem, [solve(problem, rng=s, **h.solve) for s in range(seeds)])
        problem, results = cache[key]
        runs = []
        for s, r in enumerate(results):
            cost = r.cost if h.cost_on == "x_bar" or r.status == "diverged" else cost_on(problem, r, h.cost_on)
            runs.append(Run(seed=s, status=r.status, cost=float(cost), mse=float(r.mse), mse_true=float(r.mse_true),
                            iterations=int(r.iterations)))
        fig_seed = next((s for s, r in enumerate(results) if r.status != "diverged"), None)
        figures = figure_values(results[fig_seed]) if fig_seed is not None else None
        rows.append(Row(h, overrides, tuple(runs), fig_seed, figures))
        if progress is not None:
            progress(h.name)
    return rows


# --- output ------------------------------------------------------------------------------------

CSV_COLUMNS = ("name", "seeds", "runs_in_stats", "cost_mean", "cost_std", "cost_min", "cost_max", "mse_mean",
               "mse_min", "mse_max", "mse_true_mean", "iterations_mean", "iterations_min", "iterations_max",
               "share_converged", "share_diverged", "paper_cost_in_range", "paper_cost_quantile",
               "paper_mse_in_range", "figure_seed", "figures_agree", "figures_total", "figures_off", "description")


def _md(text: str) -> str:
    """Text for a Markdown table cell: a "|" in it (|x3|) would end the cell."""
    return text.replace("|", "\\|")


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _csv(header: tuple[str, ...], rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([_cell(r[c]) for c in header])
    return buf.getvalue()


def _json_safe(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v


def _f(v: Any, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def report(rows: list[Row], seeds: int, command: str) -> str:
    """The Markdown report: the statistics table, the figure values beside the paper's, the verdict."""
    stats = [r.stats() for r in rows]
    P = PAPER_TABLE3
    lines = [
        "# Reproduction study: Table 3 and Figures 2-5",
        "",
        f"Written by `{command}`: {len(rows)} hypotheses, seeds 0..{seeds - 1} (rng = seed). Each hypothesis "
        "changes one choice the article leaves open (or two, marked by their names) from our default; no number "
        "was tuned toward the paper's. Cost, MSE and iterations are over the runs that did not diverge "
        "(`used`); a diverged run's cost is its last finite iterate's, no solution's. MSE is y_hat against the "
        "measured y, as `Result.mse`; 'MSE vs h(x)' is against the noise-free output (`Result.mse_true`). "
        "'share <= 700.6111' is the fraction of the used runs whose cost is at most the paper's: where its single "
        "run would sit in the distribution.",
        "",
        f"Paper (Table 3): cost {P['cost']}, MSE {P['mse']:.4e}, {P['iterations']} iterations.",
        "",
        "## Table 3 under each hypothesis",
        "",
        "| hypothesis | setting | used/seeds | cost mean | std | min | max | 700.6111 in [min, max] | "
        "share <= 700.6111 | MSE mean | 2.86e-6 in [min, max] | MSE vs h(x) mean | iterations mean | converged | "
        "diverged |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in stats:
        lines.append(
            f"| {s['name']} | {s['description']} | {s['runs_in_stats']}/{s['seeds']} | {_f(s['cost_mean'], '.4f')} | "
            f"{_f(s['cost_std'], '.4f')} | {_f(s['cost_min'], '.4f')} | {_f(s['cost_max'], '.4f')} | "
            f"{'**yes**' if s['paper_cost_in_range'] else 'no'} | {_f(s['paper_cost_quantile'], '.3f')} | "
            f"{_f(s['mse_mean'], '.3e')} | "
            f"{'yes' if s['paper_mse_in_range'] else 'no'} | {_f(s['mse_true_mean'], '.3e')} | "
            f"{_f(s['iterations_mean'], '.1f')} | "
            f"{s['share_converged']:.2f} | {s['share_diverged']:.2f} |")
    lines += [
        "",
        "## Figures 2-5: the values the text states, beside ours",
        "",
        "Measured on x_hat, u and dH/du (`Result.dH_du`) of one seed per hypothesis (seed 0, or the lowest seed "
        "that did not diverge; `figure_seed` in results.csv). Steps are time steps k (the paper's axes label them "
        f"seconds). A magnitude agrees when within {AGREE_RTOL:.0%} of the paper's, a step when at or below the "
        f"paper's bound; 'settled' means |x| stays within {SETTLE_FRACTION:.0%} of its peak from that step on.",
        "",
    ]
    shown = [r for r in rows if r.figures is not None]
    head = "| value | paper | " + " | ".join(r.hypothesis.name for r in shown) + " |"
    lines += [head, "| --- | --- | " + " | ".join("---" for _ in shown) + " |"]
    for name, desc, ref in PAPER_FIGURES:
        cells = []
        for r in shown:
            assert r.figures is not None  # for mypy: shown holds the rows with figures
            v = r.figures[name]
            mark = "" if abs(v - ref) <= AGREE_RTOL * abs(ref) else " ✗"
            cells.append(f"{v:.3g}{mark}")
        lines.append(f"| {_md(desc)} | {ref:g} | " + " | ".join(cells) + " |")
    for name, desc, bound in PAPER_STEPS:
        cells = [f"{r.figures[name]}{'' if r.figures[name] <= bound else ' ✗'}" for r in shown]  # type: ignore[index]
        lines.append(f"| {_md(desc)} | <= {bound} | " + " | ".join(cells) + " |")
    lines.append("| agreeing / total | | " + " | ".join(
        f"{figure_agreement(r.figures)[0]}/{figure_agreement(r.figures)[1]}" for r in shown) + " |")  # type: ignore[arg-type]
    missing = [r.hypothesis.name for r in rows if r.figures is None]
    if missing:
        lines += ["", f"No figure values for {', '.join(missing)}: every seed diverged."]
    table3 = [s["name"] for s in stats if s["paper_cost_in_range"]]
    lines += [
        "",
        "## Verdict",
        "",
        "Consistent with Table 3's cost (700.6111 inside the [min, max] over the seeds): "
        + (", ".join(table3) if table3 else "none") + ".",
        "Among them, the share of seeds whose cost is <= 700.6111 (where the paper's single run would sit in "
        "the distribution): " + (", ".join(f"{s['name']} {s['paper_cost_quantile']:.3f}" for s in stats
                                           if s["paper_cost_in_range"]) or "-") + ".",
        "Of these, the paper's cost lies inside the central 95% of the distribution (share between 0.025 and "
        "0.975) for: " + (", ".join(s["name"] for s in stats if s["paper_cost_in_range"]
                                    and 0.025 <= s["paper_cost_quantile"] <= 0.975) or "none") + ".",
        "Not consistent: " + (", ".join(s["name"] for s in stats if not s["paper_cost_in_range"]) or "none") + ".",
        "Consistent with Table 3's MSE (2.8634e-6 inside [min, max]): "
        + (", ".join(s["name"] for s in stats if s["paper_mse_in_range"]) or "none") + ".",
        "Figures 2-5, values agreeing out of " + (str(figure_agreement(shown[0].figures)[1]) if shown else "-")  # type: ignore[arg-type]
        + ": " + ", ".join(f"{r.hypothesis.name} {figure_agreement(r.figures)[0]}" for r in shown) + ".",  # type: ignore[arg-type]
        "",
        "Data: `results.csv` and `results.json` (one row per hypothesis, the columns above and more), "
        "`runs.csv` (one row per hypothesis and seed: status, cost, MSE, iterations). `timing.txt` holds the "
        "wall time of the run that wrote this folder (kept out of the data, so that the same seeds give the "
        "same files).",
        "",
    ]
    return "\n".join(lines)


def write(rows: list[Row], out: str | os.PathLike[str], seeds: int, command: str) -> list[str]:
    """Write report.md, results.csv, results.json and runs.csv into `out`; returns the paths."""
    os.makedirs(out, exist_ok=True)
    stats = [r.stats() for r in rows]
    runs = [{"name": r.hypothesis.name, "seed": run.seed, "status": run.status, "cost": run.cost, "mse": run.mse,
             "mse_true": run.mse_true, "iterations": run.iterations} for r in rows for run in r.runs]
    data = {"command": command, "seeds": seeds, "paper": dict(PAPER_TABLE3),
            "paper_figures": {n: ref for n, _, ref in PAPER_FIGURES},
            "paper_step_bounds": {n: b for n, _, b in PAPER_STEPS},
            "hypotheses": [dict(s, problem={k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                            for k, v in r.overrides.items()},
                                solve=r.hypothesis.solve, cost_on=r.hypothesis.cost_on, figures=r.figures)
                           for s, r in zip(stats, rows)]}
    paths = {name: os.path.join(out, name) for name in ("report.md", "results.csv", "results.json", "runs.csv")}
    atomic_write_text(paths["report.md"], report(rows, seeds, command))
    atomic_write_text(paths["results.csv"], _csv(CSV_COLUMNS, stats))
    atomic_write_text(paths["results.json"], json.dumps(_json_safe(data), indent=1) + "\n")
    atomic_write_text(paths["runs.csv"], _csv(("name", "seed", "status", "cost", "mse", "mse_true", "iterations"),
                                              runs))
    return list(paths.values())
