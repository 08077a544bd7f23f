"""An independent reference solver for the noise-free problem, with bounds: CasADi + IPOPT.

    from nlp import solve_nlp          # with bench/ on sys.path
    out = solve_nlp(sasc.Problem.paper(), u_min=-6.0, u_max=6.0)
    out["cost"], out["u"], out["x"], out["status"]

Nothing here calls the C++ core's dynamics, Jacobians or solvers: the models are written again,
symbolically, from their equations (the cart-pole from the paper's eqs. 11-20, the double
pendulum from the Lagrangian written out at the top of cpp/src/double_pendulum.cpp), and CasADi
differentiates them. From the problem only its data are read (parameters, x0, N, Q, R, S(N) =
`problem.terminal_weight()`, the equilibrium `plant.x_eq`, `plant.u_eq`, and the bounds when the
problem has them).

The NLP is direct multiple shooting: decision variables x(0..N) and u(0..N-1); x(0) fixed to x0
by its bounds; equality constraints x(k+1) = f(x(k), u(k)); the control bounds on every u(k) and
the state bounds on x(1..N) as simple variable bounds (x(0) is given, not chosen); cost

    J = sum_{k<N} [0.5 dx(k)' Q dx(k) + du(k)' R du(k)] + 0.5 dx(N)' S dx(N),  dx = x - x_eq, du = u - u_eq

(eq. 42's L has no 1/2 on the control term). IPOPT with the exact Hessian and tolerances 1e-12.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

_INF = float("inf")
#: Bounds that bind on the paper's problem (`sasc.Problem.paper()`), for the cross-checks
#: (tests/python/test_nlp_reference.py, bench/compare.py --nlp). The unbounded optimum's largest
#: force is 12.85 N and its cart goes back to -1.142 m (from x0's -1 m) before it comes to the
#: origin: the limits are about half that force and a track ending 0.1 m behind the start
#: (symmetric, +-1.1 m; the far end does not bind).
PAPER_FORCE = {"u_min": -6.0, "u_max": 6.0}
PAPER_TRACK = {"x_min": np.array([-_INF, -_INF, -1.1, -_INF]), "x_max": np.array([_INF, _INF, 1.1, _INF])}
PAPER_CASES = {"unbounded": {}, "force": PAPER_FORCE, "track": PAPER_TRACK,
               "force+track": {**PAPER_FORCE, **PAPER_TRACK}}

#: IPOPT's options: tight tolerances (the optimum is a reference for others to be checked against),
#: exact Hessian (CasADi's default, stated), quiet.
IPOPT_OPTIONS = {
    "ipopt.tol": 1e-12,
    "ipopt.constr_viol_tol": 1e-12,
    "ipopt.hessian_approximation": "exact",
    "ipopt.bound_relax_factor": 0.0,  # IPOPT relaxes bounds by 1e-8 by default; the reference keeps them exact
    "ipopt.max_iter": 3000,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": False,
}


def _integrate(ca: Any, rhs: Any, X: Any, U: Any, tau: float, integrator: str) -> Any:
    """One step of xdot = rhs(x, u), u held over it: Euler (eqs. 15-18) or classical RK4."""
    if integrator == "euler":
        return X + tau * rhs(X, U)
    if integrator == "rk4":
        k1 = rhs(X, U)
        k2 = rhs(X + 0.5 * tau * k1, U)
        k3 = rhs(X + 0.5 * tau * k2, U)
        k4 = rhs(X + tau * k3, U)
        return X + (tau / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    raise ValueError(f"integrator must be 'euler' or 'rk4', got {integrator!r}")


def cartpole_rhs(ca: Any, M: float, m: float, l: float, g: float):
    """Eq. (13), the cart-pole's xdot for x = (theta, theta_dot, x_cart, x_cart_dot), from the
    Euler-Lagrange equations (11)-(12) solved for the two accelerations:

        (M + m) xdd + m l cos(th) thdd - m l sin(th) thd^2 = u
        cos(th) xdd + l thdd - g sin(th) = 0

    Eliminating xdd (resp. thdd) gives
        thdd = (u cos - (M+m) g sin + m l thd^2 cos sin) / (m l cos^2 - (M+m) l)
        xdd  = (u + m l thd^2 sin - m g cos sin) / (M + m - m cos^2).
    """

    def rhs(X, U):
        th, w, v = X[0], X[1], X[3]
        s, c = ca.sin(th), ca.cos(th)
        thdd = (U * c - (M + m) * g * s + m * l * w**2 * c * s) / (m * l * c**2 - (M + m) * l)
        xdd = (U + m * l * w**2 * s - m * g * c * s) / (M + m - m * c**2)
        return ca.vertcat(w, thdd, v, xdd)

    return rhs


def double_pendulum_rhs(ca: Any, M: float, m1: float, m2: float, l1: float, l2: float, g: float):
    """The double inverted pendulum on a cart, x = (x_cart, theta1, theta2, x_cart_dot, w1, w2),
    angles absolute and from the upright, point masses m1, m2 at the rods' ends. The Lagrangian
    L = T - V with p1 = (x + l1 s1, l1 c1), p2 = p1 + (l2 s2, l2 c2), V = g (m1 + m2) l1 c1 + g m2 l2 c2,
    written here as T and V and differentiated symbolically: M(q) qdd = dL/dq - d/dt(dL/dqd)|_{qdd=0} + (u, 0, 0),
    so this does not reuse the C++ file's hand-expanded right-hand side."""
    q = ca.SX.sym("q", 3)
    qd = ca.SX.sym("qd", 3)
    x, t1, t2 = q[0], q[1], q[2]
    p1 = ca.vertcat(x + l1 * ca.sin(t1), l1 * ca.cos(t1))
    p2 = p1 + ca.vertcat(l2 * ca.sin(t2), l2 * ca.cos(t2))
    v0 = qd[0]
    v1 = ca.jtimes(p1, q, qd)
    v2 = ca.jtimes(p2, q, qd)
    T = 0.5 * M * v0**2 + 0.5 * m1 * ca.dot(v1, v1) + 0.5 * m2 * ca.dot(v2, v2)
    V = g * (m1 * p1[1] + m2 * p2[1])
    Lag = T - V
    dL_dqd = ca.gradient(Lag, qd)
    Mq = ca.jacobian(dL_dqd, qd)  # the mass matrix
    # d/dt dL/dqd = Mq qdd + (d dL/dqd / dq) qd; the equations Mq qdd = dL/dq - (d dL/dqd / dq) qd + tau_ext
    bias = ca.gradient(Lag, q) - ca.mtimes(ca.jacobian(dL_dqd, q), qd)
    u = ca.SX.sym("u")
    qdd = ca.solve(Mq, bias + ca.vertcat(u, 0, 0))
    acc = ca.Function("acc", [q, qd, u], [qdd])

    def rhs(X, U):
        return ca.vertcat(X[3:6], acc(X[0:3], X[3:6], U))

    return rhs


