"""Monte Carlo evaluation of a policy on the stochastic plant (eqs. 21-22) with an estimator in the
loop: the expected cost of eq. (25) over many noise draws, not one realisation."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from . import _core, _display
from ._rng import seed_from
from .policy import Policy
from .problem import Problem, _as_int, _as_real, _check_bool
from .solvers import _noise_mode

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ._figures import MonteCarloFigure
    from .mpc import MpcPolicy

#: The estimators in the loop, as the core names them (those of `Settings.estimator`).
ESTIMATORS = tuple(_core.STATE_ESTIMATORS)
#: Caps on one call, from the core: episodes (each keeps 36 bytes of results: 3.6 GB at the cap) and
#: worker threads. `monte_carlo` also refuses a run that would not fit in the memory available.
MAX_EPISODES = int(_core.MAX_EPISODES)
MAX_THREADS = int(_core.MAX_THREADS)
#: The core's defaults of the runner's settings, which `monte_carlo` takes for its own.
_DEFAULTS = _core.MonteCarloSettings()


def _core_settings(episodes: Any, *, threads: Any, estimator: Any, random_x0: Any, noise: Any,
                   fall_limit: Any) -> _core.MonteCarloSettings:
    """The core's struct for `monte_carlo`'s arguments (seed 0), checked: the types here, the values
    by the core's check (which `_core.monte_carlo` runs again). threads=None: every core, up to
    MAX_THREADS."""
    s = _core.MonteCarloSettings()
    s.episodes = _as_int("episodes", episodes)
    s.threads = min(_core.hardware_threads(), MAX_THREADS) if threads is None else _as_int("threads", threads)
    if not isinstance(estimator, str):
        raise TypeError(f"estimator must be one of {', '.join(map(repr, ESTIMATORS))}, got {type(estimator).__name__}")
    s.estimator = estimator
    s.random_x0 = _check_bool("random_x0", random_x0)
    s.noise = _noise_mode(noise) != "none"
    s.fall_limit = _as_real("fall_limit", fall_limit)
    _core.validate(s)
    return s


@_display.summarised(_display.monte_carlo_summary, html_table=True)
@_display.arrays_compared(untimed=("elapsed_s", "mpc_seconds"), key_hint="id() or its seed")
@dataclass(frozen=True)
class MonteCarloResult:
    """Per-episode outcomes and their statistics.

    The expected cost of eq. (25) is `mean`, over all episodes: +inf as soon as one episode went
    non-finite (blew up), since that episode's cost is not a number to average. `mean_finite` is the
    mean over the finite episodes only, E[J | finite]: a different quantity, named as such.

    Attributes
    ----------
    cost : (episodes,) array
        Realised cost of each episode on the true state (eq. 25's integrand; +inf if non-finite).
    est_rmse : (episodes,) array
        RMS over time and components of xhat - x (+inf if non-finite).
    fell : (episodes,) bool array
        ``|theta|`` exceeded `fall_limit` at some step.
    finite : (episodes,) bool array
        The episode stayed finite (and below 1e10 in every state).
    mean, std : float
        Estimate of the expected cost (25) and the standard deviation of the cost, over all
        episodes; +inf when any episode is non-finite.
    ci95 : (float, float)
        95% confidence interval of the expected cost, mean +- 1.96 std / sqrt(episodes); (inf, inf)
        when any episode is non-finite. When that interval reaches below zero (non-negative costs
        with a heavy tail), a percentile bootstrap interval instead (`ci95_method`).
    mean_finite, std_finite : float
        The same over the finite episodes only (the conditional mean given no blow-up); +inf when
        no episode is finite.
    ci95_finite : (float, float)
        mean_finite +- 1.96 std_finite / sqrt(number of finite episodes), or its bootstrap.
    ci95_method : str
        "normal", or "bootstrap": the 2.5% and 97.5% quantiles of the means of
        BOOTSTRAP_RESAMPLES resamples of the finite costs (seeded by `seed`), used when the normal
        interval of non-negative costs reaches below zero; over BOOTSTRAP_MAX_EPISODES finite
        costs, "normal, clipped at 0" instead.
    fall_rate, nonfinite_rate : float
        Fractions of all episodes.
    x_mean, x_std : (N+1, nx) arrays
        Mean and standard deviation of the true state over the finite episodes (zeros if none).
    u_mean, u_std : (N,) arrays ((N, nu) for a model with several inputs)
    episodes, threads : int
    fall_limit : float
    estimator : str
    elapsed_s : float
    state_violation : (episodes,) array
        Per episode, the largest violation of the problem's state bounds by the true state (zeros
        without state bounds). The control bounds are never violated: the plant saturates at them.
    mpc_solves, mpc_iterations, mpc_fallbacks : int
        MPC only (zeros otherwise): the re-solves, the inner solvers' iterations summed, and the
        steps whose re-solve failed and fell back to the clipped LQR law.
    mpc_seconds : float
        MPC only: the workers' wall time inside the re-solves, summed [s].
    seed : int or None
        The seed the episodes were drawn with (``monte_carlo(..., rng=seed)`` repeats the run);
        None when not known.

    Every statistic is a number or +inf (the lower end of an interval may be -inf), never NaN,
    even when the costs are finite but too large to add up in double precision.
    """

    cost: np.ndarray
    est_rmse: np.ndarray
    fell: np.ndarray
    finite: np.ndarray
    mean: float
    std: float
    ci95: tuple[float, float]
    mean_finite: float
    std_finite: float
    ci95_finite: tuple[float, float]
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
    state_violation: np.ndarray | None = None
    mpc_solves: int = 0
    mpc_iterations: int = 0
    mpc_fallbacks: int = 0
    mpc_seconds: float = 0.0
    seed: int | None = None
    ci95_method: str = "normal"

    def __post_init__(self) -> None:
        if self.state_violation is None:
            object.__setattr__(self, "state_violation", np.zeros(self.cost.shape[0]))

    @overload
    def plot(self, which: Literal["all"] = "all", *, problem: Problem | None = None) -> list[Figure]: ...

    @overload
    def plot(self, which: MonteCarloFigure, *, problem: Problem | None = None) -> Figure: ...

    def plot(self, which: str = "all", *, problem: Problem | None = None) -> Figure | list[Figure]:
        """Figures of the episodes (needs matplotlib).

        which : {"all", "cost", "trajectories"}
            "cost": a histogram of the finite episodes' costs with their mean; "trajectories": the
            mean +- one standard deviation of every state and input over the finite episodes.
            "all" (default): both, in that order.
        problem : Problem, optional
            The problem run: the time axis in seconds and the model's names and units (else time
            steps k and x[i], u[i]).

        Returns a matplotlib Figure, or a list of both for "all".
        """
        from ._figures import monte_carlo_cost, monte_carlo_trajectories, pick

        return pick(which, {"cost": lambda: monte_carlo_cost(self),
                            "trajectories": lambda: monte_carlo_trajectories(self, problem)})


#: Resamples of the bootstrap interval (used when the normal interval reaches below zero), and the
#: most episodes it resamples (beyond, the normal interval's lower end is clipped at 0 instead).
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_MAX_EPISODES = 100_000


def _statistics(costs: np.ndarray, seed: int | None = None) -> tuple[float, float, tuple[float, float], str]:
    """Mean, standard deviation and 95% interval of finite costs, scaled by their largest magnitude
    so that huge finite costs neither overflow the sums nor give NaN; +inf when there are none; and
    how the interval was made.

    The interval is mean +- 1.96 std / sqrt(n) ("normal"), unless the costs are non-negative and
    that interval reaches below zero, where no cost is: a heavy tail, for which the normal
    approximation fails (e.g. a few falls among many balanced episodes). Then it is the 2.5% and
    97.5% quantiles of the means of BOOTSTRAP_RESAMPLES resamples ("bootstrap"), drawn from a
    generator seeded by the run's seed: the same run gives the same interval, inside [min, max].
    Over BOOTSTRAP_MAX_EPISODES costs, the normal interval with its lower end clipped at 0
    ("normal, clipped at 0")."""
    n = costs.size
    if n == 0:
        return math.inf, math.inf, (math.inf, math.inf), "normal"
    scale = float(np.max(np.abs(costs)))
    if scale == 0.0:
        return 0.0, 0.0, (0.0, 0.0), "normal"
    z = costs / scale
    mean = float(np.mean(z)) * scale  # |mean(z)| <= 1: finite
    sd = float(np.std(z, ddof=1)) if n > 1 else 0.0
    # Python floats overflow to inf without a warning; sd <= sqrt(2) for |z| <= 1, so std is finite
    # except within a factor 1.5 of DBL_MAX, and the interval's ends are then explicitly infinite.
    std = sd * scale
    half = 1.96 * (sd / math.sqrt(n)) * scale
    if mean - half >= 0.0 or float(np.min(costs)) < 0.0:
        return mean, std, (mean - half, mean + half), "normal"
    if n > BOOTSTRAP_MAX_EPISODES:  # resampling would cost BOOTSTRAP_RESAMPLES x n draws
        return mean, std, (0.0, mean + half), "normal, clipped at 0"
    rng = np.random.default_rng(np.random.SeedSequence(0 if seed is None else seed, spawn_key=(0xB0075,)))
    means = np.empty(BOOTSTRAP_RESAMPLES)
    rows = max(1, 10_000_000 // n)  # at most 1e7 indices at a time
    for start in range(0, BOOTSTRAP_RESAMPLES, rows):
        b = min(rows, BOOTSTRAP_RESAMPLES - start)
        means[start:start + b] = z[rng.integers(0, n, size=(b, n))].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    return mean, std, (float(lo) * scale, float(hi) * scale), "bootstrap"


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


def _as_policy(policy: Any) -> "Policy | MpcPolicy":
    from .mpc import MpcPolicy

    if isinstance(policy, (Policy, MpcPolicy)):
        return policy
    make = getattr(policy, "policy", None)
    if callable(make):
        made = make()
        if isinstance(made, Policy):
            return made
    raise TypeError(f"policy must be a sasc.Policy or have a .policy() method that returns one (Result, IlqrResult, "
                    f"Lqr), got {type(policy).__name__}")


def monte_carlo(problem: Problem, policy: Any, episodes: int = _DEFAULTS.episodes,
                rng: int | np.random.Generator | None = None, *, threads: int | None = None,
                estimator: str = _DEFAULTS.estimator, random_x0: bool = _DEFAULTS.random_x0,
                noise: bool | str = _DEFAULTS.noise, fall_limit: float = _DEFAULTS.fall_limit, model: Any = None,
                progress: bool | None = None) -> MonteCarloResult:
    """Run `episodes` closed-loop episodes of `policy` on `problem`'s stochastic plant.

    Parameters
    ----------
    problem : Problem
        Plant, noise, x0_bar, N and the cost (Q, R, S).
    policy : Policy, MpcPolicy, or anything with a .policy() method
        A `Policy`, or a `Result`, `IlqrResult` or `Lqr`, whose `.policy()` is used, or a
        receding-horizon controller from `sasc.mpc` (re-solved in the core at every step of every
        episode, from the estimate of the estimator in the loop, for `problem`'s cost and bounds).
    episodes : int
        1 <= episodes <= MAX_EPISODES (1e8). The core keeps 18 bytes per episode and Python another
        18, plus about 80 bytes per time step for each of 2 * threads + 1 partial sums and 40 per
        thread, and a copy of an `MpcController` per thread and one for the run: a run that would not
        fit in the memory available is refused (ValueError) before anything is allocated.
        `sasc.monte_carlo.MAX_EPISODES`.
    rng : int, numpy.random.Generator or None
        None: fresh entropy from the OS (SPEC 7); an int: that seed; a Generator: one draw from
        it. Episode i draws from a stream seeded by (seed, i): the result does not depend on
        `threads`; `MonteCarloResult.seed` is the seed used.
    threads : int, optional
        Worker threads in the core, 1 <= threads <= MAX_THREADS (default: all cores).
    estimator : {"sa", "ekf"}
        The SA estimator of eqs. (29)-(32) at its fixed point, or the extended Kalman filter.
    random_x0 : bool
        Draw x(0) from N(x0_bar, M0) (eq. 24); default: x(0) = x0_bar.
    noise : bool or {"common", "fresh", "none"}
        The vocabulary of `solve`: True, "common" or "fresh" run with the process and measurement
        noise of eqs. (21)-(22), each episode drawing its own realisation (the same draws for the
        same seed, whatever the policy: common random numbers across policies); False, None or
        "none" run every episode noise-free (all identical).
    fall_limit : float
        An episode "fell" if an angle of the model exceeds this [rad] (default pi/2: a pendulum below
        horizontal; the model's own test, `fallen`: ``|theta|`` for the cart-pole, either link for the
        double pendulum; never for a model without one).
    model : a model, optional
        The plant and the estimator's model, of the problem's sizes (default: `problem.plant()`;
        e.g. the RK4 cart-pole, or a linearisation, to test a policy on a plant it was not solved for).
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).

    Raises
    ------
    ValueError, TypeError
        Bad input, naming the parameter; ValueError also for a run that would not fit in memory.
    RuntimeError
        A worker thread could not be started (those that did are stopped and joined first).
    KeyboardInterrupt
        Ctrl-C: the core polls for it every 50 ms while the episodes run (in the main thread) and
        stops its workers within a few thousand time steps.
    """
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    policy = _as_policy(policy)
    if isinstance(policy, Policy) and policy.N != problem.N:
        raise ValueError(f"policy has N = {policy.N} steps but the problem has N = {problem.N}")
    settings = _core_settings(episodes, threads=threads, estimator=estimator, random_x0=random_x0, noise=noise,
                              fall_limit=fall_limit)
    if progress is not None:
        progress = _check_bool("progress", progress)
    settings.seed = seed_from(rng)
    episodes = settings.episodes
    S = problem.terminal_weight()
    bar = _progress(episodes, progress)
    update = None if bar is None else (lambda done: bar.update(done - bar.n))
    t0 = time.perf_counter()
    try:
        common = dict(S=S, settings=settings, progress=update, **problem.core_arguments(model))
        if not isinstance(policy, Policy):  # an MpcPolicy (_as_policy)
            out = _core.monte_carlo_mpc(mpc=policy.to_core(problem), **common)
        else:
            out = _core.monte_carlo(u_ff=policy.u_ff, K=policy.K, x_ref=policy.x_ref, **common)
        if bar is not None:
            bar.update(episodes - bar.n)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    ok = out["finite"]
    n_finite = int(out["finite_count"])
    mean_f, std_f, ci_f, ci_method = _statistics(out["cost"][ok], settings.seed)
    if n_finite == episodes:
        mean, std, ci = mean_f, std_f, ci_f
    else:  # an episode without a finite cost: the expected cost is not finite either
        mean, std, ci = math.inf, math.inf, (math.inf, math.inf)
    denom = max(n_finite, 1)
    x_mean, u_mean = out["sum_x"] / denom, out["sum_u"] / denom
    x_var = out["ssd_x"] / denom   # sums of squared deviations (Welford and Chan in the core): no cancellation
    u_var = out["ssd_u"] / denom
    return MonteCarloResult(
        cost=out["cost"], est_rmse=out["est_rmse"], fell=out["fell"], finite=ok, mean=mean, std=std, ci95=ci,
        mean_finite=mean_f, std_finite=std_f, ci95_finite=ci_f, fall_rate=float(out["fell"].mean()),
        nonfinite_rate=(episodes - n_finite) / episodes, x_mean=x_mean, x_std=np.sqrt(x_var), u_mean=u_mean,
        u_std=np.sqrt(u_var), episodes=episodes, threads=settings.threads, fall_limit=settings.fall_limit,
        estimator=settings.estimator, elapsed_s=elapsed, state_violation=out["state_violation"], seed=settings.seed,
        ci95_method=ci_method,
        **{k: out[k] for k in ("mpc_solves", "mpc_iterations", "mpc_fallbacks", "mpc_seconds") if k in out})
