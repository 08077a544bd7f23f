"""Figures 2-5: each axis says what it plots, for both variants; eq. (45) recomputed in Python."""

import dataclasses
import os

import numpy as np
import pytest

import sasc
from sasc import plot
from sasc.plot import (CONVERGENCE_FIGURE, FIGURES, GRADIENT_UNIT, figure_control, figure_convergence, figure_output,
                       figure_states, figure_stationary, hamiltonian_gradient, save_figures)


def solved(variant, **changes):
    problem = sasc.Problem.paper().replace(N=30, variant=variant, **changes)
    return problem, sasc.solve(problem, rng=0)


def ydata(ax):
    (line,) = ax.get_lines()[:1]
    return np.asarray(line.get_ydata())


@pytest.mark.parametrize("variant", ["stabilized", "open_loop"])
def test_figures_2_to_4_label_what_they_plot(variant):
    _, r = solved(variant, max_iter=5)
    out = figure_output(r)
    assert [ax.get_ylabel() for ax in out.axes] == ["y1 = theta [rad]", "y1 residual [rad]", "y2 = x [m]",
                                                     "y2 residual [m]"]
    np.testing.assert_array_equal(np.asarray(out.axes[0].get_lines()[1].get_ydata()), r.y_hat[:, 0])
    states = figure_states(r)
    assert [ax.get_ylabel() for ax in states.axes] == ["x1 = theta [rad]", "x2 = theta_dot [rad/s]", "x3 = x [m]",
                                                        "x4 = x_dot [m/s]"]
    (ax,) = figure_control(r).axes
    assert ax.get_ylabel() == "u [N]"
    np.testing.assert_array_equal(ydata(ax), r.u)
    assert "time k * tau [s]" in {a.get_xlabel() for a in out.axes}


def test_figure_5_open_loop_is_dH_du_of_eq_45():
    problem, r = solved("open_loop", max_iter=5)
    for fig in (figure_stationary(r), figure_stationary(r, problem)):
        (ax,) = fig.axes
        assert ax.get_ylabel() == f"dH/du {GRADIENT_UNIT}" == "dH/du [cost per N of force]"
        assert "eq. (45)" in ax.get_legend().get_texts()[0].get_text()
        np.testing.assert_array_equal(ydata(ax), r.dH_du)


def test_figure_5_stabilized_is_dJ_dv_and_adds_eq_45_given_the_problem():
    problem, r = solved("stabilized", max_iter=5)
    (ax,) = figure_stationary(r).axes
    assert ax.get_ylabel() == "dJ/dv [cost per N of force]"
    np.testing.assert_array_equal(ydata(ax), r.dH_du)
    top, bottom = figure_stationary(r, problem).axes
    assert (top.get_ylabel(), bottom.get_ylabel()) == ("dJ/dv [cost per N of force]", "dH/du [cost per N of force]")
    np.testing.assert_array_equal(ydata(top), r.dH_du)
    np.testing.assert_array_equal(ydata(bottom), hamiltonian_gradient(r, problem))
    assert "dH/du" not in top.get_ylabel() and "dJ/dv" not in bottom.get_ylabel()


@pytest.mark.parametrize("noise", [True, False])
def test_hamiltonian_gradient_is_the_cores_dH_du_for_the_open_loop_variant(noise):
    problem = sasc.Problem.paper().replace(N=30, variant="open_loop", step_rule="gradient", a2=1e-4,
                                           anderson_depth=0, max_iter=4)
    r = sasc.solve(problem, rng=0, noise=noise)
    assert r.status == "max_iterations" and np.abs(r.dH_du).max() > 1.0
    np.testing.assert_allclose(hamiltonian_gradient(r, problem), r.dH_du, rtol=1e-10, atol=1e-10)


def test_hamiltonian_gradient_of_a_stabilized_iterate_is_dJ_du():
    # Noise-free with the Newton estimator (a1 = 1) each pass is the model rollout under u, so eq. (45)
    # with the costate (38) on that pass is the open-loop gradient dJ/du at the applied u.
    problem = sasc.Problem.paper().replace(N=30, max_iter=3)
    r = sasc.solve(problem, noise=False, rng=0)
    _, dJ_du = sasc.cost_and_gradient(problem.replace(variant="open_loop"), r.u)
    got = hamiltonian_gradient(r, problem)
    np.testing.assert_allclose(got, dJ_du, rtol=1e-8, atol=1e-10 * np.abs(dJ_du).max())
    assert np.abs(got - r.dH_du).max() > 1e-3 * np.abs(r.dH_du).max()  # not dJ/dv away from the fixed point


