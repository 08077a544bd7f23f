"""The bounds as problem fields: validation naming the bound, TOML and result files, the command line.

Whether the solvers honour the bounds is checked in tests/cpp/test_bounds_*.cpp (KKT conditions by
finite differences) and against CasADi + IPOPT in test_nlp_reference.py.
"""

import math

import numpy as np
import pytest

import sasc
from sasc.cli import main


def test_no_bounds_by_default():
    p = sasc.Problem.paper()
    assert p.bounds == {"u_min": None, "u_max": None, "x_min": None, "x_max": None}
    assert not p.has_bounds


def test_a_number_bounds_every_input_and_infinite_entries_are_no_bound():
    p = sasc.Problem.paper().replace(u_max=5.0, u_min=-5, x_min=[-np.inf, -np.inf, -1.5, -np.inf])
    np.testing.assert_array_equal(p.u_max, [5.0])
    np.testing.assert_array_equal(p.u_min, [-5.0])
    assert p.x_min.dtype == float and p.x_min[2] == -1.5 and math.isinf(p.x_min[0])
    assert p.has_bounds
    assert not sasc.Problem.paper().replace(u_max=np.inf).has_bounds


@pytest.mark.parametrize("changes, match", [
    (dict(u_min=5.0, u_max=5.0), "u_min < u_max"),
    (dict(u_min=6.0, u_max=5.0), "u_min < u_max"),
    (dict(u_max=np.nan), "u_max must not contain NaN"),
    (dict(x_max=[1.0, 2.0]), r"x_max must be a number or have shape \(4,\)"),
    (dict(x_min=[-np.inf, -np.inf, -0.5, -np.inf]), "x0: entry 2 .* outside the state bounds"),
    (dict(u_max=-np.inf), "u_max > -inf"),
])
def test_bad_bounds_are_refused_naming_the_bound(changes, match):
    with pytest.raises(ValueError, match=match):
        sasc.Problem.paper().replace(**changes)


@pytest.mark.parametrize("value", [True, "5", [1 + 2j]])
def test_bounds_that_are_not_real_numbers_are_refused(value):
    with pytest.raises(TypeError, match="u_max"):
        sasc.Problem.paper().replace(u_max=value)


def test_bounds_survive_toml_with_infinite_entries(tmp_path):
    p = sasc.Problem.paper().replace(u_max=4.0, u_min=-4.0, x_max=[np.inf, np.inf, 0.05, np.inf])
    p.to_toml(tmp_path / "p.toml")
    text = (tmp_path / "p.toml").read_text()
    assert "x_max = [inf, inf, 0.05, inf]" in text
    q = sasc.Problem.from_toml(tmp_path / "p.toml")
    assert q == p
    assert q.x_min is None


def test_the_double_pendulum_takes_bounds_of_its_own_sizes():
    p = sasc.Problem.double_pendulum().replace(u_max=20.0, x_min=np.full(6, -np.inf))
    assert p.u_max.shape == (1,) and p.x_min.shape == (6,)
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        sasc.Problem.double_pendulum().replace(x_max=np.ones(4))


def test_a_result_keeps_the_bounds_and_reports_violations(tmp_path):
    p = sasc.Problem.paper().replace(u_max=50.0, u_min=-50.0, max_iter=3)
    r = sasc.solve(p, rng=0)
    np.testing.assert_array_equal(r.u_max, [50.0])
    assert r.x_min is None
    assert r.control_violation >= 0.0 and r.state_violation == 0.0
    assert "bounds: force in [-50, 50]" in r.table()
    r.save(tmp_path / "r.npz")
    back = sasc.Result.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.u_max, [50.0])
    assert back.x_max is None and back.control_violation == r.control_violation


def test_an_unbounded_result_file_has_no_bound_arrays(tmp_path):
    r = sasc.solve(sasc.Problem.paper(), max_iter=2, rng=0)
    r.save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as z:
        assert not {"u_min", "u_max", "x_min", "x_max"} & set(z.files)
    assert sasc.Result.load(tmp_path / "r.npz").u_min is None


def test_the_command_line_takes_bounds(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--no-figures", "--out", str(out), "--u-max", "30", "--u-min=-30",
                 "--x-max=inf,inf,0.5,inf"]) in (0, 3)
    q = sasc.Problem.from_toml(out / "problem.toml")
    np.testing.assert_array_equal(q.u_max, [30.0])
    assert q.x_max[2] == 0.5
    assert "bounds:" in capsys.readouterr().out


def test_the_command_line_refuses_a_bad_bound(tmp_path, capsys):
    assert main(["run", "--no-figures", "--out", str(tmp_path), "--u-max", "-30", "--u-min=30"]) == 2
    assert "u_min < u_max" in capsys.readouterr().err


@pytest.mark.parametrize("changes, match", [
    (dict(constraint_tol=0.0), "constraint_tol"),
    (dict(penalty=-1.0), "penalty"),
    (dict(penalty_growth=1.0), "penalty_growth .* must be > 1"),
    (dict(penalty=10.0, penalty_max=1.0), "penalty_max .* must be >= penalty"),
    (dict(max_outer=0), "max_outer must be >= 1"),
])
def test_bad_constraint_settings_are_refused_naming_the_field(changes, match):
    with pytest.raises(ValueError, match=match):
        sasc.Settings(**changes)


def test_sasc_meets_bounds_on_each_of_two_inputs_at_box_ddps_optimum():
    # A two-input plant (a chain of integrators, both inputs bounded, a state bounded): SASC's
    # augmented Lagrangian (stabilized variant) and iLQR's box QP (box_qp.hpp, nu > 1) are two
    # independent solvers of the same bounded problem.
    A = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]])
    B = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.1]])
    free = sasc.Problem(model=sasc.LinearModel(A, B, np.eye(3)[:2]), N=40, x0=np.array([1.0, -0.5, 0.3]),
                        Q=np.eye(3), R=0.1 * np.eye(2))
    inputs_only = free.replace(u_min=[-0.3, -0.2], u_max=[0.4, 0.25])
    bounded = inputs_only.replace(x_min=[-np.inf, -0.51, -np.inf])   # x2 dips to -0.5165 without it
    r, il = sasc.solve(bounded, rng=0, noise="none"), sasc.ilqr(bounded)
    assert r.status == il.status == "converged"
    assert r.cost > sasc.ilqr(inputs_only).cost > sasc.ilqr(free).cost * 1.01   # every kind of bound binds
    assert r.x_hat[:, 1].min() == pytest.approx(-0.51, abs=1e-6)
    assert r.cost == pytest.approx(il.cost, rel=1e-7)
    tol = bounded.settings.constraint_tol
    assert r.control_violation <= tol and r.state_violation <= tol
    assert np.all(r.u >= bounded.u_min - tol) and np.all(r.u <= bounded.u_max + tol)
    for j in range(2):   # each input sits on a bound somewhere
        assert np.isclose(r.u[:, j], bounded.u_min[j], atol=1e-6).any() or np.isclose(r.u[:, j], bounded.u_max[j],
                                                                                       atol=1e-6).any()
    np.testing.assert_allclose(r.u, il.u, atol=1e-4)
