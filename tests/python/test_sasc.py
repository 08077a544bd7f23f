import numpy as np
import pytest

import sasc
from conftest import stopped_in


def rel_gradient_error(problem, v, h=1e-6):
    J, g = sasc.cost_and_gradient(problem, v)
    fd = np.array([(sasc.cost_and_gradient(problem, v + h * e)[0] - sasc.cost_and_gradient(problem, v - h * e)[0])
                   / (2 * h) for e in np.eye(len(v))])
    return np.max(np.abs(fd - g)) / np.max(np.abs(g))


@pytest.mark.parametrize("variant, N", [("stabilized", 100), ("open_loop", 100), ("open_loop", 30)])
def test_costate_gradient_matches_finite_differences(paper, variant, N):
    problem = paper.replace(variant=variant, N=N)
    v = np.random.default_rng(0).normal(0.0, 1.0, N)
    assert rel_gradient_error(problem, v) < 1e-5


def test_gradient_with_rk4_and_user_terminal_weight(paper):
    problem = paper.replace(integrator="rk4", S=np.diag([1.0, 2.0, 3.0, 4.0]), N=40)
    assert rel_gradient_error(problem, np.linspace(-2, 2, 40)) < 1e-5


def test_cost_is_equation_33_on_the_rollout(paper):
    # Independent evaluation of J (eqs. 33, 41, 42) by a numpy rollout of the closed-loop model.
    v = np.random.default_rng(1).normal(0.0, 0.5, paper.N)
    J, _ = sasc.cost_and_gradient(paper, v)
    K = paper.lqr()["K"]
    S = paper.terminal_weight()
    model = paper.plant()
    x, total = paper.x0.copy(), 0.0
    for k in range(paper.N):
        u = v[k] - K @ x
        total += 0.5 * x @ paper.Q @ x + paper.R * u * u
        x = model.step(x, u)
    total += 0.5 * x @ S @ x
    assert J == pytest.approx(total, rel=1e-12)


def test_noise_free_sasc_reaches_the_ilqr_optimum(paper):
    result = sasc.solve(paper, noise=False, rng=0)
    reference = sasc.ilqr(paper)
    assert result.converged and reference.converged
    assert result.cost == pytest.approx(reference.cost, rel=1e-6)
    np.testing.assert_allclose(result.u, reference.u, atol=1e-5)
    np.testing.assert_allclose(result.x_hat, reference.x, atol=1e-6)
    # The stationary condition holds at the optimum.
    assert np.max(np.abs(result.dH_du)) < 1e-6


def test_noise_free_optimum_from_scipy(paper):
    # A third, independent solver: L-BFGS-B on J(v) with the costate gradient.
    from scipy.optimize import minimize

    res = minimize(lambda v: sasc.cost_and_gradient(paper, v), np.zeros(paper.N), jac=True, method="L-BFGS-B",
                   options={"maxiter": 2000, "ftol": 1e-15, "gtol": 1e-10})
    assert sasc.solve(paper, noise=False, rng=0).cost == pytest.approx(res.fun, rel=1e-6)


@pytest.mark.parametrize("step_rule, a2", [("adam", 0.1), ("gradient", 0.05)])
def test_other_step_rules_reach_the_same_optimum(paper, step_rule, a2):
    newton = sasc.solve(paper, noise=False, rng=0)
    other = sasc.solve(paper, noise=False, step_rule=step_rule, a2=a2, max_iter=3000, rng=0)
    assert other.converged
    assert other.iterations > newton.iterations
    assert other.cost == pytest.approx(newton.cost, rel=1e-8)


def test_paper_noise_estimator_error_is_of_order_R_eta(paper):
    result = sasc.solve(paper, rng=0)
    assert result.converged, result.message
    r_eta = paper.R_eta[0, 0]
    assert result.mse_true < 3 * r_eta
    assert result.mse <= result.mse_true
    # The estimate tracks the real states (Figure 3): velocities are not measured but inferred.
    assert np.max(np.abs(result.x_hat - result.x_true)) < 0.2
    # Every array is finite and has the documented time-major shape.
    N = paper.N
    shapes = {"x_true": (N + 1, 4), "x_hat": (N + 1, 4), "x_bar": (N + 1, 4), "y": (N + 1, 2), "y_hat": (N + 1, 2),
              "u": (N,), "v": (N,), "dH_du": (N,), "costate": (N + 1, 4)}
    for name, shape in shapes.items():
        a = getattr(result, name)
        assert a.shape == shape, name
        assert np.all(np.isfinite(a)), name


