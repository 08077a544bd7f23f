"""LQR, iLQR and EKF baselines, policies and the Monte Carlo runner, against independent computations."""

import numpy as np
import pytest

import sasc


def test_lqr_matches_python_control_dlqr(paper):
    import control

    A, B = paper.plant().jacobians(np.zeros(4), 0.0)
    K, P, _ = control.dlqr(A, B, paper.Q, np.array([[2 * paper.R]]))  # 0.5 x'Qx + u'Ru = 0.5 (x'Qx + u'(2R)u)
    result = sasc.lqr(paper)
    np.testing.assert_allclose(result.K, np.asarray(K).ravel(), rtol=1e-8)
    np.testing.assert_allclose(result.P, P, rtol=1e-8)


def test_finite_horizon_lqr_equals_dare_far_from_the_end(paper):
    lq = sasc.lqr(paper.replace(S=paper.Q, N=200))
    np.testing.assert_allclose(lq.K_t[0], lq.K, rtol=1e-8)  # 200 steps from the end
    assert np.max(np.abs(lq.K_t[-1] - lq.K)) > 1e-2 * np.max(np.abs(lq.K))  # but not at the end
    np.testing.assert_array_equal(lq.P_t[-1], paper.Q)
    # With S = P (the default) the recursion sits at its fixed point at every step.
    exact = sasc.lqr(paper)
    np.testing.assert_allclose(exact.K_t, np.tile(exact.K, (paper.N, 1)), rtol=1e-9)


def kalman_filter(A, B, C, M0, Qp, R, x0, y, u):
    """Textbook Kalman filter, written out in numpy."""
    P, x = M0.copy(), x0.copy()
    out = []
    for k in range(len(y)):
        if k > 0:
            x = A @ x + B[:, 0] * u[k - 1]
            P = A @ P @ A.T + Qp
        S = C @ P @ C.T + R
        L = P @ C.T @ np.linalg.inv(S)
        x = x + L @ (y[k] - C @ x)
        P = (np.eye(4) - L @ C) @ P
        out.append(x)
    return np.array(out)


def test_ekf_on_a_linear_model_is_the_kalman_filter(paper):
    lin = sasc.LinearModel.linearize(paper.plant(), np.zeros(4), 0.0)
    p = paper.replace(G=np.diag([0.5, 1.0, 0.5, 1.0]))
    u = np.sin(0.2 * np.arange(p.N))
    rng = np.random.default_rng(0)
    y = rng.normal(0, 0.01, (p.N + 1, 2))
    est = sasc.ekf(p, y, u, model=lin)
    A, B = lin.jacobians(np.zeros(4), 0.0)  # a linear model's own A, B
    ref = kalman_filter(A, B, sasc.CartPole.C, p.M0, p.G @ p.Q_w @ p.G.T, p.R_eta, p.x0, y, u)
    np.testing.assert_allclose(est.x_hat, ref, rtol=1e-9, atol=1e-12)


def test_ekf_tracks_the_cart_pole_better_than_its_prior(paper):
    u = sasc.solve(paper, noise=False, rng=0).u
    sim = sasc.simulate(paper, u, rng=7)
    ekf, sa = sasc.ekf(paper, sim.y, u), sasc.estimate(paper, sim.y, u)
    err = lambda e: np.sqrt(np.mean((e.x_hat - sim.x) ** 2))
    assert err(ekf) < 0.05 and err(sa) < 0.1
    assert err(ekf) < err(sa)  # the EKF also corrects the unmeasured velocities


@pytest.fixture(scope="module")
def policies():
    p = sasc.Problem.paper()
    return {"sasc": sasc.solve(p, noise=False, rng=0), "ilqr": sasc.ilqr(p), "lqr": sasc.lqr(p)}


