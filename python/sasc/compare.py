"""SASC beside the baselines (LQR, iLQR) on the same problem: noise-free cost, expected cost over
many noise draws with its 95% confidence interval, fall rate, estimator errors, solve time."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _display
from .monte_carlo import _DEFAULTS as _MC_DEFAULTS
from .monte_carlo import MonteCarloResult, monte_carlo
from .policy import Policy, lqr
from .problem import Problem
from ._rng import seed_from
from .result import describe_bounds
from .solvers import ilqr, solve


@_display.summarised(_display.method_row_summary)
@_display.arrays_compared(untimed=("solve_s", "step_us"))
@dataclass(frozen=True)
class MethodRow:
    """One method's numbers.

    Attributes
    ----------
    name : str
    status : str
        The solver's status ("converged", "max_iterations", "diverged").
    solve_s : float
        Wall time of the solve from Python [s] (MPC: none ahead of time, 0; its time per control
        step is `step_us`).
    step_us : float or None
        MPC only: the mean wall time of one control step, the re-solve, in the SA-in-loop runs [us].
    noise_free_cost : float
        Cost of the policy on the noise-free plant (eq. 33; +inf if it blows up).
    mc : MonteCarloResult
        The policy with the SA estimator in the loop.
    mc_ekf : MonteCarloResult
        The same episodes (same noise) with the EKF in the loop.
    policy : Policy or MpcPolicy
    """

    name: str
    status: str
    solve_s: float
    noise_free_cost: float
    mc: MonteCarloResult
    mc_ekf: MonteCarloResult
    policy: Any
    step_us: float | None = None


@_display.summarised(_display.comparison_summary)
@_display.arrays_compared()
@dataclass(frozen=True)
class Comparison:
    rows: list[MethodRow]
    episodes: int
    random_x0: bool
    seed: int
    tau: float = 0.05
    bounds: str = "none"

    def table(self) -> str:
        head = ("Method", "Status", "Noise-free cost", "Expected cost, SA in loop [95% CI]", "Fall", "Non-finite",
                "Expected cost, EKF in loop [95% CI]", "Fall", "Non-finite", "Est. RMSE SA", "Est. RMSE EKF",
                "State-bound viol. (max)", "Solve time (s)", "Per step (us)")
        lines = []
        for r in self.rows:
            def ci(mc: MonteCarloResult) -> str:
                mark = "" if mc.ci95_method == "normal" else f" ({mc.ci95_method})"
                if math.isfinite(mc.mean):
                    return f"{mc.mean:.2f} [{mc.ci95[0]:.2f}, {mc.ci95[1]:.2f}]{mark}"
                if not math.isfinite(mc.mean_finite):
                    return "inf"
                return (f"inf; finite: {mc.mean_finite:.2f} [{mc.ci95_finite[0]:.2f}, "
                        f"{mc.ci95_finite[1]:.2f}]{mark}")

            def rmse(mc: MonteCarloResult) -> str:
                ok = mc.est_rmse[mc.finite]
                return f"{np.median(ok):.2e}" if ok.size else "-"

            assert r.mc.state_violation is not None and r.mc_ekf.state_violation is not None  # for mypy (post-init)
            violation = max(float(np.max(r.mc.state_violation, initial=0.0)),
                            float(np.max(r.mc_ekf.state_violation, initial=0.0)))
            lines.append((r.name, r.status, f"{r.noise_free_cost:.4f}" if math.isfinite(r.noise_free_cost) else "inf",
                          ci(r.mc), f"{r.mc.fall_rate:.3f}", f"{r.mc.nonfinite_rate:.3f}", ci(r.mc_ekf),
                          f"{r.mc_ekf.fall_rate:.3f}", f"{r.mc_ekf.nonfinite_rate:.3f}", rmse(r.mc), rmse(r.mc_ekf),
                          f"{violation:.3g}", f"{r.solve_s:.4f}" if r.step_us is None else "-",
                          "-" if r.step_us is None else f"{r.step_us:.1f}"))
        widths = [max(len(str(x[i])) for x in (head, *lines)) for i in range(len(head))]
        fmt = "  ".join("{:<%d}" % w for w in widths)
        out = [fmt.format(*head), fmt.format(*("-" * w for w in widths))] + [fmt.format(*x) for x in lines]
        out.append(f"{self.episodes} episodes per method, seed {self.seed}, x(0) "
                   f"{'~ N(x0_bar, M0)' if self.random_x0 else '= x0_bar'}; fall: |theta| > "
                   f"{self.rows[0].mc.fall_limit:.3f} rad; est. RMSE: median over episodes of the RMS of xhat - x; "
                   "solve time: wall time of the Python call; per step: MPC's re-solve per control step, against "
                   f"tau = {self.tau * 1e6:.0f} us.")
        out.append(f"bounds: {self.bounds} (the plant saturates at the control bounds: every policy's force is "
                   "clipped to them); state-bound viol.: the largest violation by the true state over all episodes.")
        if any(not (r.mc.finite.all() and r.mc_ekf.finite.all()) for r in self.rows):
            out.append("Expected cost (eq. 25): the mean over all episodes, inf when any episode blew up (non-finite); "
                       "'finite:' is the mean over finite episodes only, E[J | no blow-up], not the expected cost.")
        if any(mc.ci95_method != "normal" for r in self.rows for mc in (r.mc, r.mc_ekf)):
            out.append("(bootstrap): the costs have a heavy tail (the normal interval, mean +- 1.96 std/sqrt(n), "
                       "reached below zero, where no cost is); the interval is a percentile bootstrap of the mean "
                       "instead (sasc.monte_carlo.BOOTSTRAP_RESAMPLES resamples, seeded by the run's seed; over "
                       "BOOTSTRAP_MAX_EPISODES episodes, the normal interval clipped at 0).")
        return "\n".join(out)


def compare(problem: Problem, episodes: int = _MC_DEFAULTS.episodes, rng: int | np.random.Generator | None = None, *,
            threads: int | None = None, random_x0: bool = _MC_DEFAULTS.random_x0, progress: bool | None = None,
            with_mpc: bool = False, horizon: int | None = None) -> Comparison:
    """Solve `problem` with SASC (stabilized, open loop as it ends), LQR and iLQR, and evaluate each
    policy by Monte Carlo with the SA estimator and with the EKF in the loop (same noise draws).
    `with_mpc` adds receding-horizon control with SASC and with DDP inside (`sasc.mpc`, horizon
    `horizon`, default `sasc.mpc`'s), evaluated on the same episodes. The plant saturates at the problem's control bounds.

    rng: None: fresh entropy from the OS (SPEC 7); an int: that seed; a Generator: one draw from it.
    Every solve and every Monte Carlo run uses that one seed (common random numbers across the
    methods), recorded as `Comparison.seed`."""
    seed = seed_from(rng)
    methods: list[tuple[Any, str, float]] = []  # (a Policy or an MpcPolicy, as MethodRow.policy; status; seconds)
    t = time.perf_counter()
    stab = solve(problem.replace(variant="stabilized"), rng=seed)
    methods.append((stab.policy(), stab.status, time.perf_counter() - t))
    t = time.perf_counter()
    open_loop = solve(problem.replace(variant="open_loop"), rng=seed)
    methods.append((open_loop.policy(), open_loop.status, time.perf_counter() - t))
    t = time.perf_counter()
    gains = lqr(problem)
    methods.append((gains.policy(problem.N), "converged" if gains.converged else "max_iterations",
                    time.perf_counter() - t))
    t = time.perf_counter()
    nominal = ilqr(problem)
    methods.append((nominal.policy(), nominal.status, time.perf_counter() - t))
    if with_mpc:
        from .mpc import MPC_SOLVERS, mpc

        for solver in MPC_SOLVERS:
            options: dict[str, Any] = {} if horizon is None else {"horizon": horizon}
            methods.append((mpc(problem, solver=solver, **options), "-", 0.0))
    rows = []
    for policy, status, seconds in methods:
        clean = monte_carlo(problem, policy, 1, seed, threads=1, noise=False, progress=False)
        common: dict[str, Any] = dict(threads=threads, random_x0=random_x0, progress=progress)
        mc = monte_carlo(problem, policy, episodes, seed, estimator="sa", **common)
        step_us = None
        if not isinstance(policy, Policy):  # an MpcPolicy
            step_us = 1e6 * mc.mpc_seconds / max(mc.mpc_solves, 1)
            status = "fallbacks: " + (f"{mc.mpc_fallbacks / max(mc.mpc_solves, 1):.1%}" if mc.mpc_fallbacks else "0")
        rows.append(MethodRow(name=policy.name, status=status, solve_s=seconds, noise_free_cost=clean.mean,
                              mc=mc, mc_ekf=monte_carlo(problem, policy, episodes, seed, estimator="ekf", **common),
                              policy=policy, step_us=step_us))
    bounds = describe_bounds(problem.plant().name, *problem.bounds.values())
    return Comparison(rows=rows, episodes=episodes, random_x0=random_x0, seed=seed, tau=problem.sampling_time,
                      bounds=bounds)


#: The names of the MPC comparison's settings, in the order `scenarios` gives them.
SCENARIOS = ("paper", "force_limit", "noisy")


def scenarios(problem: Problem | None = None) -> dict[str, tuple[Problem, bool]]:
    """The three settings of the MPC comparison (docs/bounds_and_mpc.md), each a (problem, random_x0) pair:
    "paper": the problem as it is; "force_limit": with |u| <= FORCE_LIMIT, where the LQR law
    saturates from x0; "noisy": ten times the process noise Q_w with x(0) drawn from N(x0_bar, M0)."""
    base = Problem.paper() if problem is None else problem
    assert base.Q_w is not None  # for mypy: Problem.__post_init__ sets it
    return {"paper": (base, False),
            "force_limit": (base.replace(u_min=-FORCE_LIMIT, u_max=FORCE_LIMIT), False),
            "noisy": (base.replace(Q_w=10.0 * base.Q_w), True)}


#: The force limit [N] of the "force_limit" scenario, the one of the cross-checks against IPOPT
#: (bench/nlp.py): about half the unbounded optimum's largest force (12.85 N), where the LQR law
#: saturates too.
FORCE_LIMIT = 6.0