def test_same_seed_same_result_different_seed_different(paper):
    a, b, c = sasc.solve(paper, rng=5), sasc.solve(paper, rng=5), sasc.solve(paper, rng=6)
    assert a.cost == b.cost and a.mse == b.mse and a.iterations == b.iterations
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.history.cost, b.history.cost)
    assert a.cost != c.cost
    g1, g2 = np.random.default_rng(3), np.random.default_rng(3)
    assert sasc.solve(paper, rng=g1).cost == sasc.solve(paper, rng=g2).cost


def test_real_system_is_the_stochastic_model_under_the_applied_control(paper):
    result = sasc.solve(paper, rng=2)
    sim = sasc.simulate(paper, result.u, rng=result.seed)
    np.testing.assert_allclose(sim.x, result.x_true, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.y, result.y, rtol=0, atol=1e-12)


def test_open_loop_diverges_and_says_so(paper):
    result = sasc.solve(paper, variant="open_loop", a2=1.0, rng=0)
    assert result.status == "diverged"
    assert not result.converged
    assert "diverged at iteration" in result.message and ("exploded" in result.message or "non-finite" in result.message)
    for name in ("x_true", "x_hat", "u", "dH_du", "costate"):
        assert np.all(np.isfinite(getattr(result, name))), name
    assert np.isfinite(result.cost)
    np.testing.assert_array_equal(result.u, result.v)  # the control that produced the returned pass


@pytest.mark.parametrize("noise", [True, False])
def test_returned_control_is_v_minus_K_xhat(paper, noise):
    result = sasc.solve(paper, noise=noise, rng=0)
    np.testing.assert_allclose(result.u, result.v - result.x_hat[:-1] @ result.K, rtol=0, atol=1e-12)


def test_max_iterations_is_reported(paper):
    result = sasc.solve(paper, max_iter=3, rng=0)
    assert result.status == "max_iterations" and result.iterations == 3
    assert "max_iter" in result.message


def test_fresh_noise_estimates_the_expected_cost(paper):
    result = sasc.solve(paper, rng=1, noise="fresh", gain="spall", a2=4.0, max_iter=200)
    assert result.status == "max_iterations" and result.iterations == 200
    assert np.isfinite(result.cost_mean) and result.cost_std > 0
    # With fresh noise each iteration's cost differs; the noise-free optimum lies within a few spreads.
    clean = sasc.solve(paper, noise=False, rng=0).cost
    assert abs(result.cost_mean - clean) < 5 * result.cost_std + 0.05 * clean
    assert "expected cost" in result.table()


@pytest.mark.parametrize("initial", ["prior", "measured"])
def test_estimate_alone_is_the_fixed_gain_filter(paper, initial):
    # On simulated data, estimation alone equals the closed-form minimiser of eq. (29) at each step,
    # with the prior propagated from the previous estimate (eq. 37), computed here in numpy; by
    # default xhat(0) = x0_bar (eq. 40), as in solve.
    problem = paper.replace(initial_estimate=initial)
    u = np.sin(np.arange(paper.N) * 0.1)
    sim = sasc.simulate(paper, u, rng=4)
    est = sasc.estimate(problem, sim.y, u)
    assert est.status == "converged" and est.iterations <= 3
    model = paper.plant()
    C = sasc.CartPole.C
    M0inv, Rinv = np.linalg.inv(paper.M0), np.linalg.inv(paper.R_eta)
    H = M0inv + C.T @ Rinv @ C
    xbar = paper.x0.copy()
    if initial == "prior":
        assert np.array_equal(est.x_hat[0], paper.x0)
    for k in range(paper.N + 1):
        xhat = np.linalg.solve(H, M0inv @ xbar + C.T @ Rinv @ sim.y[k])
        if k == 0 and initial == "prior":
            xhat = paper.x0
        np.testing.assert_allclose(est.x_hat[k], xhat, rtol=1e-9, atol=1e-12)
        if k < paper.N:
            xbar = model.step(xhat, u[k])
    assert est.mse < paper.R_eta[0, 0]


