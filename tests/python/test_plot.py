"""Figures 2-5: each axis says what it plots, for both variants; eq. (45) recomputed in Python."""

import numpy as np
import pytest

import sasc
from sasc.plot import (FIGURES, GRADIENT_UNIT, figure_control, figure_output, figure_states, figure_stationary,
                       hamiltonian_gradient, save_figures)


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
    assert [ax.get_ylabel() for ax in out.axes] == ["y1 = theta [rad]", "y2 = x [m]"]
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
    committed = sorted(f for f in os.listdir(os.path.join(root, "docs", "figures")) if f.endswith(".png"))
    assert copied == committed
    assert set(FIGURES) <= set(copied)
    assert "sasc run --seed 0" in recipe and "sasc compare --seed 0" in recipe
    assert "sasc sweep --config examples/sweep.toml" in recipe
