"""Your own plant, written in Python, solved by SASC: a pendulum on a motor, brought upright from 0.5 rad.

Run from a checkout with the package installed (make setup)::

    .venv/bin/python examples/own_plant.py --out out/own_plant   # default: a new temporary directory

x = (angle from upright [rad], rate [rad/s]), u = (torque per inertia [rad/s^2],), the angle is
measured; Euler steps of 0.02 s. f's Jacobians are given (optional: without them the core takes
central differences, and iLQR then ends at max_iter, at the same cost to 12 digits). iLQR solves the
noise-free problem as a check, the SASC policy runs 200 noisy episodes, and Figures 2-5 go into the
directory given.
"""

import argparse
import os
import tempfile

import numpy as np

import sasc
import sasc.plot

TAU, G_OVER_L, DAMPING = 0.02, 9.81 / 0.3, 0.1


def f(x, u):
    """The discrete map x(k+1) = f(x(k), u(k)): any Python function of (nx,) and (nu,) arrays."""
    return np.array([x[0] + TAU * x[1], x[1] + TAU * (G_OVER_L * np.sin(x[0]) - DAMPING * x[1] + u[0])])


def jacobians(x, u):
    """df/dx (nx, nx) and df/du (nx, nu); optional."""
    return np.array([[1.0, TAU], [TAU * G_OVER_L * np.cos(x[0]), 1.0 - TAU * DAMPING]]), np.array([[0.0], [TAU]])


def h(x):
    return x[:1]  # the angle only (dh/dx by central differences, exact for a linear h)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="output directory (default: a new temporary directory)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    out = args.out or tempfile.mkdtemp(prefix="sasc-own-plant-")

    model = sasc.Model.from_python(f, h, nx=2, nu=1, ny=1, jacobians=jacobians, name="motor pendulum")
    problem = sasc.Problem(model=model, N=150, x0=[0.5, 0.0], Q=np.eye(2), R=0.1, tau=TAU)  # noise: Table 2's
    result = sasc.solve(problem, rng=args.seed)
    print(f"SASC: {result.status} in {result.iterations} iterations, cost {result.cost:.4f}, "
          f"MSE (h(x)) {result.mse_true:.3e}")
    clean = sasc.solve(problem, noise=False, rng=args.seed)
    nominal = sasc.ilqr(problem)
    print(f"noise-free: SASC {clean.cost:.6f}, iLQR {nominal.cost:.6f} ({nominal.status})")
    mc = sasc.monte_carlo(problem, result, 200, rng=args.seed, progress=False)
    print(f"SASC policy on 200 noisy episodes: expected cost {mc.mean:.3f} [{mc.ci95[0]:.3f}, {mc.ci95[1]:.3f}]")
    for path in sasc.plot.save_figures(result, out, problem=problem):
        print("wrote", path)
    return 0 if result.status == clean.status == nominal.status == "converged" else 1


if __name__ == "__main__":
    raise SystemExit(main())
