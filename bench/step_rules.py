"""Iterations each control step rule takes to reach the tolerance on the paper's example.

Run: .venv/bin/python bench/step_rules.py
For each rule, a small grid of gains a2 is tried, with and without the Table 2 noise (seed 0),
with the plain steps of eq. (46) (anderson_depth = 0) and with the default Anderson acceleration
(depth 5; Adam always takes plain steps); the estimator step is Newton (a1 = 1) throughout. Prints
one row per (rule, a2), then the aggressive-LQR case R = 0.01.
"""

from __future__ import annotations

import sasc

GRID = {
    "newton": [0.3, 0.5, 0.6, 0.7, 0.8, 1.0],
    "adam": [0.03, 0.1, 0.3],
    "gradient": [0.01, 0.1, 0.3, 0.6, 0.8, 0.9, 1.0, 1.2],
}


def cell(problem: sasc.Problem, **settings) -> str:
    r = sasc.solve(problem, rng=0, **settings)
    return f"{r.iterations:>5} {r.status:<15}" if r.status != "diverged" else f"{'':>5} {'diverged':<15}"


def main() -> None:
    problem = sasc.Problem.paper().replace(max_iter=5000)
    print(f"{'step_rule':<10} {'a2':>6} | {'plain: noise-free':>21} | {'plain: noise':>21} | "
          f"{'anderson 5: noise-free':>21} | {'anderson 5: noise':>21}")
    for rule, gains in GRID.items():
        for a2 in gains:
            cells = [cell(problem, noise=noise, step_rule=rule, a2=a2, anderson_depth=depth)
                     for depth in (0, 5) for noise in (False, True)]
            print(f"{rule:<10} {a2:>6} | " + " | ".join(cells))
    print("\nR = 0.01 (aggressive LQR gain), newton:")
    aggressive = problem.replace(R=0.01)
    for a2 in (0.2, 0.5):
        cells = [cell(aggressive, noise=noise, a2=a2, anderson_depth=depth) for depth in (0, 5) for noise in (False, True)]
        print(f"{'newton':<10} {a2:>6} | " + " | ".join(cells))
    print("\nopen-loop variant (the paper's variable u, our step rules), noise-free:")
    for rule, a2 in (("newton", 0.5), ("newton", 0.01), ("gradient", 1e-4), ("gradient", 1e-6), ("adam", 0.01)):
        r = sasc.solve(problem, noise=False, variant="open_loop", step_rule=rule, a2=a2, rng=0)
        print(f"  {rule:<9} a2={a2:<7g} {r.status:<15} after {r.iterations:>4} iterations, cost {r.cost:.6g}: {r.message}")


if __name__ == "__main__":
    main()
