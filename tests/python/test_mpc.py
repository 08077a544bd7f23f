"""Receding-horizon control (sasc.mpc) in the Monte Carlo runner: its checks, what its episodes must
satisfy whatever the noise (the bounds, the optimum as a floor), determinism, and the command line.

The controller itself is tested in tests/cpp/test_mpc.cpp (its first control against a full solve,
warm against cold starts, allocation-free steps)."""

import numpy as np
import pytest

import sasc
from sasc.cli import main


@pytest.fixture(scope="module")
def paper():
    return sasc.Problem.paper()


def test_mpc_returns_a_policy_with_the_choices(paper):
    c = sasc.mpc(paper, horizon=20, solver="ddp", warm_start=False)
    assert (c.horizon, c.solver, c.warm_start) == (20, "ddp", False)
    assert "DDP" in c.name and "20" in c.name
    assert sasc.mpc(paper).horizon == sasc.mpc.__defaults__[0]


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(horizon=0), ValueError, "horizon"),
    (dict(horizon=2.5), TypeError, "horizon"),
    (dict(solver="ipopt"), ValueError, "solver must be one of 'sasc', 'ddp'"),
    (dict(warm_start="yes"), TypeError, "warm_start"),
    (dict(max_iter=0), ValueError, "max_iter"),
])
def test_bad_mpc_settings_are_refused_naming_them(paper, kwargs, error, match):
    with pytest.raises(error, match=match):
        sasc.mpc(paper, **kwargs)


@pytest.mark.parametrize("solver", ["sasc", "ddp"])
def test_noise_free_mpc_costs_at_least_the_optimum_and_not_much_more(paper, solver):
    # The noise-free optimum over all force sequences is a floor for any controller's episode cost
    # (both are J of eq. 33 with S = P on the same plant from the same x0); a horizon-N controller
    # with the LQR cost-to-go as terminal weight re-plans nearly the same sequence, so it lands
    # close above it.
    optimum = sasc.ilqr(paper).cost
    mc = sasc.monte_carlo(paper, sasc.mpc(paper, horizon=paper.N, solver=solver), 1, noise=False, threads=1,
                          progress=False, rng=0)
    assert mc.cost[0] >= optimum - 1e-9 * optimum
    assert mc.cost[0] <= optimum * 1.01
    assert mc.mpc_solves == paper.N and mc.mpc_fallbacks == 0


def test_mpc_episodes_keep_the_force_limit(paper):
    p = paper.replace(u_min=-6.0, u_max=6.0)
    for solver in ("sasc", "ddp"):
        mc = sasc.monte_carlo(p, sasc.mpc(p, solver=solver), 1, rng=3, threads=1, progress=False)
        assert np.all(np.abs(mc.u_mean) <= 6.0 + 1e-12)  # one episode: its own controls
        assert np.max(np.abs(mc.u_mean)) == pytest.approx(6.0)  # the limit binds
        assert not mc.fell[0]


def test_the_state_violation_of_each_episode_is_reported(paper):
    # The LQR law from x0 backs the cart up beyond -1.05 m: a track bound there is crossed.
    p = paper.replace(x_min=[-np.inf, -np.inf, -1.05, -np.inf])
    mc = sasc.monte_carlo(p, sasc.lqr(p), 4, rng=0, threads=1, progress=False)
    x_cart_min = mc.x_mean[:, 2].min()
    assert x_cart_min < -1.05
    assert np.all(mc.state_violation > 0)
    free = sasc.monte_carlo(paper, sasc.lqr(paper), 4, rng=0, threads=1, progress=False)
    assert np.all(free.state_violation == 0)


def test_mpc_monte_carlo_is_the_same_on_one_and_two_threads(paper):
    c = sasc.mpc(paper, horizon=15)
    one = sasc.monte_carlo(paper, c, 64 + 5, rng=7, threads=1, progress=False)
    two = sasc.monte_carlo(paper, c, 64 + 5, rng=7, threads=2, progress=False)
    np.testing.assert_array_equal(one.cost, two.cost)
    np.testing.assert_array_equal(one.x_mean, two.x_mean)
    assert (one.mpc_iterations, one.mpc_fallbacks) == (two.mpc_iterations, two.mpc_fallbacks)


def test_sasc_run_mpc_reports_the_closed_loop_episode(tmp_path, capsys):
    assert main(["run", "--out", str(tmp_path), "--mpc", "--horizon", "20", "--u-max", "8", "--u-min=-8"]) == 0
    out = capsys.readouterr().out
    assert "MPC (SASC inside, H = 20)" in out and "us per control step" in out
    assert (tmp_path / "mpc_closed_loop.png").stat().st_size > 10_000


def test_sasc_compare_mpc_on_a_scenario(tmp_path, capsys):
    assert main(["compare", "--mpc", "--episodes", "20", "--horizon", "15", "--scenario", "force_limit", "--out",
                 str(tmp_path), "--threads", "1"]) == 0
    out = capsys.readouterr().out
    assert "MPC (SASC inside, H = 15)" in out and "MPC (DDP inside, H = 15)" in out
    assert "force in [-6, 6]" in out
    assert (tmp_path / "compare.txt").exists() and (tmp_path / "force_limit" / "compare_costs.png").exists()


