"""plot() on the results: the figures each returns, their panels, and that they draw the result's data."""

import subprocess
import sys

import numpy as np
import pytest

import sasc

SMALL = sasc.Problem.paper().replace(N=20)


def first_line(ax):
    return np.asarray(ax.get_lines()[0].get_ydata())


def test_result_plot_gives_figures_2_to_5_of_sasc_plot():
    r = sasc.solve(SMALL, rng=0, max_iter=5)
    figures = r.plot()
    assert len(figures) == 4
    output, states, control, stationary = figures
    assert [len(f.axes) for f in figures] == [4, 4, 1, 1]  # Figure 2: each output above its residual panel
    for i, ax in enumerate(output.axes[::2]):
        np.testing.assert_array_equal(ax.get_lines()[1].get_ydata(), r.y_hat[:, i])
        np.testing.assert_array_equal(first_line(ax), r.y[:, i])
    for i, ax in enumerate(states.axes):
        np.testing.assert_array_equal(first_line(ax), r.x_true[:, i])
        np.testing.assert_array_equal(ax.get_lines()[1].get_ydata(), r.x_hat[:, i])
    np.testing.assert_array_equal(first_line(control.axes[0]), r.u)
    np.testing.assert_array_equal(first_line(stationary.axes[0]), r.dH_du)
    np.testing.assert_array_equal(output.axes[0].get_lines()[0].get_xdata(), r.t)
    assert "Figure 3" in states.get_suptitle()
    single = r.plot("states")
    assert len(single.axes) == 4 and single.get_suptitle() == states.get_suptitle()
    assert len(r.plot("stationary", problem=SMALL).axes) == 2  # adds eq. (45) for the stabilized variant


def test_result_plot_of_a_users_model_draws_the_residuals_only_with_its_problem():
    # Without the problem the noise-free output h(x_true) of a user's model is unknown: no residual panels.
    A = np.array([[1.0, 0.1], [0.0, 1.0]])
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    problem = sasc.Problem(model=sasc.LinearModel(A, np.array([0.0, 0.1]), C), N=10, x0=np.ones(2), Q=np.eye(2),
                           R=0.1)
    r = sasc.solve(problem, rng=0, max_iter=5)
    assert len(r.plot("output").axes) == 2
    with_problem = r.plot("output", problem=problem)
    assert len(with_problem.axes) == 4
    noise = next(line for line in with_problem.axes[1].get_lines() if line.get_gid() == "measurement_noise")
    np.testing.assert_allclose(noise.get_ydata(), r.y[:, 0] - r.x_true[:, 0], atol=1e-15)  # y - C x_true, C = I


@pytest.mark.parametrize("which, error", [("fig2", ValueError), ("", ValueError), (2, TypeError), (None, TypeError)])
def test_plot_refuses_an_unknown_figure_naming_which(which, error):
    r = sasc.solve(SMALL, rng=0, max_iter=2)
    with pytest.raises(error, match="which must be 'all' or one of 'output', 'states', 'control', 'stationary'"):
        r.plot(which)
    with pytest.raises(error, match="which must be 'all' or one of 'trajectories', 'cost'"):
        sasc.ilqr(SMALL, max_iter=2).plot(which)


def test_ilqr_plot_draws_the_trajectory_and_the_cost_history():
    r = sasc.ilqr(SMALL)
    trajectory, cost = r.plot()
    assert len(trajectory.axes) == 5 and len(cost.axes) == 1
    for i in range(4):
        np.testing.assert_array_equal(first_line(trajectory.axes[i]), r.x[:, i])
    np.testing.assert_array_equal(first_line(trajectory.axes[4]), r.u)
    np.testing.assert_array_equal(first_line(cost.axes[0]), r.cost_history)
    assert cost.axes[0].get_yscale() == "log"
    # Without the problem: time steps and generic names; with it, seconds and the model's.
    assert trajectory.axes[0].get_xlabel() == "time step k" and trajectory.axes[0].get_ylabel() == "x[0]"
    np.testing.assert_array_equal(trajectory.axes[0].get_lines()[0].get_xdata(), np.arange(SMALL.N + 1))
    named = r.plot("trajectories", problem=SMALL)
    assert [ax.get_ylabel() for ax in named.axes] == ["theta [rad]", "theta_dot [rad/s]", "x [m]", "x_dot [m/s]",
                                                      "force [N]"]
    np.testing.assert_allclose(named.axes[0].get_lines()[0].get_xdata(), np.arange(SMALL.N + 1) * SMALL.tau)


