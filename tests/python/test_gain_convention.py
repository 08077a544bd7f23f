"""One sign convention for every gain sasc exposes: u = u_ff - K (x - x_ref) (python-control's dlqr,
crocoddyl). Each gain is applied here by hand, in numpy, exactly as its docstring says, with the
model's own step (`problem.plant().step`), and the closed loop must be the package's own: the C++
Monte Carlo runner's noise-free episode, or the solver's returned trajectory. A gain of the other
sign gives another closed loop, so each check fails if a sign flips anywhere between the solver,
the Python fields and the runner."""

from __future__ import annotations

import numpy as np
import pytest

import sasc

TOL = 1e-10

# A linear model with two inputs (the (N, nu, nx) gains and the runner's matrix branch).
A2 = np.array([[1.0, 0.1, 0.0], [0.2, 1.0, 0.05], [0.0, -0.1, 0.98]])
B2 = np.array([[0.0, 0.1], [0.1, 0.0], [0.05, 0.1]])
C2 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def cartpole() -> sasc.Problem:
    return sasc.Problem.paper()


def two_input() -> sasc.Problem:
    return sasc.Problem(model=sasc.LinearModel(A2, B2, C2), N=40, x0=np.array([1.0, -0.5, 0.3]),
                        Q=np.diag([2.0, 1.0, 0.5]), R=np.diag([0.3, 0.1]))


PROBLEMS = pytest.mark.parametrize("make", [cartpole, two_input], ids=["cartpole", "two_input"])


def closed_loop(problem, u_ff, K, x_ref, x0):
    """x(k+1) = f(x(k), u(k)) with u(k) = u_ff(k) - K(k) (x(k) - x_ref(k)): the documented law, on
    the true state (noise-free), with the model's step. Returns x (N+1, nx), u (N,) or (N, nu)."""
    plant = problem.plant()
    x = np.array(x0, dtype=float)
    xs, us = [x], []
    for k in range(len(u_ff)):
        u = u_ff[k] - K[k] @ (x - x_ref[k])
        us.append(u)
        x = np.asarray(plant.step(x, u), dtype=float)
        xs.append(x)
    return np.array(xs), np.array(us)


def runner_loop(problem, policy):
    """The C++ runner's noise-free episode of `policy` from x0 (one episode: its mean is itself)."""
    mc = sasc.monte_carlo(problem, policy, episodes=1, noise=False, threads=1, progress=False)
    assert mc.finite.all()
    return mc.x_mean, mc.u_mean


def assert_same_loop(a, b):
    (xa, ua), (xb, ub) = a, b
    np.testing.assert_allclose(xa, xb, rtol=0, atol=TOL)
    np.testing.assert_allclose(ua, ub, rtol=0, atol=TOL)


def constant(gain, n):
    return np.broadcast_to(gain, (n,) + gain.shape)


def feedforward(value, n, nu):
    value = np.asarray(value, dtype=float)
    return np.full(n, value[0]) if nu == 1 else np.tile(value, (n, 1))


@PROBLEMS
def test_lqr_K_and_K_t_are_applied_as_u_eq_minus_K_times_the_deviation(make):
    p = make()
    lq = sasc.lqr(p)
    nu = 1 if lq.K.ndim == 1 else lq.K.shape[0]
    u_eq, x_ref = feedforward(lq.u_eq, p.N, nu), np.tile(lq.x_eq, (p.N, 1))
    for gains, policy in ((constant(lq.K, p.N), lq.policy()), (lq.K_t, lq.policy(time_varying=True))):
        by_hand = closed_loop(p, u_eq, gains, x_ref, p.x0)
        assert_same_loop(by_hand, runner_loop(p, policy))
        # Policy.K holds the same gains with the same sign (no negation on the way in).
        np.testing.assert_array_equal(policy.K, gains)
        assert_same_loop(by_hand, closed_loop(p, policy.u_ff, policy.K, policy.x_ref, p.x0))
    # The meaning of the sign: u = -K x is the law that holds the plant at its equilibrium.
    x, _ = by_hand
    assert np.max(np.abs(x[-1])) < 1e-2 * np.max(np.abs(x[0]))