def test_the_scenarios_are_the_named_ones():
    from sasc.compare import FORCE_LIMIT, SCENARIOS, scenarios

    chosen = scenarios()
    assert tuple(chosen) == SCENARIOS
    assert chosen["paper"][0] == sasc.Problem.paper() and not chosen["paper"][1]
    np.testing.assert_array_equal(chosen["force_limit"][0].u_max, [FORCE_LIMIT])
    np.testing.assert_array_equal(chosen["noisy"][0].Q_w, 10 * sasc.Problem.paper().Q_w)
    assert chosen["noisy"][1]


# The controller in a loop of the user's own (MpcPolicy.controller): one call per step.

def _closed_loop(problem, controller, x_of=lambda x: x):
    """The noise-free plant under u(k) = controller(x(k)): the controls (N,) and the final state."""
    plant, x, us = problem.plant(), np.asarray(problem.x0, float), []
    for _ in range(problem.N):
        us.append(controller(x_of(x)))
        x = plant.step(x, us[-1])
    return np.array(us), x


@pytest.mark.parametrize("solver", ["ddp", "sasc"])
def test_controller_first_control_is_that_of_the_horizon_problem_solved_whole(paper, solver):
    # A cold first call solves the H-step problem from x0 with S = P (the Problem's default S is the
    # Riccati solution too): its control is the first of that problem's optimum, solved by iLQR.
    H = 30
    c = sasc.mpc(paper, horizon=H, solver=solver, warm_start=False).controller(paper)
    reference = sasc.ilqr(paper.replace(N=H))
    assert reference.status == "converged"
    assert c(paper.x0) == pytest.approx(reference.u[0], abs=1e-6)
    assert (c.solves, c.fallbacks, c.last_status) == (1, 0, "converged")


@pytest.mark.parametrize("solver", ["ddp", "sasc"])
def test_controller_in_a_noise_free_loop_costs_at_least_the_optimum_and_not_much_more(paper, solver):
    c = sasc.mpc(paper, horizon=30, solver=solver).controller(paper)
    u, x_end = _closed_loop(paper, c)
    cost, _ = sasc.cost_and_gradient(paper.replace(variant="open_loop"), u)   # J of eq. (33) of this u
    optimum = sasc.ilqr(paper).cost
    assert optimum <= cost <= 1.01 * optimum
    assert np.abs(x_end).max() < 1e-3 and c.solves == paper.N and c.fallbacks == 0


def test_controller_keeps_the_force_limit_and_reset_forgets_the_warm_start(paper):
    bounded = paper.replace(u_min=-6.0, u_max=6.0)
    policy = sasc.mpc(bounded, horizon=30, solver="ddp")
    c = policy.controller(bounded)
    u, _ = _closed_loop(bounded, c)
    assert np.abs(u).max() <= 6.0 and np.isclose(np.abs(u).max(), 6.0)   # the limit binds and holds
    c.reset()
    assert c(bounded.x0) == policy.controller(bounded)(bounded.x0)   # as a fresh controller, bit for bit


def test_controller_errors_name_the_parameter(paper):
    c = sasc.mpc(paper).controller(paper)
    with pytest.raises(ValueError, match=r"x_hat must be a state estimate of shape \(4,\)"):
        c(np.zeros(3))
    with pytest.raises(TypeError, match="policy must be a sasc.MpcPolicy"):
        sasc.MpcController(paper, "ddp")
    with pytest.raises(TypeError, match="problem must be a sasc.Problem"):
        sasc.mpc(paper).controller("paper")
    with pytest.raises(ValueError, match="x_hat must be finite"):
        c(np.array([0.1, np.nan, 0.0, 0.0]))
    assert c.solves == 0 and "solves 0" in repr(c) and len(repr(c).splitlines()) <= 3


def test_a_finite_estimate_near_the_largest_double_gives_a_control_within_the_bounds(paper):
    # Issue 22: NaN or inf for x_hat near 1e308, even with control bounds (NaN passes the clamp).
    bounded = paper.replace(u_min=-6.0, u_max=6.0)
    for solver in ("sasc", "ddp"):
        c = sasc.mpc(bounded, horizon=10, solver=solver).controller(bounded)
        for x in ([1e308, 0, 0, 0], [0, -1e308, 1e308, 0], [1e300, 1e300, 1e300, 1e300]):
            u = c(np.array(x, dtype=float))
            assert np.isfinite(u) and -6.0 <= u <= 6.0, (solver, x, u)
        assert c.fallbacks == 3 and c.last_fallback
    free = sasc.mpc(paper, horizon=10).controller(paper)
    with pytest.raises(ValueError, match="x_hat: the control law overflows for this estimate"):
        free(np.array([1e308, 0.0, 0.0, 0.0]))