def test_estimate_with_plain_gradient_steps_reports_no_convergence(paper):
    u = np.zeros(paper.N)
    sim = sasc.simulate(paper, u, rng=4)
    est = sasc.estimate(paper.replace(estimator_step="gradient", a1=1e-5, max_iter=50), sim.y, u)
    assert est.status == "max_iterations"


def test_estimate_rejects_bad_data(paper):
    with pytest.raises(ValueError, match=r"y must have shape \(101, 2\)"):
        sasc.estimate(paper, np.zeros((100, 2)), np.zeros(100))
    with pytest.raises(ValueError, match="y must be finite"):
        sasc.estimate(paper, np.full((101, 2), np.nan), np.zeros(100))


def test_dare_matches_scipy(paper):
    from scipy.linalg import solve_discrete_are

    A, B = paper.plant().jacobians(np.zeros(4), 0.0)
    r = 2 * paper.R
    P = solve_discrete_are(A, B, paper.Q, np.array([[r]]))
    K = np.linalg.solve(r + B.T @ P @ B, B.T @ P @ A).ravel()
    lqr = paper.lqr()
    assert lqr["converged"]
    np.testing.assert_allclose(lqr["P"], P, rtol=1e-8)
    np.testing.assert_allclose(lqr["K"], K, rtol=1e-8)


def test_bad_solve_arguments(paper):
    with pytest.raises(ValueError, match="noise must be"):
        sasc.solve(paper, noise="sometimes", rng=0)
    with pytest.raises(ValueError, match="unknown problem or settings field"):
        sasc.solve(paper, stepsize=1.0, rng=0)
    with pytest.raises(ValueError, match="a2 must be finite and > 0"):
        sasc.solve(paper, a2=-1.0, rng=0)
    with pytest.raises(ValueError, match="variant must be one of"):
        sasc.solve(paper, variant="closed", rng=0)
    with pytest.raises(TypeError, match="problem must be a sasc.Problem"):
        sasc.solve({"N": 100}, rng=0)


RESULT_ARRAYS = ("x_true", "x_hat", "x_bar", "y", "y_hat", "u", "v", "dH_du", "costate", "K")


def assert_all_finite(result):
    """Every array finite; the numbers too, except that without a completed iteration (the first
    one diverged) they are +inf: never NaN, never a zero that reads as a result."""
    for name in RESULT_ARRAYS:
        assert np.all(np.isfinite(getattr(result, name))), name
    history = {k: v for k, v in vars(result.history).items()}
    du = history.pop("du")
    assert du.size == 0 or (np.isinf(du[0]) and np.all(np.isfinite(du[1:])))  # du[0] is inf by definition
    for name, values in history.items():
        assert np.all(np.isfinite(values)), name
    for name in ("cost", "mse", "mse_true", "cost_mean", "cost_std"):
        value = getattr(result, name)
        if result.history.cost.size:
            assert np.isfinite(value), name
        else:
            assert result.status == "diverged" and value == np.inf, name
    if result.history.cost.size:
        assert result.cost == result.history.cost[-1]


@pytest.mark.parametrize("variant", ["stabilized", "open_loop"])
def test_v_is_the_control_parameter_of_the_returned_iterate(paper, variant):
    # v used to be one step ahead of u; open loop "diverged" returned u = 0 beside v of order 1e6.
    result = sasc.solve(paper, variant=variant, a2=1.0 if variant == "open_loop" else 0.5, max_iter=7, rng=0)
    np.testing.assert_array_equal(result.u, result.v - result.x_hat[:-1] @ result.K)
    assert_all_finite(result)


@pytest.mark.parametrize(
    "changes, where",
    [
        ({"step_rule": "gradient", "a2": 1e300}, "after the control step (46) the control parameter v exploded"),
        ({"R_eta": 1e300 * np.eye(2)}, "the measured output y exploded"),
        ({"x0": [1e11, 0.0, 0.0, 0.0]}, "the true state x_true exploded at k = 0"),
        ({"variant": "open_loop", "a2": 1.0}, "the true state x_true exploded"),
        ({"Q": 1e300 * np.eye(4)}, "the costate p exploded"),
    ],
)
def test_divergence_says_where_and_returns_no_nan(paper, changes, where):
    result = sasc.solve(paper.replace(**changes), max_iter=50, rng=0)
    assert result.status == "diverged" and not result.converged
    assert "diverged at iteration" in result.message and where in result.message, result.message
    assert_all_finite(result)


