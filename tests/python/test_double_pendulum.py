"""The second built-in plant through the Python API: the double inverted pendulum on a cart.

Its physics (Jacobians against differences, energy, poles) is tested in C++
(tests/cpp/test_double_pendulum.cpp); here the solvers agree on its optimum and every entry point
takes it like the cart-pole.
"""

import dataclasses

import numpy as np
import pytest

import sasc


@pytest.fixture(scope="module")
def dp():
    return sasc.Problem.double_pendulum()


def test_the_example_problem_is_what_its_docstring_says(dp):
    assert isinstance(dp.model, sasc.DoublePendulumCart)
    assert (dp.model.nx, dp.model.nu, dp.model.ny) == (6, 1, 3)
    assert dp.N == 300 and dp.model.tau == 0.01 and dp.sampling_time == 0.01
    np.testing.assert_array_equal(dp.x0, [-0.5, 0.05, -0.05, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(dp.M0, 0.2 * np.eye(6))
    np.testing.assert_array_equal(dp.R_eta, 1e-5 * np.eye(3))


def test_sasc_and_ilqr_reach_the_same_optimum(dp):
    sa = sasc.solve(dp, noise="none", rng=0)
    il = sasc.ilqr(dp, max_iter=500)
    assert sa.status == "converged" and il.status == "converged", (sa.message, il.message)
    assert sa.cost == pytest.approx(il.cost, rel=1e-9)
    np.testing.assert_allclose(sa.u, il.u, atol=1e-6 * np.abs(il.u).max())
    # The optimum ends upright over the origin: the terminal state is small against x0.
    assert np.abs(il.x[-1]).max() < 0.05 * np.abs(dp.x0).max()


def test_the_optimum_is_stationary_by_differences_of_the_cost(dp):
    # dJ/dv from the costate sweep against central differences of J at a few entries.
    v = np.linspace(-0.5, 0.5, dp.N)
    J, g = sasc.cost_and_gradient(dp, v)
    for k in (0, 50, 299):
        e = np.zeros(dp.N)
        e[k] = 1e-5
        fd = (sasc.cost_and_gradient(dp, v + e)[0] - sasc.cost_and_gradient(dp, v - e)[0]) / 2e-5
        assert g[k] == pytest.approx(fd, rel=1e-6, abs=1e-6 * abs(J))


def test_with_noise_sasc_converges_and_the_estimate_tracks_the_true_state(dp):
    r = sasc.solve(dp, rng=1)
    assert r.status == "converged", r.message
    assert r.x_hat.shape == (dp.N + 1, 6) and r.y.shape == (dp.N + 1, 3) and r.u.shape == (dp.N,)
    assert r.model == "double_pendulum"
    assert r.est_rmse_total < 0.05
    assert "theta1" in r.table()


def test_monte_carlo_simulate_estimate_and_ekf_take_it(dp):
    r = sasc.solve(dp, rng=1)
    mc = sasc.monte_carlo(dp, r, episodes=200, rng=2, threads=2)
    assert mc.x_mean.shape == (dp.N + 1, 6) and np.isfinite(mc.mean_finite)
    lqr = sasc.monte_carlo(dp, sasc.lqr(dp), episodes=200, rng=2, threads=1)
    assert lqr.fall_rate == 0.0
    sim = sasc.simulate(dp, r.u, rng=3)
    assert sim.x.shape == (dp.N + 1, 6) and sim.y.shape == (dp.N + 1, 3)
    for est in (sasc.estimate(dp, sim.y, r.u), sasc.ekf(dp, sim.y, r.u)):
        assert est.x_hat.shape == (dp.N + 1, 6)
        np.testing.assert_allclose(est.y_hat, est.x_hat[:, :3])  # h(x) = (x_cart, theta1, theta2)


def test_toml_and_result_files_keep_the_model(dp, tmp_path):
    dp.to_toml(tmp_path / "dp.toml")
    back = sasc.Problem.from_toml(tmp_path / "dp.toml")
    assert back == dp and isinstance(back.model, sasc.DoublePendulumCart)
    r = sasc.solve(dp, noise="none", max_iter=5, rng=0)
    r.save(tmp_path / "r.npz")
    loaded = sasc.Result.load(tmp_path / "r.npz")
    assert loaded.model == "double_pendulum"
    np.testing.assert_array_equal(loaded.x_hat, r.x_hat)


def test_figures_show_every_state_and_output(dp, tmp_path):
    pytest.importorskip("matplotlib")
    from sasc import plot

    r = sasc.solve(dp, noise="none", max_iter=5, rng=0)
    assert len([a for a in plot.figure_states(r).axes if a.get_visible()]) == 6
    outputs = [a.get_ylabel() for a in plot.figure_output(r).axes if a.get_visible()]
    assert outputs == ["y1 = x [m]", "y1 residual [m]", "y2 = theta1 [rad]", "y2 residual [rad]", "y3 = theta2 [rad]",
                       "y3 residual [rad]"]  # each output with its residual panel
    assert len(plot.save_figures(r, tmp_path, problem=dp)) == 4


def test_the_cart_poles_fields_are_refused_beside_another_model(dp):
    with pytest.raises(ValueError, match=r"^M: the cart-pole's parameters, but the model is 'double_pendulum'"):
        dataclasses.replace(dp, M=1.0)
    with pytest.raises(ValueError, match=r"^x0 is required with model='double_pendulum'"):
        sasc.Problem(model=sasc.DoublePendulumCart(), Q=np.eye(6))
    with pytest.raises(ValueError, match=r"^x0 must have shape \(6,\)"):
        sasc.Problem(model=sasc.DoublePendulumCart(), x0=np.zeros(4), Q=np.eye(6))


def test_ddp_needs_second_derivatives_the_double_pendulum_does_not_have(dp):
    with pytest.raises(ValueError, match="second_order: .*double_pendulum model does not provide"):
        sasc.ilqr(dp, second_order=True)


def test_the_built_in_models_and_their_problems_pickle(dp):
    import pickle

    for model in (sasc.CartPole(M=0.7, integrator="rk4"), sasc.DoublePendulumCart(m2=0.25, integrator="rk4")):
        back = pickle.loads(pickle.dumps(model))
        assert type(back) is type(model) and repr(back) == repr(model)
        x = np.linspace(0.1, 0.4, model.nx)
        np.testing.assert_array_equal(back.step(x, 0.3), model.step(x, 0.3))
    assert pickle.loads(pickle.dumps(dp)) == dp
