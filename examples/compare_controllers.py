"""SASC against the LQR and iLQR baselines on the paper's example, by Monte Carlo.

Run from a checkout with the package installed (make setup)::

    .venv/bin/python examples/compare_controllers.py --out out/compare --episodes 2000 --seed 0

Each method's result becomes a policy on the state estimate (feedforward plus feedback); every
policy runs the same `--episodes` noise draws of the stochastic plant (eqs. 21-22), with the
paper's SA estimator and with an extended Kalman filter in the loop. Prints a table and writes it
as compare.csv into the directory it is given (default: a new temporary directory). The full
version with figures is `sasc compare` (sasc.compare.compare).
"""

import argparse
import csv
import os
import tempfile

import numpy as np

import sasc


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output directory (default: a new temporary directory)")
    parser.add_argument("--episodes", type=int, default=500, help="episodes per method (default 500)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the solve and of the episodes (default 0)")
    parser.add_argument("--random-x0", action="store_true", help="draw x(0) from N(x0_bar, M0)")
    args = parser.parse_args(argv)
    out = args.out or tempfile.mkdtemp(prefix="sasc-compare-")
    os.makedirs(out, exist_ok=True)

    problem = sasc.Problem.paper()
    methods = {"SASC": sasc.solve(problem, rng=args.seed), "LQR": sasc.lqr(problem), "iLQR": sasc.ilqr(problem)}
    header = ["method", "estimator", "mean_cost", "ci95_low", "ci95_high", "mean_cost_finite", "fall_rate",
              "median_est_rmse"]
    rows = []
    for name, solved in methods.items():
        for estimator in ("sa", "ekf"):  # the same seed: the same noise draws for every policy
            mc = sasc.monte_carlo(problem, solved, args.episodes, rng=args.seed, estimator=estimator,
                                  random_x0=args.random_x0, progress=False)
            rows.append([name, estimator, f"{mc.mean:.2f}", f"{mc.ci95[0]:.2f}", f"{mc.ci95[1]:.2f}",
                         f"{mc.mean_finite:.2f}", f"{mc.fall_rate:.3f}", f"{np.median(mc.est_rmse[mc.finite]):.2e}"])
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    for r in [header] + rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print(f"{args.episodes} episodes per method and estimator, seed {args.seed}; mean_cost: the expected cost "
          "(eq. 25) on the true state, inf if an episode blew up; mean_cost_finite: over the finite episodes only")
    path = os.path.join(out, "compare.csv")
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows([header] + rows)
    print("wrote", path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