def test_estimate_is_deterministic(paper):
    u = np.sin(np.arange(paper.N) * 0.1)
    y = sasc.simulate(paper, u, rng=4).y
    problem = paper.replace(estimator_step="adam", a1=0.01, max_iter=40)
    a, b = sasc.estimate(problem, y, u), sasc.estimate(problem, y, u)
    np.testing.assert_array_equal(a.x_hat, b.x_hat)
    np.testing.assert_array_equal(a.dx, b.dx)
    assert a.mse == b.mse and a.iterations == b.iterations


def test_estimate_divergence_returns_the_last_whole_iterate(paper):
    u = np.zeros(paper.N)
    y = sasc.simulate(paper, u, rng=4).y
    est = sasc.estimate(paper.replace(estimator_step="gradient", a1=3e-5, eps=1e-14, max_iter=5000), y, u)
    assert est.status == "diverged" and "the state estimate x_hat exploded" in est.message, est.message
    assert np.all(np.isfinite(est.x_hat)) and np.all(np.isfinite(est.x_bar)) and np.isfinite(est.mse)
    model = paper.plant()
    np.testing.assert_array_equal(est.x_bar[1:], model.step(est.x_hat[:-1], u))  # one iterate, eq. (37)


@pytest.mark.parametrize("noise", [False, True])
def test_anderson_acceleration_keeps_the_fixed_point_and_cuts_the_passes(paper, noise):
    # The same answer as the plain SA steps of eq. (46), to the tolerance, in fewer iterations;
    # and where the plain steps diverge (R = 0.01, a2 = 0.5) the accelerated ones converge to the
    # optimum that the small plain gain a2 = 0.2 finds.
    plain = sasc.solve(paper, 0, noise=noise, anderson_depth=0)
    fast = sasc.solve(paper, 0, noise=noise)
    assert plain.status == fast.status == "converged"
    assert fast.iterations < plain.iterations
    np.testing.assert_allclose(fast.v, plain.v, atol=1e-7)
    assert abs(fast.cost - plain.cost) <= 1e-9 * plain.cost
    aggressive = paper.replace(R=0.01)
    assert sasc.solve(aggressive, 0, noise=noise, anderson_depth=0).status == "diverged"
    rescued = sasc.solve(aggressive, 0, noise=noise)
    slow = sasc.solve(aggressive, 0, noise=noise, anderson_depth=0, a2=0.2)
    assert rescued.status == slow.status == "converged"
    np.testing.assert_allclose(rescued.v, slow.v, atol=1e-6)


def test_history_records_the_anderson_mixing_and_old_files_still_load(paper, tmp_path):
    result = sasc.solve(paper, 0)
    mixing = result.history.mixing
    assert mixing.shape == (result.iterations,) and np.issubdtype(mixing.dtype, np.integer)
    assert mixing[0] == 0 and mixing.max() == paper.settings.anderson_depth
    fresh = sasc.solve(paper.replace(gain="spall", max_iter=20), 0, noise="fresh")
    assert np.all(fresh.history.mixing == 0)  # fresh noise: plain SA steps
    path = tmp_path / "r.npz"
    result.save(path)
    np.testing.assert_array_equal(sasc.Result.load(path).history.mixing, mixing)
    # A file saved before the field existed loads with plain steps recorded.
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k != "history_mixing"}
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    assert np.all(sasc.Result.load(old).history.mixing == 0)


# --- a diverged run's numbers, and the counting rule ---------------------------------------------

def cost_of_arrays(problem, result):
    """J of eqs. (33), (41), (42) recomputed from the returned arrays (x_bar and u)."""
    xb, u = result.x_bar, result.u
    stage = 0.5 * np.einsum("ki,ij,kj->", xb[:-1], problem.Q, xb[:-1]) + problem.R * u @ u
    return stage + 0.5 * xb[-1] @ problem.terminal_weight() @ xb[-1]