@PROBLEMS
def test_sasc_K_is_applied_as_v_minus_K_times_the_estimate_deviation(make):
    p = make()
    r = sasc.solve(p, rng=0)
    assert r.variant == "stabilized" and np.any(r.K)
    # The applied control of the solve itself, from its own estimate.
    u = np.array([r.v[k] - r.K @ (r.x_hat[k] - r.x_eq) for k in range(p.N)])
    np.testing.assert_allclose(u, r.u, rtol=0, atol=TOL)
    # Its policy: the same law in the runner (noise-free) and by hand.
    pol = r.policy()
    np.testing.assert_array_equal(pol.K, constant(r.K, p.N))
    np.testing.assert_array_equal(pol.u_ff, r.v)
    by_hand = closed_loop(p, r.v, constant(r.K, p.N), np.tile(r.x_eq, (p.N, 1)), p.x0)
    assert_same_loop(by_hand, runner_loop(p, pol))


@PROBLEMS
def test_ilqr_K_is_applied_as_u_minus_K_times_the_deviation_from_its_trajectory(make):
    p = make()
    r = sasc.ilqr(p)
    assert r.converged, r.message
    # From x(0) the law reproduces the solution itself (there the deviation is zero) ...
    x, u = closed_loop(p, r.u, r.K, r.x[:-1], p.x0)
    np.testing.assert_allclose(x, r.x, rtol=0, atol=TOL)
    np.testing.assert_allclose(u, r.u, rtol=0, atol=TOL)
    # ... and from a perturbed start, where the feedback acts, it is the runner's closed loop.
    x0 = p.x0 + np.linspace(0.05, -0.05, p.x0.size)
    moved = p.replace(x0=x0)
    pol = r.policy()
    np.testing.assert_array_equal(pol.K, r.K)
    by_hand = closed_loop(p, r.u, r.K, r.x[:-1], x0)
    assert np.max(np.abs(by_hand[0] - r.x)) > 1e-3  # the feedback term is not zero here
    assert_same_loop(by_hand, runner_loop(moved, pol))
    # The sign means what LQR's does: at the end of the horizon, at rest at the equilibrium with
    # S the DARE solution, the time-varying gain is the LQR gain, sign included.
    K_lqr = sasc.lqr(p).K
    np.testing.assert_allclose(r.K[-1], K_lqr, rtol=0, atol=1e-4 * np.max(np.abs(K_lqr)))


def test_ddp_K_follows_the_same_convention():
    p = cartpole()
    r = sasc.ilqr(p, second_order=True)
    assert r.converged, r.message
    x0 = p.x0 + np.array([0.05, 0.0, 0.1, 0.0])
    assert_same_loop(closed_loop(p, r.u, r.K, r.x[:-1], x0), runner_loop(p.replace(x0=x0), r.policy()))


@PROBLEMS
def test_a_policy_built_by_hand_gives_u_ff_minus_K_times_the_deviation_in_the_runner(make):
    p = make().replace(N=3)
    nx, nu = p.plant().nx, p.plant().nu
    shape = (p.N, nx) if nu == 1 else (p.N, nu, nx)
    K = np.arange(1.0, 1.0 + np.prod(shape)).reshape(shape) / 8.0  # distinct, exactly representable
    K[..., 0] *= -1.0
    u_ff = np.full(p.N, 0.75) if nu == 1 else np.tile(np.arange(1.0, nu + 1.0) * 0.75, (p.N, 1))
    x_ref = np.tile(p.x0 - np.linspace(1.0, 0.25, nx), (p.N, 1))  # x0 - x_ref: all entries positive
    policy = sasc.Policy("by hand", u_ff, K, x_ref)
    x, u = runner_loop(p, policy)
    # The first control, from the deterministic x(0) = x0 (noise-free: the estimate is x0).
    first = u_ff[0] - K[0] @ (p.x0 - x_ref[0])
    np.testing.assert_allclose(u[0], first, rtol=0, atol=TOL)
    assert np.max(np.abs(u[0] - (u_ff[0] + K[0] @ (p.x0 - x_ref[0])))) > 0.1  # the other sign is far off
    assert_same_loop((x, u), closed_loop(p, u_ff, K, x_ref, p.x0))


def test_policy_feedback_stores_the_gain_as_given():
    K = np.array([1.0, -2.0, 3.0, -4.0])
    pol = sasc.Policy.feedback("f", np.zeros(5), K, np.ones(4))
    np.testing.assert_array_equal(pol.K, np.tile(K, (5, 1)))
    np.testing.assert_array_equal(pol.x_ref, np.ones((5, 4)))