def test_save_figures_writes_the_four_files(tmp_path):
    problem, r = solved("stabilized", max_iter=3)
    paths = save_figures(r, tmp_path, problem=problem, dpi=30)
    assert [p.rsplit("/", 1)[1] for p in paths] == list(FIGURES)
    for p in paths:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_make_figures_regenerates_every_committed_figure():
    import os
    import shutil
    import subprocess

    root = os.path.join(os.path.dirname(__file__), "..", "..")
    make = shutil.which("make") or "make"  # `make test` runs this file: make is there
    env = {k: v for k, v in os.environ.items() if k != "MAKEFLAGS"}
    run = subprocess.run([make, "-C", root, "--no-print-directory", "-n", "figures", "FIGURES_DIR=FIG"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    recipe = run.stdout.replace("\\\n", " ")
    cp = [line.split() for line in recipe.splitlines() if line.startswith("cp ")]
    assert len(cp) == 1 and cp[0][-1] == "FIG/"
    copied = sorted(os.path.basename(p) for p in cp[0][1:-1])
    committed = sorted(f for f in os.listdir(os.path.join(root, "docs", "figures")) if f.endswith((".png", ".gif")))
    assert copied == committed
    assert set(FIGURES) | {CONVERGENCE_FIGURE, "cartpole.gif"} <= set(copied)
    assert "sasc run --seed 0" in recipe and "sasc compare --seed 0" in recipe
    assert "--animate" in recipe
    assert "sasc sweep --config examples/sweep.toml" in recipe


def lines_by_gid(fig):
    return {line.get_gid(): line for ax in fig.axes for line in ax.get_lines() if line.get_gid()}


def test_figure_2_residuals_are_the_measurement_noise_and_the_estimation_error():
    problem, r = solved("stabilized", max_iter=5)
    truth = r.x_true[:, [0, 2]]  # the cart-pole measures theta and x_cart: y = h(x) + eta
    for fig in (figure_output(r), figure_output(r, problem)):
        panels = {ax.get_ylabel(): ax for ax in fig.axes}
        for i, name in enumerate(["y1 residual [rad]", "y2 residual [m]"]):
            lines = {line.get_gid(): line for line in panels[name].get_lines() if line.get_gid()}
            noise, error = lines["measurement_noise"], lines["estimation_error"]
            np.testing.assert_array_equal(noise.get_xdata(), r.t)
            np.testing.assert_allclose(noise.get_ydata(), r.y[:, i] - truth[:, i], rtol=0, atol=1e-15)
            np.testing.assert_allclose(error.get_ydata(), r.y_hat[:, i] - truth[:, i], rtol=0, atol=1e-15)
            assert noise.get_label().startswith("measurement noise y - h(x_true)")
            assert error.get_label().startswith("estimation error y_hat - h(x_true)")
        assert panels["y2 residual [m]"].get_xlabel() == "time k * tau [s]"
    # the residuals are not zero: the measured points and the estimate coincide on the top panels
    # only to the resolution of the figure
    assert np.abs(r.y - truth).max() > 1e-4


def test_figure_2_of_an_unknown_model_without_its_problem_has_no_residuals():
    model = sasc.LinearModel(np.array([[1.0, 0.05], [0.0, 1.0]]), np.array([0.0, 0.05]), np.array([[1.0, 0.0]]))
    problem = sasc.Problem(model=model, N=20, x0=[1.0, 0.0], Q=np.eye(2), R=0.1, tau=0.05)
    r = sasc.solve(problem, rng=0)
    assert [ax.get_ylabel() for ax in figure_output(r).axes] == ["y1 = y[0]"]
    with_problem = figure_output(r, problem)
    (line,) = [ln for ln in with_problem.axes[1].get_lines() if ln.get_gid() == "estimation_error"]
    np.testing.assert_allclose(line.get_ydata(), r.y_hat[:, 0] - r.x_true[:, 0], rtol=0, atol=1e-15)


def test_convergence_figure_draws_the_history():
    problem, r = solved("stabilized")
    assert r.converged and len(r.history.cost) == r.iterations
    fig = figure_convergence(r, problem)
    lines = lines_by_gid(fig)
    it = np.arange(1, r.iterations + 1)
    for name in ("cost", "dx", "du", "dv", "grad_norm"):
        np.testing.assert_array_equal(lines[name].get_xdata(), it)
    np.testing.assert_array_equal(lines["cost"].get_ydata(), r.history.cost)
    np.testing.assert_array_equal(lines["dx"].get_ydata(), r.history.dx)
    du = np.asarray(lines["du"].get_ydata())
    assert np.isnan(du[0])  # du[0] is inf: no earlier control, nothing to draw on a log scale
    np.testing.assert_array_equal(du[1:], r.history.du[1:])
    np.testing.assert_array_equal(lines["grad_norm"].get_ydata(), r.history.grad_norm)
    cost_ax, step_ax, grad_ax = fig.axes
    assert cost_ax.get_yscale() == "linear"  # 752 to 745: less than a decade
    assert (step_ax.get_yscale(), grad_ax.get_yscale()) == ("log", "log")
    eps = [ln for ln in step_ax.get_lines() if ln.get_label().startswith("tolerance eps")]
    assert len(eps) == 1 and eps[0].get_ydata()[0] == problem.settings.eps
    assert grad_ax.get_xlabel() == "iteration i"


def test_convergence_figure_of_a_cost_spanning_decades_and_of_no_iteration():
    _, r = solved("stabilized", max_iter=5)
    spanning = dataclasses.replace(r, history=dataclasses.replace(r.history, cost=np.geomspace(1e5, 700.0, 5)))
    fig = figure_convergence(spanning)
    assert fig.axes[0].get_yscale() == "log"
    assert not [ln for ln in fig.axes[1].get_lines() if ln.get_label().startswith("tolerance")]  # no problem given
    empty = dataclasses.replace(r, history=sasc.History(*(np.zeros(0) for _ in dataclasses.fields(sasc.History))),
                                status="diverged", iterations=1)
    fig = figure_convergence(empty)
    assert all("no completed iteration" in ax.texts[0].get_text() for ax in fig.axes)


def head(path, n):
    with open(path, "rb") as fh:
        return fh.read(n)


def test_save_figures_in_each_format(tmp_path):
    problem, r = solved("stabilized", max_iter=3)
    svg = save_figures(r, tmp_path, problem=problem, format="svg", dpi=40)
    assert [os.path.basename(p) for p in svg] == [n.replace(".png", ".svg") for n in FIGURES]
    assert all(b"<svg" in head(p, 2000) for p in svg)
    (pdf,) = save_figures(r, tmp_path, format="pdf")[:1]
    assert pdf.endswith("fig2_output.pdf") and head(pdf, 5) == b"%PDF-"
    for bad, match in ((dict(format="jpg"), "format must be one of 'png', 'pdf', 'svg'"),
                       (dict(dpi=0), r"dpi must be in \(0, 1200\]"), (dict(dpi="high"), "dpi must be a number")):
        with pytest.raises(ValueError, match=match):
            save_figures(r, tmp_path, **bad)
    with pytest.raises(ValueError, match="path: .* does not end in"):
        plot.save_figure(figure_control(r), tmp_path / "control.jpg")


def test_dpi_sets_the_png_pixel_size(tmp_path):
    from PIL import Image

    _, r = solved("stabilized", max_iter=3)
    fig = figure_control(r)
    sizes = []
    for dpi in (50, 100):
        path = plot.save_figure(fig, tmp_path / f"control{dpi}.png", dpi=dpi)
        with Image.open(path) as im:
            sizes.append(im.size)
    width, height = fig.get_size_inches()
    assert sizes == [(round(50 * width), round(50 * height)), (round(100 * width), round(100 * height))]


# --- the Monte Carlo cost histogram -----------------------------------------------------------------

def mc_result(costs, fell=None):
    """A MonteCarloResult of the given per-episode costs (+inf: the episode blew up)."""
    from sasc.monte_carlo import _statistics

    costs = np.asarray(costs, dtype=float)
    finite = np.isfinite(costs)
    n = costs.size
    mean_f, std_f, ci_f, method = _statistics(costs[finite])
    mean, std, ci = (mean_f, std_f, ci_f) if finite.all() else (np.inf, np.inf, (np.inf, np.inf))
    fell = np.zeros(n, dtype=bool) if fell is None else fell
    zeros = np.zeros((11, 4))
    return sasc.MonteCarloResult(cost=costs, est_rmse=np.where(finite, 0.01, np.inf), fell=fell, finite=finite,
                                 mean=mean, std=std, ci95=ci, mean_finite=mean_f, std_finite=std_f, ci95_finite=ci_f,
                                 fall_rate=float(fell.mean()), nonfinite_rate=float(1 - finite.mean()),
                                 x_mean=zeros, x_std=zeros, u_mean=np.zeros(10), u_std=np.zeros(10), episodes=n,
                                 threads=1, fall_limit=np.pi / 2, estimator="sa", elapsed_s=0.0, ci95_method=method)


def comparison(**methods):
    from sasc.compare import Comparison, MethodRow

    rows = [MethodRow(name=name, status="converged", solve_s=0.0, noise_free_cost=700.0, mc=mc, mc_ekf=mc, policy=None)
            for name, mc in methods.items()]
    return Comparison(rows=rows, episodes=rows[0].mc.episodes, random_x0=False, seed=0)


def histogram_edges(ax):
    """The bin edges of each step histogram drawn on `ax` (the x of its outline's vertices)."""
    return [np.unique(patch.get_xy()[:, 0]) for patch in ax.patches]


def test_cost_histogram_of_heavy_tails_is_log_scaled_and_names_the_episodes_left_out():
    rng = np.random.default_rng(0)
    lqr = 740.0 + 10.0 * rng.standard_normal(10000)
    lqr[:30] = 1e5 * (1 + rng.random(30))  # a heavy tail: two decades above the bulk
    lqr[30:42] = np.inf  # 12 episodes blew up
    sasc_costs = 745.0 + 10.0 * rng.standard_normal(10000)
    cmp = comparison(**{"SASC (stabilized)": mc_result(sasc_costs), "LQR": mc_result(lqr)})
    fig = plot.figure_cost_distributions(cmp)
    (ax,) = fig.axes
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    for edges in histogram_edges(ax):
        assert edges[0] == pytest.approx(min(lqr.min(), sasc_costs.min()))
        assert edges[-1] == pytest.approx(lqr[np.isfinite(lqr)].max())
        np.testing.assert_allclose(np.diff(np.log(edges)), np.log(edges[1] / edges[0]), rtol=1e-9)  # log-spaced
    note = "12 of 10000 LQR episodes blew up (cost inf) and are not drawn"
    assert ax.get_title() == note and plot.left_out_episodes(cmp) == [note]
    assert "SASC" not in ax.get_title()  # every SASC episode is drawn
    # the counts drawn: every finite episode, the tail too
    counts, _ = np.histogram(lqr[np.isfinite(lqr)], bins=histogram_edges(ax)[1])
    assert counts.sum() == 10000 - 12 and counts[-20:].sum() == 30


def test_cost_histogram_of_a_narrow_spread_stays_linear_and_names_methods_off_scale():
    rng = np.random.default_rng(1)
    cmp = comparison(A=mc_result(740.0 + rng.standard_normal(500)),
                     B=mc_result(3e6 + rng.standard_normal(500), fell=np.ones(500, dtype=bool)),
                     C=mc_result(np.full(500, np.inf)))
    (ax,) = plot.figure_cost_distributions(cmp).axes
    assert (ax.get_xscale(), ax.get_yscale()) == ("linear", "linear")
    (edges,) = histogram_edges(ax)
    np.testing.assert_allclose(np.diff(edges), edges[1] - edges[0], rtol=1e-6)
    title = ax.get_title().split("\n")
    assert title[0].startswith("B: off scale, not drawn (mean cost of its finite episodes 3e+06, fall rate 1.00)")
    assert title[1] == "C: all 500 episodes blew up (cost inf), not drawn"
    assert len(title) == 2  # A: nothing left out


def test_comparison_figures_in_svg(tmp_path):
    rng = np.random.default_rng(2)
    cmp = comparison(A=mc_result(740.0 + rng.standard_normal(50)))
    paths = plot.save_comparison_figures(cmp, tmp_path, 0.05, format="svg")
    assert [os.path.basename(p) for p in paths] == ["compare_costs.svg", "compare_trajectories.svg"]
    assert all(b"<svg" in head(p, 2000) for p in paths)


# --- the animation ----------------------------------------------------------------------------------

def gif_info(path):
    from PIL import Image

    with Image.open(path) as im:
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
        return im.format, im.n_frames, im.size, durations


@pytest.fixture(scope="module")
def long_rod():
    """A cart-pole with a 0.5 m rod (not Table 1's 0.35), a 6 N force limit and the cart kept
    right of -1.1 m, solved (N = 30)."""
    inf = np.inf
    problem = sasc.Problem.paper().replace(N=30, l=0.5, u_min=-6.0, u_max=6.0, x_min=[-inf, -inf, -1.1, -inf])
    return problem, sasc.solve(problem, rng=0)


def test_animate_writes_a_gif_of_every_step(tmp_path, long_rod):
    problem, r = long_rod
    path = plot.animate(r, tmp_path / "cartpole.gif", problem=problem)
    assert path == str(tmp_path / "cartpole.gif")
    fmt, frames, size, durations = gif_info(path)
    assert (fmt, frames, size) == ("GIF", 31, (420, 210))  # k = 0..N; 6 x 3 inch at 70 dpi
    assert set(durations) == {50}  # real time: tau = 0.05 s per frame, 20 fps
    fmt, frames, size, durations = gif_info(plot.animate(r, tmp_path / "b.gif", every=4, fps=10, dpi=40))
    assert (frames, size, set(durations)) == (9, (240, 120), {100})  # k = 0, 4, ..., 28 and N = 30
    assert os.listdir(tmp_path) == ["cartpole.gif", "b.gif"] or sorted(os.listdir(tmp_path)) == ["b.gif",
                                                                                                   "cartpole.gif"]


def test_the_frozen_background_changes_no_pixel(long_rod):
    import io

    problem, r = long_rod

    def pixels(freeze, i):
        frames = plot.figure_animation(r, problem=problem)
        if freeze:
            plot._freeze_background(frames, 70)  # what animate does: the static parts drawn once
        frames.update(i)
        buffer = io.BytesIO()
        frames.figure.savefig(buffer, format="rgba", dpi=70)
        return np.frombuffer(buffer.getbuffer(), dtype=np.uint8)

    for i in (0, 12, 30):
        np.testing.assert_array_equal(pixels(True, i), pixels(False, i))


def test_animation_frames_draw_the_true_state_the_estimate_and_the_force(long_rod):
    problem, r = long_rod
    frames = plot.figure_animation(r, problem=problem, every=2)
    np.testing.assert_array_equal(frames.steps, np.arange(0, 31, 2))
    assert frames.lengths == (0.5,)
    art = frames.artists
    arrows = {}
    for i in (0, 3, 7, 15):
        frames.update(i)
        k = frames.steps[i]
        for x, links, cart in ((r.x_true[k], art["links"], art["cart"]),
                               (r.x_hat[k], art["links_estimate"], art["cart_estimate"])):
            theta, x_cart = x[0], x[2]
            tip = (x_cart + 0.5 * np.sin(theta), 0.5 * np.cos(theta))  # the rod's end, theta from the upright
            assert links.get_xdata()[-1] == pytest.approx(tip[0], abs=1e-12)
            assert links.get_ydata()[-1] == pytest.approx(tip[1], abs=1e-12)
            assert (links.get_xdata()[0], links.get_ydata()[0]) == pytest.approx((x_cart, 0.0), abs=1e-12)
            assert cart.get_x() + cart.get_width() / 2 == pytest.approx(x_cart, abs=1e-12)
        verts = art["force"].get_xy()[:, 0]
        if k < len(r.u):
            tip_x = verts.max() if r.u[k] > 0 else verts.min()
            arrows[k] = tip_x - r.x_true[k, 2]
            assert f"u({k}) = {r.u[k]:+.2f} N, force limit [-6, 6] N" in art["force_text"].get_text()
        assert art["time_text"].get_text().startswith(f"t = {k * 0.05:.2f} s (k = {k} of N = 30)")
    # the arrow's length is proportional to u(k): the same metres per newton in every frame
    for k, length in arrows.items():
        assert length == pytest.approx(frames.force_scale * r.u[k], rel=1e-9, abs=1e-12)
    assert frames.force_scale * np.abs(r.u).max() == pytest.approx(0.25)  # half the rod at the largest force
    frames.update(len(frames.steps) - 1)  # k = N: no force
    assert not art["force"].get_visible() and "none at k = N" in art["force_text"].get_text()
    np.testing.assert_array_equal(art["track_limit"].get_xdata(), [-1.1, -1.1])


def test_animate_a_simulation_an_ilqr_result_and_an_mpc_episode(tmp_path):
    problem = sasc.Problem.paper().replace(N=20)
    sim = sasc.simulate(problem, np.linspace(2.0, -2.0, 20), rng=1)
    nominal = sasc.ilqr(problem)
    episode = sasc.monte_carlo(problem, nominal, 1, rng=0, threads=1, progress=False)
    for i, obj in enumerate((sim, nominal, episode)):
        frames = plot.figure_animation(obj, problem=problem)
        assert "links_estimate" not in frames.artists  # no estimate to draw
        frames.update(5)
        x = {0: sim.x, 1: nominal.x, 2: episode.x_mean}[i][5]
        assert frames.artists["links"].get_xdata()[-1] == pytest.approx(x[2] + 0.35 * np.sin(x[0]), abs=1e-12)
        _, n, _, _ = gif_info(plot.animate(obj, tmp_path / f"{i}.gif", problem=problem, dpi=30))
        assert n == 21
        with pytest.raises(ValueError, match=r"problem: a \w+ does not record its model"):
            plot.animate(obj, tmp_path / "x.gif")
    several = sasc.monte_carlo(problem, nominal, 3, rng=0, threads=1, progress=False)
    with pytest.raises(ValueError, match="result: a MonteCarloResult of one finite episode"):
        plot.animate(several, tmp_path / "x.gif", problem=problem)


def test_animation_of_the_double_pendulum_draws_both_links():
    problem = sasc.Problem.double_pendulum().replace(N=40)
    sim = sasc.simulate(problem, np.zeros(40), rng=0)
    frames = plot.figure_animation(sim, problem=problem)
    np.testing.assert_array_equal(frames.steps, np.arange(41))
    frames.update(40)
    x_cart, t1, t2 = sim.x[40, :3]
    l1, l2 = problem.plant().l1, problem.plant().l2
    elbow = (x_cart + l1 * np.sin(t1), l1 * np.cos(t1))
    tip = (elbow[0] + l2 * np.sin(t2), elbow[1] + l2 * np.cos(t2))
    links = frames.artists["links"]
    np.testing.assert_allclose(np.c_[links.get_xdata(), links.get_ydata()], [(x_cart, 0.0), elbow, tip], atol=1e-12)


def test_animate_refuses_bad_arguments(tmp_path, long_rod):
    problem, r = long_rod
    path = tmp_path / "a.gif"
    for kwargs, match in ((dict(fps=0), "fps must be a number in"), (dict(fps=-5), "fps"), (dict(fps=60), "fps"),
                          (dict(fps=float("nan")), "fps"), (dict(fps=True), "fps"), (dict(every=0), "every must be"),
                          (dict(every=1.5), "every"), (dict(dpi=0), "dpi must be in"), (dict(dpi=-1), "dpi")):
        with pytest.raises(ValueError, match=match):
            plot.animate(r, path, **kwargs)
    with pytest.raises(ValueError, match="path must end in .gif"):
        plot.animate(r, tmp_path / "a.png")
    for obj in (42, {"x": r.x_true}, r.policy()):
        with pytest.raises(ValueError, match="result must be a sasc.Result, Simulation, IlqrResult"):
            plot.animate(obj, path)
    with pytest.raises(ValueError, match="problem: its model is 'double_pendulum'"):
        plot.animate(r, path, problem=sasc.Problem.double_pendulum())
    model = sasc.LinearModel(np.eye(4), np.ones(4))
    linear = sasc.Problem(model=model, N=10, x0=np.ones(4), Q=np.eye(4), R=0.1)
    with pytest.raises(ValueError, match="model 'linear': animate draws only 'cartpole' and 'double_pendulum'"):
        plot.animate(sasc.simulate(linear, rng=0), path, problem=linear)
    assert not path.exists()
