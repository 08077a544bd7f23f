import numpy as np
import pytest

import sasc
from conftest import paper_step


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-3.1, 3.1, n), rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)])
    return x, rng.uniform(-20, 20, n)


def fd_jacobians(model, x, u, h=1e-5):
    n = len(x)
    A = np.empty((n, 4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A[:, :, j] = (model.step(x + e, u) - model.step(x - e, u)) / (2 * h)
    B = ((model.step(x, u + h) - model.step(x, u - h)) / (2 * h))[:, :, None]
    return A, B


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_jacobians_match_central_differences(integrator):
    model = sasc.CartPole(integrator=integrator)
    x, u = random_states(1000, 1)
    A, B = model.jacobians(x, u)
    Afd, Bfd = fd_jacobians(model, x, u)
    assert A.shape == (1000, 4, 4) and B.shape == (1000, 4, 1)
    rel = lambda a, b: np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))
    assert rel(A, Afd) < 1e-6
    assert rel(B, Bfd) < 1e-6


def test_euler_step_is_the_papers_equations():
    model = sasc.CartPole()
    x, u = random_states(500, 2)
    np.testing.assert_allclose(model.step(x, u), paper_step(x, u), rtol=0, atol=1e-13)
    np.testing.assert_allclose(model.continuous(x, u), (paper_step(x, u) - x) / 0.05, rtol=1e-10, atol=1e-10)


def test_batch_equals_single_rows():
    model = sasc.CartPole(integrator="rk4")
    x, u = random_states(20, 3)
    batch = model.step(x, u)
    A, B = model.jacobians(x, u)
    for i in range(20):
        np.testing.assert_array_equal(batch[i], model.step(x[i], u[i]))
        Ai, Bi = model.jacobians(x[i], u[i])
        np.testing.assert_array_equal(A[i], Ai)
        np.testing.assert_array_equal(B[i], Bi)


def test_rk4_converges_to_exact_flow_at_fourth_order():
    # Against scipy's DOP853 at tight tolerance: halving tau must cut the RK4 error by about 2^4.
    from scipy.integrate import solve_ivp

    x0, T, u = np.array([2.0, 1.0, 0.0, 0.0]), 1.3, 1.0
    c = sasc.CartPole()
    ref = solve_ivp(lambda t, x: c.continuous(x, u), (0, T), x0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]

    def flow(tau):
        model = sasc.CartPole(tau=tau, integrator="rk4")
        x = x0.copy()
        for _ in range(round(T / tau)):
            x = model.step(x, u)
        return x

    ratio = np.linalg.norm(flow(0.005) - ref) / np.linalg.norm(flow(0.0025) - ref)
    assert 12 < ratio < 20
    # The Euler map converges at first order only.
    euler = sasc.CartPole(tau=0.0025)
    x = x0.copy()
    for _ in range(round(T / 0.0025)):
        x = euler.step(x, u)
    assert np.linalg.norm(x - ref) > 100 * np.linalg.norm(flow(0.0025) - ref)


def test_upright_unstable_pole_closed_form():
    p = sasc.Problem.paper()
    model = p.plant()
    h = 1e-6
    J = np.column_stack([(model.continuous(h * e, 0.0) - model.continuous(-h * e, 0.0)) / (2 * h) for e in np.eye(4)])
    pole = np.max(np.linalg.eigvals(J).real)
    assert pole == pytest.approx(np.sqrt(p.g * (p.M + p.m) / (p.M * p.l)), rel=1e-8)
    # The paper's Euler map: one step multiplies the unstable mode by about 1 + tau * pole = 1.32.
    A, _ = model.jacobians(np.zeros(4), 0.0)
    assert np.max(np.abs(np.linalg.eigvals(A))) == pytest.approx(1 + p.tau * pole, rel=1e-6)


def energy(x, M=0.6, m=0.3, l=0.35, g=9.81):
    """Eqs. (4)-(5), written out independently of CartPole.energy."""
    th, w, xd = x[..., 0], x[..., 1], x[..., 3]
    return 0.5 * (M + m) * xd**2 + 0.5 * m * l**2 * w**2 + m * l * w * xd * np.cos(th) + m * g * l * np.cos(th)


def test_rk4_conserves_energy_without_force():
    model = sasc.CartPole(tau=1e-3, integrator="rk4")
    x = np.array([0.3, 0.0, 0.0, 0.5])
    e0 = energy(x)
    assert model.energy(x) == pytest.approx(e0, rel=1e-14)
    traj = [x]
    for _ in range(3000):  # 3 s
        traj.append(model.step(traj[-1], 0.0))
    drift = np.max(np.abs(energy(np.array(traj)) - e0)) / abs(e0)
    assert drift < 1e-9  # stated tolerance: 1e-9 relative over 3 s at tau = 1 ms
    assert np.ptp(np.array(traj)[:, 0]) > 1.0  # it swung


def test_output_jacobian():
    np.testing.assert_array_equal(sasc.CartPole.C, [[1, 0, 0, 0], [0, 0, 1, 0]])