def test_noise_free_episode_reproduces_each_solvers_cost(paper, policies):
    for name, result in (("sasc", policies["sasc"]), ("ilqr", policies["ilqr"])):
        mc = sasc.monte_carlo(paper, result.policy(), 3, rng=0, noise=False, progress=False)
        np.testing.assert_allclose(mc.cost, result.cost, rtol=1e-10)
        # Noise-free episodes are the same episode, bit for bit (numpy's std of equal values is
        # only zero to rounding: its mean of three equal numbers can be one ulp off).
        assert np.all(mc.cost == mc.cost[0]), mc.cost
        assert mc.std <= 1e-14 * mc.mean
    # LQR: against a numpy rollout of u = -K x on the model.
    K, model, x, J = policies["lqr"].K, paper.plant(), paper.x0.copy(), 0.0
    for _ in range(paper.N):
        u = -K @ x
        J += 0.5 * x @ paper.Q @ x + paper.R * u * u
        x = model.step(x, u)
    J += 0.5 * x @ paper.terminal_weight() @ x
    mc = sasc.monte_carlo(paper, policies["lqr"].policy(paper.N), 1, noise=False, progress=False, rng=0)
    assert mc.mean == pytest.approx(J, rel=1e-10)


def test_monte_carlo_does_not_depend_on_thread_count(paper, policies):
    pol = policies["ilqr"].policy()
    runs = [sasc.monte_carlo(paper, pol, 5000, rng=11, threads=t, random_x0=True, progress=False) for t in (1, 2, 3)]
    for r in runs[1:]:
        np.testing.assert_array_equal(r.cost, runs[0].cost)
        np.testing.assert_array_equal(r.fell, runs[0].fell)
        np.testing.assert_array_equal(r.x_mean, runs[0].x_mean)
        assert r.mean_finite == runs[0].mean_finite and r.ci95_finite == runs[0].ci95_finite
        assert r.mean == runs[0].mean and r.ci95 == runs[0].ci95
    other = sasc.monte_carlo(paper, pol, 5000, rng=12, threads=2, random_x0=True, progress=False)
    assert other.mean_finite != runs[0].mean_finite


def test_monte_carlo_batches_are_one_stream(paper, policies):
    # Episode i's noise depends on (seed, i) only: the first 100 of 5000 episodes equal a run of 100.
    pol = policies["lqr"].policy(paper.N)
    long = sasc.monte_carlo(paper, pol, 5000, rng=4, progress=False)
    short = sasc.monte_carlo(paper, pol, 100, rng=4, progress=False)
    np.testing.assert_array_equal(long.cost[:100], short.cost)


def closed_form_expected_cost(lin, p, K, L):
    """Exact E[J] for the linear plant under u = -K xhat with the fixed-gain estimator
    xhat(k) = xbar(k) + L (y(k) - C xbar(k)), xbar(k) = A xhat(k-1) + B u(k-1), x(0) ~ N(x0_bar, M0):
    mean and covariance of z = (x, xhat) propagated step by step."""
    (A, B), C = lin.jacobians(np.zeros(4), 0.0), sasc.CartPole.C
    Gw = p.G @ p.Q_w @ p.G.T
    I = np.eye(4)
    # z(0): x = x0, xhat = x0_bar + L (C x0 + eta - C x0_bar)
    T0 = np.vstack([I, L @ C])
    m = np.concatenate([p.x0, p.x0])
    S = T0 @ p.M0 @ T0.T + np.block([[np.zeros((4, 4)), np.zeros((4, 4))], [np.zeros((4, 4)), L @ p.R_eta @ L.T]])
    Acl = A - B @ K[None, :]
    # xbar(k+1) = Acl xhat;  xhat(k+1) = (I - L C) Acl xhat + L C (A x - B K xhat + G w) + L eta
    F = np.block([[A, -B @ K[None, :]], [L @ C @ A, (I - L @ C) @ Acl - L @ C @ B @ K[None, :]]])
    Wn = np.block([[Gw, Gw @ C.T @ L.T], [L @ C @ Gw, L @ C @ Gw @ C.T @ L.T + L @ p.R_eta @ L.T]])
    Qz = np.block([[p.Q, np.zeros((4, 4))], [np.zeros((4, 4)), 2 * p.R * np.outer(K, K)]])
    J = 0.0
    for _ in range(p.N):
        J += 0.5 * (m @ Qz @ m + np.trace(Qz @ S))
        m, S = F @ m, F @ S @ F.T + Wn
    Sf = p.terminal_weight()
    return J + 0.5 * (m[:4] @ Sf @ m[:4] + np.trace(Sf @ S[:4, :4]))


