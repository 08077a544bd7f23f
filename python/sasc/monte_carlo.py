"""Monte Carlo evaluation of a policy on the stochastic plant (eqs. 21-22) with an estimator in the
loop: the expected cost of eq. (25) over many noise draws, not one realisation."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from ._rng import seed_from
from .policy import Policy
from .problem import Problem

#: Episodes per call into the core. Fixed, so the sums (added batch by batch, in order) and hence
#: every result are the same whatever the thread count or progress display.
BATCH = 4096
ESTIMATORS = ("sa", "ekf")


@dataclass(frozen=True)
class MonteCarloResult:
    """Per-episode outcomes and their statistics.

    Attributes
    ----------
    cost : (episodes,) array
        Realised cost of each episode on the true state (eq. 25's integrand; +inf if non-finite).
    est_rmse : (episodes,) array
        RMS over time and components of xhat - x (+inf if non-finite).
    fell : (episodes,) bool array
        |theta| exceeded `fall_limit` at some step.
    finite : (episodes,) bool array
        The episode stayed finite (and below 1e10 in every state).
    mean, std : float
        Mean and standard deviation of the cost over the finite episodes.
    ci95 : (float, float)
        95% confidence interval of the expected cost: mean +- 1.96 std / sqrt(n).
    fall_rate, nonfinite_rate : float
        Fractions of all episodes.
    x_mean, x_std : (N+1, 4) arrays
        Mean and standard deviation of the true state over the finite episodes.
    u_mean, u_std : (N,) arrays
    episodes, threads : int
    fall_limit : float
    estimator : str
    elapsed_s : float
    """

    cost: np.ndarray
    est_rmse: np.ndarray
    fell: np.ndarray
    finite: np.ndarray
    mean: float
    std: float
    ci95: tuple[float, float]
    fall_rate: float
    nonfinite_rate: float
    x_mean: np.ndarray
    x_std: np.ndarray
    u_mean: np.ndarray
    u_std: np.ndarray
    episodes: int
    threads: int
    fall_limit: float
    estimator: str
    elapsed_s: float


def _progress(total: int, enabled: bool | None) -> Any:
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, unit="episode", unit_scale=True, leave=False)


def monte_carlo(problem: Problem, policy: Policy, episodes: int = 10_000, rng: int | np.random.Generator = 0, *,
                threads: int | None = None, estimator: str = "sa", random_x0: bool = False, noise: bool = True,
                fall_limit: float = math.pi / 2, model: Any = None, progress: bool | None = None) -> MonteCarloResult:
    """Run `episodes` closed-loop episodes of `policy` on `problem`'s stochastic plant.

    Parameters
    ----------
    problem : Problem
        Plant, noise, x0_bar, N and the cost (Q, R, S).
    policy : Policy
        From `Result.policy()`, `IlqrResult.policy()`, `lqr(problem).policy()` or your own.
    episodes : int
    rng : int or numpy.random.Generator
        Episode i draws from a stream seeded by (seed, i): the result does not depend on `threads`.
    threads : int, optional
        Worker threads in the core (default: all cores).
    estimator : {"sa", "ekf"}
        The SA estimator of eqs. (29)-(32) at its fixed point, or the extended Kalman filter.
    random_x0 : bool
        Draw x(0) from N(x0_bar, M0) (eq. 24); default: x(0) = x0_bar.
    noise : bool
        False runs every episode noise-free (all identical).
    fall_limit : float
        An episode "fell" if |theta| exceeds this [rad] (default pi/2: the pendulum below horizontal).
    model : sasc.CartPole or sasc.LinearModel, optional
        The plant and the estimator's model (default: `problem.model()`).
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal). Ctrl-C stops between batches and
        raises KeyboardInterrupt.
    """
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    if not isinstance(policy, Policy):
        raise TypeError(f"policy must be a sasc.Policy, got {type(policy).__name__}")
    if policy.N != problem.N:
        raise ValueError(f"policy has N = {policy.N} steps but the problem has N = {problem.N}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be 'sa' or 'ekf', got {estimator!r}")
    if threads is None:
        threads = _core.hardware_threads()
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
    seed = seed_from(rng)
    plant = problem.model() if model is None else model
    S = problem.terminal_weight()
    N = problem.N
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("cost", "est_rmse", "fell", "finite")}
    sx, sx2, su, su2 = np.zeros((N + 1, 4)), np.zeros((N + 1, 4)), np.zeros(N), np.zeros(N)
    n_finite = 0
    bar = _progress(episodes, progress)
    t0 = time.perf_counter()
    try:
        for first in range(0, episodes, BATCH):
            count = min(BATCH, episodes - first)
            out = _core.monte_carlo(
                model=plant, G=problem.G, Q_w=problem.Q_w, R_eta=problem.R_eta, M0=problem.M0, x0=problem.x0, N=N,
                Q=problem.Q, R=problem.R, S=S, u_ff=policy.u_ff, K=policy.K, x_ref=policy.x_ref, episodes=count,
                first_episode=first, seed=seed, threads=threads, noise=bool(noise), random_x0=bool(random_x0),
                fall_limit=float(fall_limit), estimator=estimator)
            for k in parts:
                parts[k].append(out[k])
            sx += out["sum_x"]
            sx2 += out["sum_x2"]
            su += out["sum_u"]
            su2 += out["sum_u2"]
            n_finite += out["finite_count"]
            if bar is not None:
                bar.update(count)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    arrays = {k: np.concatenate(v) for k, v in parts.items()}
    ok = arrays["finite"]
    costs = arrays["cost"][ok]
    n = int(ok.sum())
    mean = float(costs.mean()) if n else math.inf
    std = float(costs.std(ddof=1)) if n > 1 else 0.0
    half = 1.96 * std / math.sqrt(n) if n else 0.0  # no finite episode: mean and interval are +inf
    denom = max(n_finite, 1)
    x_mean, u_mean = sx / denom, su / denom
    x_var = np.maximum(sx2 / denom - x_mean**2, 0.0)
    u_var = np.maximum(su2 / denom - u_mean**2, 0.0)
    return MonteCarloResult(
        cost=arrays["cost"], est_rmse=arrays["est_rmse"], fell=arrays["fell"], finite=ok, mean=mean, std=std,
        ci95=(mean - half, mean + half), fall_rate=float(arrays["fell"].mean()), nonfinite_rate=float(1 - ok.mean()),
        x_mean=x_mean, x_std=np.sqrt(x_var), u_mean=u_mean, u_std=np.sqrt(u_var), episodes=episodes, threads=threads,
        fall_limit=float(fall_limit), estimator=estimator, elapsed_s=elapsed)
