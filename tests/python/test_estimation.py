"""The state estimate inside SASC: the boundary condition xhat(0) = x0_bar of eq. (40), the
estimation error reported in every Result, and the EKF as the loop's estimator."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import sasc

C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])  # h(x) = (theta, x_cart), eq. (22)


def rmse(result):
    """Independent of the core: RMS of x_hat - x_true over k = 0..N, per component."""
    return np.sqrt(np.mean((result.x_hat - result.x_true) ** 2, axis=0))


def map_estimate(problem, prior, y):
    """The minimiser of J_sse (eq. 29) in closed form: (M0^-1 + C'R^-1 C)^-1 (M0^-1 xbar + C'R^-1 y)."""
    M0inv, Rinv = np.linalg.inv(problem.M0), np.linalg.inv(problem.R_eta)
    return np.linalg.solve(M0inv + C.T @ Rinv @ C, M0inv @ prior + C.T @ Rinv @ y)


def numpy_ekf(problem, y, u, *, start_at_prior):
    """A textbook EKF in numpy on the problem's model; start_at_prior: xhat(0) = x0_bar, P(0) = M0."""
    model = problem.plant()
    Qp, R = problem.G @ problem.Q_w @ problem.G.T, problem.R_eta
    x, P = problem.x0.copy(), problem.M0.copy()

    def update(x, P, yk):
        L = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        I_LC = np.eye(4) - L @ C
        return x + L @ (yk - C @ x), I_LC @ P @ I_LC.T + L @ R @ L.T

    if not start_at_prior:
        x, P = update(x, P, y[0])
    out = [x]
    for k in range(len(u)):
        A, _ = model.jacobians(x, u[k])
        x, P = model.step(x, u[k]), A @ P @ A.T + Qp
        x, P = update(x, P, y[k + 1])
        out.append(x)
    return np.array(out)


# --- eq. (40): xhat(0) = x0_bar ---------------------------------------------------------------------

CASES = [dict(variant=v, noise=n, estimator=e) for v in ("stabilized", "open_loop")
         for n in ("common", "fresh", "none") for e in sasc.problem.ESTIMATORS]


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(c.values()))
@pytest.mark.parametrize("random_x0", [False, True])
def test_default_initial_estimate_is_the_prior_mean_bit_for_bit(paper, case, random_x0):
    case = dict(case)
    noise = case.pop("noise")
    # With the paper's M0 = 0.2 I a drawn x(0) often falls within the first iteration: draw closer.
    problem = paper.replace(M0=1e-3 * np.eye(4)) if random_x0 else paper
    result = sasc.solve(problem, 0, noise=noise, random_x0=random_x0, max_iter=5, **case)
    assert problem.settings.initial_estimate == "prior" and result.initial_estimate == "prior"
    assert result.history.cost.size >= 1 or case["variant"] == "open_loop"
    assert result.x_hat[0].tobytes() == paper.x0.tobytes()
    if result.history.cost.size:
        assert result.x_bar[0].tobytes() == paper.x0.tobytes()
    if random_x0 and noise != "none" and result.history.cost.size:  # x(0) is drawn, xhat(0) is still the mean
        assert not np.array_equal(result.x_true[0], paper.x0)


@pytest.mark.parametrize("noise", ["common", "fresh"])
def test_measured_initial_estimate_is_the_minimiser_of_j_sse_at_k0(paper, noise):
    # Newton step with a1 = 1: xhat(0) lands on the minimiser of eq. (29) with prior x0_bar and y(0).
    result = sasc.solve(paper, 0, noise=noise, initial_estimate="measured", max_iter=3)
    np.testing.assert_allclose(result.x_hat[0], map_estimate(paper, paper.x0, result.y[0]), rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(result.x_hat[0] - paper.x0)) > 1e-3  # y(0) moved it


@pytest.mark.parametrize("initial", ["prior", "measured"])
def test_converged_sa_estimates_minimise_j_sse_from_k1_and_k0_follows_the_option(paper, initial):
    result = sasc.solve(paper, 0, initial_estimate=initial)
    assert result.converged
    first = 1 if initial == "prior" else 0
    expect = np.array([map_estimate(paper, result.x_bar[k], result.y[k]) for k in range(first, paper.N + 1)])
    np.testing.assert_allclose(result.x_hat[first:], expect, rtol=1e-9, atol=1e-12)
    # The state sweep of eq. (37) from that estimate.
    model = paper.plant()
    np.testing.assert_allclose(result.x_bar[1:], [model.step(result.x_hat[k], result.u[k]) for k in range(paper.N)],
                               rtol=1e-12, atol=1e-14)


def test_initial_estimate_changes_only_what_it_should(paper):
    prior = sasc.solve(paper, 0)
    measured = sasc.solve(paper, 0, initial_estimate="measured")
    assert np.array_equal(prior.x_true[0], measured.x_true[0]) and np.array_equal(prior.y, prior.y)
    assert not np.array_equal(prior.x_hat[0], measured.x_hat[0])
    assert prior.cost != measured.cost