def model_step(problem: Any, integrator: str | None = None):
    """The problem's discrete map as a CasADi Function f(x, u) -> x+ (SX), written from the model's
    equations; `integrator` defaults to the problem's (the cart-pole) or the model's."""
    import casadi as ca

    model = getattr(problem, "model", None)
    if model is None:
        rhs = cartpole_rhs(ca, problem.M, problem.m, problem.l, problem.g)
        tau, nx, own = problem.tau, 4, problem.integrator
    elif type(model).__name__ == "DoublePendulumCart":
        rhs = double_pendulum_rhs(ca, model.M, model.m1, model.m2, model.l1, model.l2, model.g)
        tau, nx, own = model.tau, 6, model.integrator
    elif type(model).__name__ == "CartPole":
        rhs = cartpole_rhs(ca, model.M, model.m, model.l, model.g)
        tau, nx, own = model.tau, 4, model.integrator
    else:
        raise TypeError(f"no symbolic model for {type(model).__name__} (the cart-pole and the double pendulum only)")
    X = ca.SX.sym("x", nx)
    U = ca.SX.sym("u", 1)
    return ca.Function("f", [X, U], [_integrate(ca, rhs, X, U, tau, integrator or own)], ["x", "u"], ["next"])


def _bound(value: Any, n: int, fill: float) -> np.ndarray:
    if value is None:
        return np.full(n, fill)
    out = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    return out