@pytest.mark.parametrize("variant", ["stabilized", "open_loop"])
def test_diverged_cost_is_the_shown_iterates_or_inf_never_zero(paper, variant):
    # A diverged run used to report cost 0.0 (and mse 0.0), below any converged run's cost.
    problem = paper.replace(x0=[1.0, 0.0, 0.0, 0.0])
    result = sasc.solve(problem, variant=variant, rng=0)
    assert result.status == "diverged"
    assert_all_finite(result)
    if variant == "stabilized":  # iteration 1 diverges: no finite iterate, so no cost
        assert result.history.cost.size == 0 and "the cost is inf" in result.message
        for name in ("cost", "mse", "mse_true", "cost_mean", "cost_std"):
            assert getattr(result, name) == np.inf, name
    else:  # the iterate of iteration 1 is shown, with its own cost
        assert result.history.cost.size >= 1
        assert result.cost == pytest.approx(cost_of_arrays(problem, result), rel=1e-12)
        assert result.cost > sasc.solve(problem.replace(x0=paper.x0), rng=0).cost
        assert result.mse > 0 and result.mse_true > 0 and result.cost_mean > 0


def test_paper_open_loop_cost_is_its_last_finite_iterate(paper):
    result = sasc.solve(paper, variant="open_loop", rng=0)
    assert result.status == "diverged"
    assert result.cost == result.history.cost[-1] == pytest.approx(cost_of_arrays(paper, result), rel=1e-12)


@pytest.mark.parametrize("changes", [{"x0": [1.0, 0.0, 0.0, 0.0]}, {"variant": "open_loop"},
                                     {"x0": [1.0, 0.0, 0.0, 0.0], "noise": "fresh"}])
def test_table_shows_the_status_not_a_cost_for_a_diverged_run(paper, changes):
    noise = changes.pop("noise", True)
    result = sasc.solve(paper.replace(**changes), noise=noise, rng=0)
    assert result.status == "diverged"
    row = result.table().splitlines()[3]
    assert row.startswith("SASC, sasc") and row.rstrip().endswith("diverged")
    cells = row.split()
    assert "- (diverged)" in row
    for text in ("0.0000", "inf", f"{result.cost:.4f}", f"{result.mse:.4e}", f"{result.mse_true:.4e}"):
        assert text not in cells, text
    assert "expected cost" not in result.table()  # no SA estimate of eq. (25) from a failure
    converged = sasc.solve(paper, rng=0).table().splitlines()[3]
    assert f"{sasc.solve(paper, rng=0).cost:.4f}" in converged.split() and "(diverged)" not in converged


@pytest.mark.parametrize(
    "changes, noise, status",
    [
        ({}, True, "converged"),
        ({"max_iter": 3}, True, "max_iterations"),
        ({"max_iter": 5}, "fresh", "max_iterations"),
        ({"variant": "open_loop"}, True, "diverged"),  # iteration 2: said "Iterations 1" beside it
        ({"x0": [1.0, 0.0, 0.0, 0.0]}, True, "diverged"),  # iteration 1
        ({"step_rule": "gradient", "a2": 1e300}, True, "diverged"),  # the control step of iteration 1
    ],
)
def test_iterations_is_the_iteration_the_message_names(paper, changes, noise, status):
    result = sasc.solve(paper.replace(**changes), noise=noise, rng=0)
    assert result.status == status, result.message
    assert stopped_in(result.message) == result.iterations
    completed = result.iterations - (status == "diverged")
    for name, values in vars(result.history).items():
        assert len(values) == completed, name
    assert f"  {result.iterations}  " in result.table().splitlines()[3]


@pytest.mark.parametrize(
    "changes, status",
    [
        ({}, "converged"),
        ({"estimator_step": "gradient", "a1": 1e-6, "max_iter": 4}, "max_iterations"),
        ({"estimator_step": "gradient", "a1": 3e-5, "eps": 1e-14, "max_iter": 5000}, "diverged"),
    ],
)
def test_estimate_counts_like_solve(paper, changes, status):
    u = np.zeros(paper.N)
    y = sasc.simulate(paper, u, rng=4).y
    est = sasc.estimate(paper.replace(**changes), y, u)
    assert est.status == status, est.message
    assert stopped_in(est.message) == est.iterations
    assert len(est.dx) == est.iterations - (status == "diverged")
