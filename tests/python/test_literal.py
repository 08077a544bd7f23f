"""Problem.literal(): the article's iteration as written, checked against a numpy transcription;
y_bar = h(x_bar) of eq. (39) in the Result; `sasc run --preset`."""

import dataclasses

import numpy as np
import pytest

import sasc
from sasc.cli import main
from sasc.problem import LITERAL_A1, LITERAL_A2, PRESETS

from conftest import paper_step

C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])  # h(x) = (theta, x_cart)


def fd_jacobians(x, u, h=1e-6):
    """A = df/dx (4, 4), B = df/du (4,) of the paper's Euler map by central differences."""
    A = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A[:, j] = (paper_step(x + e, u) - paper_step(x - e, u)) / (2 * h)
    B = (paper_step(x, u + h) - paper_step(x, u - h)) / (2 * h)
    return A, B


def numpy_pass(problem, xhat_prev, u):
    """One noise-free SASC pass as the article writes it: the plant under u, eqs. (30)-(31) with the
    prior xbar(k) = f(xhat(k-1), u(k-1)) (37), xbar(0) = xhat(0) = x0_bar (40), J of (33), (41), (42), the costate
    (38) from p(N) = S xbar(N) and dH/du of (45). Returns xhat, xbar, J, dH/du, p."""
    N, a1 = problem.N, problem.settings.a1
    M0inv, Rinv = np.linalg.inv(problem.M0), np.linalg.inv(problem.R_eta)
    S = problem.terminal_weight()
    x, prior = problem.x0.copy(), problem.x0.copy()
    xhat, xbar = np.empty((N + 1, 4)), np.empty((N + 1, 4))
    A, B = np.empty((N, 4, 4)), np.empty((N, 4))
    for k in range(N + 1):
        y = C @ x
        xbar[k] = prior
        grad_sse = M0inv @ (xhat_prev[k] - prior) - C.T @ Rinv @ (y - C @ xhat_prev[k])  # eq. (30)
        xhat[k] = problem.x0 if k == 0 else xhat_prev[k] - a1 * grad_sse  # eq. (40) at k = 0, else (31)
        if k == N:
            break
        prior = paper_step(xhat[k], u[k])  # eq. (37)
        A[k], B[k] = fd_jacobians(xhat[k], u[k])
        x = paper_step(x, u[k])  # the noise-free plant (21)
    J = sum(0.5 * xbar[k] @ problem.Q @ xbar[k] + problem.R * u[k] ** 2 for k in range(N))
    J += 0.5 * xbar[N] @ S @ xbar[N]
    p = np.empty((N + 1, 4))
    p[N] = S @ xbar[N]
    dH_du = np.empty(N)
    for k in range(N - 1, -1, -1):
        dH_du[k] = 2 * problem.R * u[k] + B[k] @ p[k + 1]  # eq. (45)
        p[k] = problem.Q @ xbar[k] + A[k].T @ p[k + 1]  # eq. (38)
    return xhat, xbar, J, dH_du, p


def test_literal_preset_has_the_stated_fields():
    lit, paper = sasc.Problem.literal(), sasc.Problem.paper()
    s = lit.settings
    assert (s.variant, s.step_rule, s.estimator_step, s.gain, s.estimator_gain) == (
        "open_loop", "gradient", "gradient", "constant", "constant")
    assert s.anderson_depth == 0
    assert (s.a1, s.a2) == (LITERAL_A1, LITERAL_A2) == (1e-5, 1e-5)
    np.testing.assert_array_equal(lit.S, np.diag([10.0, 1.0, 100.0, 1.0]))
    np.testing.assert_array_equal(lit.terminal_weight(), lit.Q)
    # Everything else is Tables 1-2 and the defaults, as Problem.paper() has them.
    assert dataclasses.replace(lit, S=None, settings=sasc.Settings()) == paper
    assert (s.eps, s.max_iter) == (sasc.Settings().eps, sasc.Settings().max_iter)
    assert list(PRESETS)[:2] == ["paper", "literal"]
    assert PRESETS["literal"]() == lit and PRESETS["paper"]() == paper


def test_literal_gains_are_below_the_stated_stability_bounds():
    lit = sasc.Problem.literal()
    # Estimator (31): the Hessian of J_sse is M0^-1 + C'R_eta^-1 C.
    H = np.linalg.inv(lit.M0) + C.T @ np.linalg.inv(lit.R_eta) @ C
    bound1 = 2 / np.linalg.eigvalsh(H).max()
    assert bound1 == pytest.approx(2 / (1 / 0.2 + 1 / 1e-5))
    assert LITERAL_A1 < bound1 and abs(1 - LITERAL_A1 * np.linalg.eigvalsh(H).max()) < 1e-4
    # Control (46) at u = 0: Gauss-Newton Hessian of the noise-free J(u), from the numpy rollout.
    N = lit.N
    u = np.zeros(N)
    x = [lit.x0]
    for k in range(N):
        x.append(paper_step(x[-1], u[k]))
    Phi = np.zeros((4, N))  # dx(k)/du
    Hu = 2 * lit.R * np.eye(N)
    for k in range(N):
        Hu += Phi.T @ lit.Q @ Phi
        A, B = fd_jacobians(x[k], u[k])
        Phi = A @ Phi
        Phi[:, k] += B
    Hu += Phi.T @ lit.S @ Phi
    lam = np.linalg.eigvalsh(Hu).max()
    assert LITERAL_A2 < 2 / lam < 1.5 * LITERAL_A2  # the largest round gain below the bound