def solve_nlp(problem: Any, *, u_min: Any = None, u_max: Any = None, x_min: Any = None, x_max: Any = None,
              u_init: Any = None, integrator: str | None = None) -> dict[str, Any]:
    """The noise-free optimum of `problem` under the bounds, by IPOPT on the multiple-shooting NLP.

    Bounds: u_min, u_max a number or (nu,) array; x_min, x_max (nx,) arrays with +-inf entries;
    None takes the problem's own field of that name when it has one (else unbounded). The state
    bounds apply to x(1..N). u_init ((N,) or (N, nu)) warm-starts the controls and, by its rollout
    through the symbolic map, the states; without it the start is u = u_eq, x(k) = x0 for all k.

    Returns a dict: u ((N,) for one input, else (N, nu)), x (N+1, nx), cost, status (IPOPT's
    return status, e.g. "Solve_Succeeded"), success (bool), iterations, seconds (the solve, without
    building the NLP), build_seconds.
    """
    import casadi as ca

    t_build = time.perf_counter()
    bounds = {"u_min": u_min, "u_max": u_max, "x_min": x_min, "x_max": x_max}
    for name in bounds:
        if bounds[name] is None:
            bounds[name] = getattr(problem, name, None)
    plant = problem.plant()
    nx, nu, N = int(plant.nx), int(plant.nu), int(problem.N)
    x_eq = np.asarray(plant.x_eq, dtype=float).reshape(nx)
    u_eq = np.asarray(plant.u_eq, dtype=float).reshape(nu)
    Q = np.asarray(problem.Q, dtype=float)
    R = np.atleast_2d(np.asarray(problem.R, dtype=float))
    S = np.asarray(problem.terminal_weight(), dtype=float)
    x0 = np.asarray(problem.x0, dtype=float)
    f = model_step(problem, integrator)

    nw = nx * (N + 1) + nu * N
    w = ca.SX.sym("w", nw)
    X = ca.reshape(w[: nx * (N + 1)], nx, N + 1)  # column k is x(k)
    U = ca.reshape(w[nx * (N + 1):], nu, N)
    dX = X - ca.repmat(ca.DM(x_eq), 1, N + 1)
    dU = U - ca.repmat(ca.DM(u_eq), 1, N)
    J = 0
    for k in range(N):
        J += 0.5 * ca.bilin(ca.DM(Q), dX[:, k], dX[:, k]) + ca.bilin(ca.DM(R), dU[:, k], dU[:, k])
    J += 0.5 * ca.bilin(ca.DM(S), dX[:, N], dX[:, N])
    F = f.map(N)
    gap = F(X[:, :N], U) - X[:, 1:]
    g = ca.reshape(gap, nx * N, 1)

    lo_x = np.tile(_bound(bounds["x_min"], nx, -np.inf), N + 1)
    hi_x = np.tile(_bound(bounds["x_max"], nx, np.inf), N + 1)
    lo_x[:nx] = hi_x[:nx] = x0
    lo_u = np.tile(_bound(bounds["u_min"], nu, -np.inf), N)
    hi_u = np.tile(_bound(bounds["u_max"], nu, np.inf), N)
    lbw, ubw = np.concatenate([lo_x, lo_u]), np.concatenate([hi_x, hi_u])

    if u_init is None:
        u_start = np.tile(u_eq, (N, 1))
        x_start = np.tile(x0, (N + 1, 1))
    else:
        u_start = np.asarray(u_init, dtype=float).reshape(N, nu)
        x_start = np.empty((N + 1, nx))
        x_start[0] = x0
        for k in range(N):
            x_start[k + 1] = np.asarray(f(x_start[k], u_start[k])).ravel()
    w0 = np.concatenate([x_start.ravel(), u_start.ravel()])  # x(k) contiguous, as the reshape reads it

    solver = ca.nlpsol("nlp", "ipopt", {"x": w, "f": J, "g": g}, IPOPT_OPTIONS)
    build_seconds = time.perf_counter() - t_build
    t0 = time.perf_counter()
    sol = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=0.0, ubg=0.0)
    seconds = time.perf_counter() - t0
    stats = solver.stats()
    wopt = np.asarray(sol["x"]).ravel()
    x = wopt[: nx * (N + 1)].reshape(N + 1, nx)
    u = wopt[nx * (N + 1):].reshape(N, nu)
    return {"u": u[:, 0].copy() if nu == 1 else u, "x": x, "cost": float(sol["f"]),
            "status": stats["return_status"], "success": bool(stats["success"]),
            "iterations": int(stats["iter_count"]), "seconds": seconds, "build_seconds": build_seconds}
