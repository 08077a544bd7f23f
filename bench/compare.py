"""Our solvers beside the tools a user would otherwise pick, on the paper's noise-free problem, in one run.

Run: .venv/bin/python bench/compare.py [--repeats 7]
     .venv/bin/python bench/compare.py --nlp [--repeats 7]
The --nlp mode is the cross-check of the bounded solvers instead: for the paper's problem unbounded,
with a force limit, a track limit and both (bench/nlp.py's PAPER_CASES, limits that bind), it prints
the optimal cost of the CasADi + IPOPT reference (bench/nlp.py, needs casadi), of sasc.ilqr and of
the noise-free sasc.solve, their differences relative to the reference and the median solve times
(the NLP's without building it; iLQR's and SASC's the C++ solve, IlqrResult/Result.elapsed_s).
Until sasc.Problem has the bound fields (u_min, u_max, x_min, x_max) only the unbounded row has
iLQR and SASC.
Peers are optional (`pip install .[bench]`): CasADi + IPOPT (multiple shooting) and python-control's
dlqr are used when importable; the numpy iLQR reference below always runs. Every optimiser must reach
the same cost (checked to 1e-6 relative) before its time is reported. Times are medians of the
repeats, warm-started from the upright LQR policy's rollout where the method takes a start.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np

import sasc


def median_time(fn, repeats: int) -> tuple[float, object]:
    out = fn()  # warm-up (and the first call's set-up, e.g. JIT or NLP building, stays out)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def numpy_dynamics(p: sasc.Problem):
    """Eqs. (13), (15)-(18) and their Jacobians, written in numpy independently of the C++ core."""
    M, m, l, g, tau = p.M, p.m, p.l, p.g, p.tau

    def f_and_jac(x, u):
        s, c, w = np.sin(x[0]), np.cos(x[0]), x[1]
        D2 = m * l * c * c - (M + m) * l
        N2 = u * c - (M + m) * g * s + m * l * w * w * c * s
        D4 = M + m - m * c * c
        N4 = u + m * l * w * w * s - m * g * c * s
        xdot = np.array([w, N2 / D2, x[3], N4 / D4])
        dN2 = -u * s - (M + m) * g * c + m * l * w * w * (c * c - s * s)
        dD2 = -2 * m * l * c * s
        dN4 = m * l * w * w * c - m * g * (c * c - s * s)
        dD4 = 2 * m * c * s
        J = np.zeros((4, 4))
        J[0, 1] = J[2, 3] = 1.0
        J[1, 0] = (dN2 * D2 - N2 * dD2) / D2**2
        J[1, 1] = 2 * m * l * w * c * s / D2
        J[3, 0] = (dN4 * D4 - N4 * dD4) / D4**2
        J[3, 1] = 2 * m * l * w * s / D4
        return x + tau * xdot, np.eye(4) + tau * J, tau * np.array([0.0, c / D2, 0.0, 1.0 / D4])

    return f_and_jac


def numpy_ilqr(p: sasc.Problem, u0: np.ndarray, iters: int = 100, tol: float = 1e-10) -> tuple[float, np.ndarray]:
    """A plain numpy iLQR (Levenberg regularisation, backtracking line search).

    Its feedback `kfb` is local and in the textbook DDP sign, du = kff + kfb dx (sasc's exposed gains
    are the negative: u = u_ff - K (x - x_ref))."""
    f = numpy_dynamics(p)
    Q, R, S, N = p.Q, p.R, p.terminal_weight(), p.N

    def rollout(u, x_ref=None, kff=None, kfb=None, alpha=1.0):
        x = np.zeros((N + 1, 4))
        x[0] = p.x0
        un = u.copy()
        J = 0.0
        for k in range(N):
            if kfb is not None:
                un[k] = u[k] + alpha * kff[k] + kfb[k] @ (x[k] - x_ref[k])
            J += 0.5 * x[k] @ Q @ x[k] + R * un[k] ** 2
            x[k + 1] = f(x[k], un[k])[0]
        return J + 0.5 * x[N] @ S @ x[N], x, un

    u = u0.copy()
    J, x, _ = rollout(u)
    mu = 1e-6
    for _ in range(iters):
        A, B = zip(*[f(x[k], u[k])[1:] for k in range(N)])
        Vx, Vxx = S @ x[N], S.copy()
        kff, kfb = np.zeros(N), np.zeros((N, 4))
        for k in reversed(range(N)):
            Qx = Q @ x[k] + A[k].T @ Vx
            Qu = 2 * R * u[k] + B[k] @ Vx
            Quu = 2 * R + B[k] @ Vxx @ B[k]
            Qux = B[k] @ Vxx @ A[k]
            Qxx = Q + A[k].T @ Vxx @ A[k]
            kff[k], kfb[k] = -Qu / (Quu + mu), -Qux / (Quu + mu)
            Vx = Qx + kfb[k] * (Quu * kff[k] + Qu) + Qux * kff[k]
            Vxx = Qxx + np.outer(kfb[k], Quu * kfb[k] + Qux) + np.outer(Qux, kfb[k])
            Vxx = 0.5 * (Vxx + Vxx.T)
        for alpha in 0.5 ** np.arange(12):
            Jn, xn, un = rollout(u, x, kff, kfb, alpha)
            if Jn <= J:
                break
        else:
            mu *= 10
            continue
        step = alpha * np.max(np.abs(kff))
        J, x, u = Jn, xn, un
        mu = max(1e-6, mu / 10)
        if step < tol:
            break
    return J, u


def casadi_ipopt(p: sasc.Problem, x_init: np.ndarray, u_init: np.ndarray):
    """Multiple shooting with IPOPT; returns (build seconds, solve function)."""
    import casadi as ca

    M, m, l, g, tau, N = p.M, p.m, p.l, p.g, p.tau, p.N
    X = ca.SX.sym("x", 4)
    U = ca.SX.sym("u")
    s, c = ca.sin(X[0]), ca.cos(X[0])
    xdot = ca.vertcat(X[1], (U * c - (M + m) * g * s + m * l * c * s * X[1] ** 2) / (m * l * c**2 - (M + m) * l),
                      X[3], (U + m * l * s * X[1] ** 2 - m * g * c * s) / (M + m - m * c**2))
    step = ca.Function("f", [X, U], [X + tau * xdot])
    w = ca.MX.sym("w", 4 * (N + 1) + N)
    xs = [w[4 * k:4 * k + 4] for k in range(N + 1)]
    us = [w[4 * (N + 1) + k] for k in range(N)]
    Q, R, S = ca.DM(p.Q), p.R, ca.DM(p.terminal_weight())
    J = sum(0.5 * ca.mtimes([xs[k].T, Q, xs[k]]) + R * us[k] ** 2 for k in range(N))
    J += 0.5 * ca.mtimes([xs[N].T, S, xs[N]])
    gs = [xs[0] - ca.DM(p.x0)] + [xs[k + 1] - step(xs[k], us[k]) for k in range(N)]
    t0 = time.perf_counter()
    solver = ca.nlpsol("s", "ipopt", {"x": w, "f": J, "g": ca.vertcat(*gs)},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-12, "ipopt.sb": "yes"})
    build = time.perf_counter() - t0
    w0 = np.concatenate([x_init.ravel(), u_init])

    def solve():
        sol = solver(x0=w0, lbg=0, ubg=0)
        return float(sol["f"])

    return build, solve


def nlp_cross_check(repeats: int) -> None:
    """--nlp: the bounded solvers beside the CasADi + IPOPT reference, case by case."""
    import dataclasses

    import casadi

    import nlp  # bench/nlp.py, beside this script

    p = sasc.Problem.paper()
    has_bounds = "u_min" in {f.name for f in dataclasses.fields(sasc.Problem)}
    print(f"CasADi {casadi.__version__} + IPOPT (multiple shooting, tol 1e-12) on the paper's problem; median of "
          f"{repeats}; rel = (cost - NLP's) / NLP's; times are the solves (NLP without its build, C++ elapsed_s)")
    print(f"{'case':<12} {'NLP cost':>16} {'NLP time':>10} {'iLQR cost':>16} {'rel':>9} {'time':>10} "
          f"{'SASC cost':>16} {'rel':>9} {'time':>10}  note")

    def ms(t):
        return f"{t * 1e3:.2f} ms"

    for case, bounds in nlp.PAPER_CASES.items():
        refs = [nlp.solve_nlp(p, **bounds) for _ in range(repeats)]
        ref = refs[-1]
        row = f"{case:<12} {ref['cost']:>16.10f} {ms(statistics.median(r['seconds'] for r in refs)):>10}"
        note = f"IPOPT {ref['status']}, {ref['iterations']} iterations"
        if bounds and not has_bounds:
            dashes = f" {'-':>16} {'-':>9} {'-':>10}"
            print(f"{row}{dashes}{dashes}  {note}; sasc.Problem has no bounds yet")
            continue
        problem = p.replace(**bounds) if bounds else p
        for name, run in (("iLQR", lambda: sasc.ilqr(problem)),
                          ("SASC", lambda: sasc.solve(problem, noise="none", rng=0))):
            results = [run() for _ in range(repeats)]
            r = results[-1]
            row += (f" {r.cost:>16.10f} {(r.cost - ref['cost']) / ref['cost']:>9.1e}"
                    f" {ms(statistics.median(x.elapsed_s for x in results)):>10}")
            if r.status != "converged":
                note += f"; {name} {r.status}"
            note += f"; {name} max|du| {np.abs(np.asarray(r.u) - ref['u']).max():.1e}"
        print(f"{row}  {note}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--nlp", action="store_true",
                        help="cross-check the bounded solvers against the CasADi + IPOPT reference (bench/nlp.py)")
    args = parser.parse_args()
    if args.nlp:
        nlp_cross_check(args.repeats)
        return
    p = sasc.Problem.paper()
    reps = args.repeats
    lq = sasc.lqr(p)
    model = p.plant()
    x_init, u_init = [p.x0], []
    for _ in range(p.N):
        u_init.append(-lq.K @ x_init[-1])
        x_init.append(model.step(x_init[-1], u_init[-1]))
    x_init, u_init = np.array(x_init), np.array(u_init)

    rows = []  # (method, seconds, cost or None, note)
    core_times: list[float] = []

    def sasc_solve():
        result = sasc.solve(p, noise=False, rng=0)
        core_times.append(result.elapsed_s)
        return result

    t, r = median_time(sasc_solve, reps)
    rows.append(("sasc.solve (SASC stabilized, C++ via Python)", t, r.cost, f"{r.iterations} iterations"))
    rows.append(("  of which the C++ solve (Result.elapsed_s)", statistics.median(core_times[1:]), None, ""))
    t, r = median_time(lambda: sasc.ilqr(p), reps)
    rows.append(("sasc.ilqr (C++ iLQR via Python)", t, r.cost, f"{r.iterations} iterations, from the LQR rollout"))
    t, r = median_time(lambda: sasc.ilqr(p, second_order=True), reps)
    rows.append(("sasc.ilqr(second_order=True) (C++ DDP)", t, r.cost, f"{r.iterations} iterations, from the LQR rollout"))
    t, r = median_time(lambda: numpy_ilqr(p, u_init), max(1, reps // 3))
    rows.append(("numpy iLQR reference", t, r[0], "same algorithm in numpy, from the LQR rollout"))
    t, _ = median_time(lambda: sasc.lqr(p), reps)
    rows.append(("sasc.lqr (DARE + finite-horizon Riccati)", t, None, "gain"))
    try:
        import control

        A, B = model.jacobians(np.zeros(4), 0.0)
        t, res = median_time(lambda: control.dlqr(A, B, p.Q, np.array([[2 * p.R]])), reps)
        same = np.allclose(np.asarray(res[0]).ravel(), lq.K, rtol=1e-8)
        rows.append((f"python-control {control.__version__} dlqr", t, None, f"gain equal to 1e-8: {same}"))
    except ImportError:
        rows.append(("python-control dlqr", float("nan"), None, "not installed (pip install .[bench])"))
    try:
        import casadi

        build, solve = casadi_ipopt(p, x_init, u_init)
        t, J = median_time(solve, reps)
        rows.append((f"CasADi {casadi.__version__} + IPOPT, multiple shooting", t, J,
                     f"warm-started from the LQR rollout; building the NLP took {build:.3f} s"))
    except ImportError:
        rows.append(("CasADi + IPOPT", float("nan"), None, "not installed (pip install .[bench])"))

    ref = sasc.ilqr(p).cost
    base = rows[1][1]
    print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}, Python {platform.python_version()}; "
          f"median of {reps} (numpy: {max(1, reps // 3)}); reference cost {ref:.7f}")
    print(f"{'method':<52} {'time':>12} {'x C++ SASC':>11} {'cost':>14}  note")
    for name, t, cost, note in rows:
        ok = "" if cost is None else (f"{cost:.7f}" + ("" if abs(cost - ref) <= 1e-6 * ref else " (DIFFERS)"))
        tt = "-" if t != t else (f"{t * 1e6:.1f} us" if t < 1e-2 else f"{t * 1e3:.2f} ms")
        ratio = "-" if t != t else f"{t / base:.2f}"
        print(f"{name:<52} {tt:>12} {ratio:>11} {ok:>14}  {note}")


if __name__ == "__main__":
    main()