@pytest.mark.parametrize("name, value, error", [
    ("initial_estimate", "posterior", ValueError), ("initial_estimate", 1, ValueError),
    ("estimator", "kalman", ValueError), ("estimator", None, ValueError)])
def test_bad_choices_are_refused_by_name(paper, name, value, error):
    with pytest.raises(error, match=f"{name} must be one of"):
        paper.replace(**{name: value})
    with pytest.raises(error, match=f"{name} must be one of"):
        sasc.solve(paper, **{name: value})


def test_choices_are_the_cores(paper):
    assert sasc.problem.ESTIMATORS == ("sa", "ekf") == tuple(sasc._core.STATE_ESTIMATORS)
    assert sasc.problem.INITIAL_ESTIMATES == ("prior", "measured")
    assert (paper.settings.estimator, paper.settings.initial_estimate) == ("sa", "prior")


def test_settings_round_trip_through_toml(paper, tmp_path):
    p = paper.replace(estimator="ekf", initial_estimate="measured")
    p.to_toml(tmp_path / "p.toml")
    back = sasc.Problem.from_toml(tmp_path / "p.toml")
    assert (back.settings.estimator, back.settings.initial_estimate) == ("ekf", "measured")
    (tmp_path / "bad.toml").write_text('[settings]\nestimator = "kf"\n')
    with pytest.raises(ValueError, match="estimator must be one of"):
        sasc.Problem.from_toml(tmp_path / "bad.toml")


# --- the estimation error in every Result ----------------------------------------------------------

@pytest.mark.parametrize("changes", [{}, {"noise": "none"}, {"estimator": "ekf"}, {"variant": "open_loop"},
                                     {"noise": "fresh", "max_iter": 7}, {"integrator": "rk4"}])
def test_est_rmse_is_the_rms_of_the_estimation_error(paper, changes):
    changes = dict(changes)
    noise = changes.pop("noise", True)
    result = sasc.solve(paper.replace(**changes), 0, noise=noise)
    assert result.est_rmse.shape == (4,) and result.est_rmse.dtype == np.float64
    np.testing.assert_allclose(result.est_rmse, rmse(result), rtol=1e-12, atol=1e-300)
    assert result.est_rmse_total == pytest.approx(np.sqrt(np.mean((result.x_hat - result.x_true) ** 2)), rel=1e-12)


def test_est_rmse_is_inf_without_an_iterate(paper):
    result = sasc.solve(paper.replace(x0=[1.0, 0.0, 0.0, 0.0]), rng=0)  # diverges at iteration 1
    assert result.status == "diverged" and result.history.cost.size == 0
    assert np.all(result.est_rmse == np.inf) and result.est_rmse_total == np.inf


def test_table_shows_the_estimation_error(paper):
    result = sasc.solve(paper.replace(integrator="rk4"), rng=0)
    text = result.table()
    header, _, _, ours = text.splitlines()[:4]
    assert "RMSE (x)" in header and f"{result.est_rmse_total:.4e}" in ours.split()
    assert f"theta_dot {result.est_rmse[1]:.3e} rad/s" in text and "(sa, x_hat(0) prior)" in text
    diverged = sasc.solve(paper, variant="open_loop", rng=0).table()
    assert "RMSE against x_true" not in diverged and f"{np.inf:.4e}" not in diverged


def test_sasc_run_prints_the_estimation_error(tmp_path):
    out = subprocess.run([sys.executable, "-m", "sasc.cli", "run", "--out", str(tmp_path), "--no-figures"],
                         capture_output=True, text=True, check=True).stdout
    assert "RMSE (x)" in out and "RMSE against x_true: theta" in out


def test_result_files_keep_and_check_the_estimation_fields(paper, tmp_path):
    result = sasc.solve(paper, 0, estimator="ekf", max_iter=4)
    result.save(tmp_path / "r.npz")
    back = sasc.Result.load(tmp_path / "r.npz")
    assert back.est_rmse.tobytes() == result.est_rmse.tobytes() and back.est_rmse_total == result.est_rmse_total
    assert (back.estimator, back.initial_estimate) == ("ekf", "prior")

    def rewrite(name, summary=None, **arrays):
        with np.load(tmp_path / "r.npz") as data:
            content = {k: data[k] for k in data.files}
        fields = json.loads(str(content["summary"]))
        for k, v in (summary or {}).items():
            if v is None:
                fields.pop(k)
            else:
                fields[k] = v
        content["summary"] = np.array(json.dumps(fields))
        for k, v in arrays.items():
            if v is None:
                content.pop(k)
            else:
                content[k] = v
        np.savez(tmp_path / name, **content)
        return tmp_path / name

    bad = [
        (rewrite("a.npz", est_rmse=result.est_rmse * 1.01), "est_rmse .* is not the RMS of x_hat - x_true"),
        (rewrite("b.npz", summary={"est_rmse_total": result.est_rmse_total * 2}), "est_rmse_total .* is not sqrt"),
        (rewrite("c.npz", est_rmse=np.full(4, np.inf), summary={"est_rmse_total": math.inf}),
         "est_rmse_total is \\+inf but the status is 'max_iterations'"),
        (rewrite("d.npz", est_rmse=result.est_rmse[:3]), "est_rmse must have shape \\(4,\\)"),
        (rewrite("e.npz", est_rmse=result.est_rmse.astype(np.float32)), "est_rmse must be an array of float64"),
        (rewrite("f.npz", summary={"estimator": "kalman"}), "estimator must be one of 'sa', 'ekf'"),
        (rewrite("g.npz", summary={"initial_estimate": None}), "summary key\\(s\\) missing: initial_estimate"),
        (rewrite("h.npz", est_rmse=None), "array\\(s\\) missing: est_rmse"),
        (rewrite("i.npz", summary={"est_rmse_total": -1.0}), "est_rmse_total must be >= 0"),
    ]
    for path, pattern in bad:
        with pytest.raises(ValueError, match=pattern):
            sasc.Result.load(path)