def test_ilqr_plot_of_a_run_without_an_iterate_draws_no_cost():
    r = sasc.ilqr(SMALL, u_init=np.full(SMALL.N, 1e300))
    assert r.cost_history.size == 0
    (ax,) = r.plot("cost").axes
    assert not ax.get_lines() and "no iterate" in ax.texts[0].get_text()


def test_simulation_plot_draws_states_outputs_and_controls():
    u = np.linspace(-1.0, 1.0, SMALL.N)
    s = sasc.simulate(SMALL, u, rng=0)
    fig = s.plot(problem=SMALL)
    assert len(fig.axes) == 4 + 2 + 1
    for i in range(4):
        np.testing.assert_array_equal(first_line(fig.axes[i]), s.x[:, i])
    for i in range(2):
        np.testing.assert_array_equal(first_line(fig.axes[4 + i]), s.y[:, i])
    np.testing.assert_array_equal(first_line(fig.axes[6]), u)
    assert "seed 0" in fig.get_suptitle() and fig.axes[4].get_ylabel() == "y: theta [rad]"


def test_double_pendulum_figures_have_its_panels():
    dp = sasc.Problem.double_pendulum().replace(N=30)
    s = sasc.simulate(dp, rng=0)
    assert len(s.plot(problem=dp).axes) == 6 + 3 + 1
    mc = sasc.monte_carlo(dp, sasc.lqr(dp).policy(dp.N), 4, rng=0, progress=False)
    assert len(mc.plot("trajectories", problem=dp).axes) == 6 + 1


def test_monte_carlo_plot_draws_the_costs_and_the_mean_trajectories():
    r = sasc.solve(SMALL, rng=0)
    mc = sasc.monte_carlo(SMALL, r, 64, rng=0, progress=False)
    cost, trajectories = mc.plot(problem=SMALL)
    (ax,) = cost.axes
    assert sum(p.get_height() for p in ax.patches) == mc.finite.sum() == 64
    np.testing.assert_allclose(ax.get_lines()[0].get_xdata(), [mc.mean_finite] * 2)
    assert "SA estimator" in cost.get_suptitle()
    assert len(trajectories.axes) == 4 + 1
    for i in range(4):
        np.testing.assert_array_equal(first_line(trajectories.axes[i]), mc.x_mean[:, i])
    np.testing.assert_array_equal(first_line(trajectories.axes[4]), mc.u_mean)
    assert len(mc.plot("cost").axes) == 1


def test_monte_carlo_plot_of_blown_up_episodes_says_so():
    lqr = sasc.lqr(SMALL)
    mc = sasc.monte_carlo(SMALL, sasc.Policy.feedback("bad", np.zeros(SMALL.N), -50 * lqr.K), 8, rng=0,
                          estimator="ekf", progress=False)
    assert mc.nonfinite_rate == 1.0
    fig = mc.plot("cost")
    (ax,) = fig.axes
    assert not ax.patches and "8 of 8 episodes blew up" in ax.get_title() and "EKF" in fig.get_suptitle()


def test_sasc_imports_matplotlib_only_to_draw():
    code = ("import sys, sasc\n"
            "r = sasc.solve(sasc.Problem.paper(), rng=0); repr(r); r._repr_html_()\n"
            "assert 'matplotlib' not in sys.modules\n"
            "r.plot('control')\n"
            "assert 'matplotlib' in sys.modules and 'matplotlib.pyplot' not in sys.modules\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