def test_literal_iteration_equals_a_numpy_transcription():
    """Two iterations on N = 3, noise-free: every array of each pass, and the plain step (46)."""
    lit = sasc.Problem.literal().replace(N=3)
    N = lit.N
    xhat0, u0 = np.tile(lit.x0, (N + 1, 1)), np.zeros(N)  # xhat^(0) = x0_bar, u^(0) = 0
    xhat1, xbar1, J1, g1, p1 = numpy_pass(lit, xhat0, u0)
    u1 = u0 - lit.settings.a2 * g1  # eq. (46)
    xhat2, xbar2, J2, g2, p2 = numpy_pass(lit, xhat1, u1)
    assert np.abs(u1).max() > 1e-6 and np.abs(xhat2 - xhat1).max() > 1e-6  # both steps move something
    for max_iter, (xhat, xbar, J, g, p, u) in ((1, (xhat1, xbar1, J1, g1, p1, u0)),
                                               (2, (xhat2, xbar2, J2, g2, p2, u1))):
        r = sasc.solve(lit, noise=False, max_iter=max_iter, rng=0)
        assert r.iterations == max_iter and r.status == "max_iterations"
        np.testing.assert_allclose(r.u, u, rtol=1e-7, atol=1e-12)
        np.testing.assert_array_equal(r.u, r.v)
        np.testing.assert_allclose(r.x_hat, xhat, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(r.x_bar, xbar, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(r.costate, p, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(r.dH_du, g, rtol=1e-6, atol=1e-9)
        assert r.cost == pytest.approx(J, rel=1e-12)
        np.testing.assert_array_equal(r.history.mixing, np.zeros(max_iter))
        np.testing.assert_array_equal(r.history.a2, np.full(max_iter, LITERAL_A2))
        np.testing.assert_array_equal(r.history.a1, np.full(max_iter, LITERAL_A1))
        np.testing.assert_array_equal(r.K, np.zeros(4))


def test_literal_solve_on_the_example_takes_plain_steps_and_does_not_converge():
    r = sasc.solve(sasc.Problem.literal(), rng=0)
    assert r.variant == "open_loop" and r.step_rule == "gradient"
    assert r.status == "max_iterations" and r.iterations == 1000
    assert not r.history.mixing.any()
    # Each step is a2 times the gradient of its pass: dv = a2 max|dH/du| (no mixing, no scaling).
    np.testing.assert_allclose(r.history.dv, LITERAL_A2 * r.history.grad_norm, rtol=1e-15)
    assert r.cost > 100 * sasc.solve(sasc.Problem.paper(), rng=0).cost  # far from the optimum


def test_same_seed_same_literal_result():
    a, b = (sasc.solve(sasc.Problem.literal(), rng=3, max_iter=50) for _ in range(2))
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.x_hat, b.x_hat)
    assert a.cost == b.cost


@pytest.mark.parametrize("preset", ["paper", "literal"])
def test_y_bar_is_h_of_x_bar_and_round_trips(tmp_path, preset):
    problem = PRESETS[preset]().replace(N=20, max_iter=5)
    r = sasc.solve(problem, rng=1)
    assert r.y_bar.shape == (21, 2) and r.y_bar.dtype == np.float64
    np.testing.assert_array_equal(r.y_bar, np.stack([r.x_bar[:, 0], r.x_bar[:, 2]], axis=1))
    assert not np.array_equal(r.y_bar, r.y_hat)  # the sweep's output, not the estimate's
    r.save(tmp_path / "r.npz")
    back = sasc.Result.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.y_bar, r.y_bar)


def _rewrite(src, dst, drop=(), **arrays):
    with np.load(src) as data:
        content = {k: data[k] for k in data.files if k not in drop}
    content.update(arrays)
    np.savez(dst, **content)
    return dst


def test_load_checks_y_bar(tmp_path):
    r = sasc.solve(sasc.Problem.paper().replace(N=10, max_iter=3), rng=0)
    src = tmp_path / "r.npz"
    r.save(src)
    for arrays, pattern in [({"y_bar": r.y_bar[:-1]}, r"y_bar must have shape \(11, 2\)"),
                            ({"y_bar": r.y_bar.astype(np.float32)}, "y_bar must be an array of float64"),
                            ({"y_bar": np.where(np.arange(11)[:, None] == 4, np.nan, r.y_bar)}, "y_bar must be finite"),
                            ({"y_bar": r.y_bar + 1e-12}, r"y_bar must equal h\(x_bar\)")]:
        path = _rewrite(src, tmp_path / "bad.npz", **arrays)
        with pytest.raises(ValueError, match=pattern) as info:
            sasc.Result.load(path)
        assert str(path) in str(info.value)
    # A file written before y_bar existed gets it from x_bar (eq. 39).
    old = sasc.Result.load(_rewrite(src, tmp_path / "old.npz", drop=("y_bar",)))
    np.testing.assert_array_equal(old.y_bar, r.y_bar)


def test_run_preset_literal(tmp_path, capsys):
    assert main(["run", "--preset", "literal", "--out", str(tmp_path), "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "SASC, sasc (open_loop, gradient)" in out and "max_iterations" in out
    assert sasc.Problem.from_toml(tmp_path / "problem.toml") == sasc.Problem.literal()
    assert main(["run", "--out", str(tmp_path / "p"), "--no-figures"]) == 0
    assert sasc.Problem.from_toml(tmp_path / "p" / "problem.toml") == sasc.Problem.paper()


def test_run_refuses_preset_with_config(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    sasc.Problem.paper().to_toml(cfg)
    with pytest.raises(SystemExit) as info:
        main(["run", "--preset", "literal", "--config", str(cfg), "--out", str(tmp_path)])
    assert info.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["run", "--preset", "exact", "--out", str(tmp_path)])
    assert "invalid choice: 'exact'" in capsys.readouterr().err