def test_files_saved_before_the_estimation_fields_still_load(paper, tmp_path):
    # Such runs used the SA estimator with x_hat(0) estimated from y(0); their error comes from the arrays.
    result = sasc.solve(paper, 0, initial_estimate="measured", max_iter=4)
    result.save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as data:
        content = {k: data[k] for k in data.files if k != "est_rmse"}
    fields = json.loads(str(content["summary"]))
    for k in ("est_rmse_total", "estimator", "initial_estimate"):
        fields.pop(k)
    content["summary"] = np.array(json.dumps(fields))
    np.savez(tmp_path / "old.npz", **content)
    back = sasc.Result.load(tmp_path / "old.npz")
    assert (back.estimator, back.initial_estimate) == ("sa", "measured")
    np.testing.assert_allclose(back.est_rmse, rmse(result), rtol=1e-12)
    assert back.est_rmse_total == pytest.approx(result.est_rmse_total, rel=1e-12)


# --- the EKF inside the loop -----------------------------------------------------------------------

@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("initial", ["prior", "measured"])
def test_noise_free_ekf_estimate_is_the_true_state(paper, integrator, initial):
    result = sasc.solve(paper.replace(integrator=integrator), noise="none", estimator="ekf", initial_estimate=initial,
                        rng=0)
    assert result.converged
    np.testing.assert_allclose(result.x_hat, result.x_true, rtol=0, atol=1e-8)
    # and the optimum is iLQR's, as with the SA estimator
    assert result.cost == pytest.approx(sasc.ilqr(paper.replace(integrator=integrator)).cost, rel=1e-6)


def test_ekf_inside_sasc_equals_sasc_ekf_on_the_same_data(paper):
    # sasc.ekf updates with y(0): the loop's "measured" start. An independent path through the core.
    result = sasc.solve(paper, 0, estimator="ekf", initial_estimate="measured")
    assert result.converged
    alone = sasc.ekf(paper, result.y, result.u)
    np.testing.assert_allclose(result.x_hat, alone.x_hat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.x_bar, alone.x_bar, rtol=0, atol=1e-12)


@pytest.mark.parametrize("initial", ["prior", "measured"])
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_ekf_inside_sasc_equals_a_numpy_ekf(paper, initial, integrator):
    problem = paper.replace(integrator=integrator, G=np.diag([0.5, 1.0, 0.5, 2.0]))
    result = sasc.solve(problem, 0, estimator="ekf", initial_estimate=initial)
    assert result.converged
    ref = numpy_ekf(problem, result.y, result.u, start_at_prior=initial == "prior")
    np.testing.assert_allclose(result.x_hat, ref, rtol=1e-9, atol=1e-11)


def test_ekf_corrects_the_velocities_the_sa_estimator_dead_reckons(paper):
    rk4 = paper.replace(integrator="rk4")
    sa, ekf = sasc.solve(rk4, 0), sasc.solve(rk4, 0, estimator="ekf")
    assert sa.converged and ekf.converged
    # The SA estimate of theta_dot drifts (its RMSE is of order 1 rad/s); the EKF's stays near the noise.
    assert rmse(ekf)[1] < 0.1 * rmse(sa)[1] and rmse(ekf)[3] < 0.3 * rmse(sa)[3]
    assert rmse(sa)[1] > 0.5
    # Positions are measured: both estimators get them to the order of sqrt(R_eta) ~ 3e-3.
    assert np.all(rmse(ekf)[[0, 2]] < 1e-2) and np.all(rmse(sa)[[0, 2]] < 1e-2)


def test_ekf_in_the_loop_is_deterministic(paper):
    a = sasc.solve(paper, 5, estimator="ekf")
    b = sasc.solve(paper, 5, estimator="ekf")
    for f in dataclasses.fields(a):
        if isinstance(getattr(a, f.name), np.ndarray):
            assert getattr(a, f.name).tobytes() == getattr(b, f.name).tobytes(), f.name
    assert a.cost == b.cost and a.iterations == b.iterations
    assert sasc.solve(paper, 6, estimator="ekf").cost != a.cost