def test_linear_gaussian_expected_cost_matches_closed_form(paper):
    lin = sasc.LinearModel.linearize(paper.plant(), np.zeros(4), 0.0)
    p = paper.replace(x0=np.array([0.05, 0.0, -0.2, 0.0]), M0=0.01 * np.eye(4), Q_w=1e-4 * np.eye(4))
    K = sasc.lqr(p).K
    C = sasc.CartPole.C
    M0inv, Rinv = np.linalg.inv(p.M0), np.linalg.inv(p.R_eta)
    L = np.linalg.solve(M0inv + C.T @ Rinv @ C, C.T @ Rinv)  # the SA estimator's fixed point, eq. (29)
    exact = closed_form_expected_cost(lin, p, K, L)
    mc = sasc.monte_carlo(p, sasc.lqr(p).policy(p.N), 40_000, rng=1, random_x0=True, model=lin, progress=False)
    half = (mc.ci95[1] - mc.ci95[0]) / 2
    assert abs(mc.mean - exact) < 1.7 * half  # 1.7 x the 95% half-width: 99.9% two-sided
    assert mc.nonfinite_rate == 0.0


def test_monte_carlo_flags_falls_and_blowups(paper):
    # Zero control from x0_bar: the pendulum falls and spins (finite), every episode.
    zero = sasc.Policy("zero", np.zeros(paper.N), np.zeros((paper.N, 4)), np.zeros((paper.N, 4)))
    mc = sasc.monte_carlo(paper, zero, 50, progress=False, rng=0)
    assert mc.fall_rate == 1.0 and mc.nonfinite_rate == 0.0
    # A destabilising gain blows up: non-finite episodes are flagged, not averaged as NaN.
    bad = sasc.Policy.feedback("bad", np.zeros(paper.N), -50 * sasc.lqr(paper).K)
    mc = sasc.monte_carlo(paper, bad, 50, progress=False, rng=0)
    assert mc.nonfinite_rate == 1.0 and mc.mean == np.inf and not np.isnan(mc.ci95).any()


def test_monte_carlo_rejects_bad_arguments(paper, policies):
    pol = policies["lqr"].policy(paper.N)
    with pytest.raises(ValueError, match="policy has N = 50"):
        sasc.monte_carlo(paper, policies["lqr"].policy(50), 10, rng=0)
    with pytest.raises(ValueError, match="episodes must be"):
        sasc.monte_carlo(paper, pol, 0, rng=0)
    with pytest.raises(ValueError, match="threads must be"):
        sasc.monte_carlo(paper, pol, 10, threads=0, rng=0)
    with pytest.raises(ValueError, match="estimator must be"):
        sasc.monte_carlo(paper, pol, 10, estimator="ukf", rng=0)
    with pytest.raises(ValueError, match="fall_limit"):
        sasc.monte_carlo(paper, pol, 10, fall_limit=-1.0, rng=0)
    with pytest.raises(ValueError, match="policy K must have shape"):
        sasc.Policy("p", np.zeros(10), np.zeros((9, 4)), np.zeros((10, 4)))
    with pytest.raises(ValueError, match="policy u_ff must be finite"):
        sasc.Policy("p", np.full(10, np.nan), np.zeros((10, 4)), np.zeros((10, 4)))


def test_compare_command(tmp_path, capsys):
    from sasc.cli import main

    assert main(["compare", "--episodes", "200", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    for name in ("SASC (stabilized)", "SASC (open_loop)", "LQR", "iLQR"):
        assert name in printed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["compare.txt", "compare_costs.png", "compare_trajectories.png"]


def test_ctrl_c_stops_a_long_monte_carlo_run():
    import signal
    import subprocess
    import sys
    import time

    code = ("import sasc\n"
            "p = sasc.Problem.paper()\n"
            "print('started', flush=True)\n"
            "sasc.monte_carlo(p, sasc.lqr(p).policy(p.N), 10**8, rng=0, progress=False)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "started"
    time.sleep(0.5)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10  # stops within a batch, not after 10^8 episodes
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
