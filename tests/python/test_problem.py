import dataclasses

import numpy as np
import pytest

import sasc


def test_paper_defaults_are_tables_1_and_2(paper):
    assert (paper.M, paper.m, paper.l, paper.g) == (0.6, 0.3, 0.35, 9.81)
    assert paper.tau == 0.05 and paper.N == 100 and paper.R == 0.1
    np.testing.assert_array_equal(paper.x0, [0.01, 0.0, -1.0, 0.0])
    np.testing.assert_array_equal(paper.M0, 0.2 * np.eye(4))
    np.testing.assert_array_equal(paper.Q_w, 1e-5 * np.eye(4))
    np.testing.assert_array_equal(paper.R_eta, 1e-5 * np.eye(2))
    np.testing.assert_array_equal(paper.Q, np.diag([10.0, 1.0, 100.0, 1.0]))
    assert paper.S is None
    np.testing.assert_array_equal(paper.terminal_weight(), paper.lqr()["P"])


def test_frozen_and_replace_validates(paper):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.N = 5
    assert dataclasses.replace(paper, tau=0.02).tau == 0.02
    with pytest.raises(ValueError, match="tau"):
        dataclasses.replace(paper, tau=-0.02)
    assert paper.replace(eps=1e-6).settings.eps == 1e-6
    with pytest.raises(ValueError, match="eps must be finite and > 0, got 0"):
        paper.replace(eps=0.0)
    assert not paper.x0.flags.writeable


def test_toml_round_trip(tmp_path, paper):
    changed = paper.replace(tau=0.02, N=50, S=2 * np.eye(4), Q_w=np.diag([1e-5, 0, 0, 1e-5]), variant="open_loop",
                            a2=0.25, integrator="rk4")
    for problem in (paper, changed):
        path = tmp_path / "p.toml"
        problem.to_toml(path)
        assert sasc.Problem.from_toml(path) == problem
    assert paper != changed


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("tau = 0.05\nfoo = 1\n", r"unknown key\(s\): foo"),
        ("tau = 'fast'\n", "tau must be a real number"),
        ("N = 10.5\n", "N must be an integer"),
        ("N = 0\n", "N must be >= 1"),
        ("[settings]\nstep = 1\n", r"unknown key\(s\) in \[settings\]: step"),
        ("[settings]\nvariant = 'closed'\n", "variant must be one of"),
        ("M0 = [[1, 0], [0, 1]]\n", r"M0 must have shape \(4, 4\)"),
        ("tau = = 1\n", "not valid TOML"),
        ("settings = 3\n", "'settings' must be a table"),
    ],
)
def test_bad_configuration_names_key_and_file(tmp_path, text, pattern):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=pattern) as info:
        sasc.Problem.from_toml(path)
    assert str(path) in str(info.value)


def test_result_save_load_and_table(tmp_path, paper):
    result = sasc.solve(paper, rng=0)
    path = tmp_path / "r.npz"
    result.save(path)
    back = sasc.Result.load(path)
    np.testing.assert_array_equal(back.u, result.u)
    np.testing.assert_array_equal(back.history.cost, result.history.cost)
    assert back.summary() == result.summary()
    table = result.table()
    assert "700.6111" in table and f"{result.cost:.4f}" in table and str(result.iterations) in table
    assert [p.name for p in tmp_path.iterdir()] == ["r.npz"]  # no temporary left behind


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("x0 = [true, false, true, false]\n", "x0 must be an array of real numbers with shape \\(4,\\), got dtype bool"),
        ("N = 10000000000\n", "N must be <= 1000000"),
        ("tau = nan\n", "tau must be finite"),
        ("[settings]\nmax_iter = 0\n", r"\[settings\] max_iter must be >= 1"),
        ("[settings]\neps = true\n", r"\[settings\] eps must be a real number, got bool"),
        ("[settings.more]\na = 1\n", r"unknown key\(s\) in \[settings\]: more"),
        ("[[settings]]\n", "'settings' must be a table"),
    ],
)
def test_more_bad_configurations(tmp_path, text, pattern):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=pattern) as info:
        sasc.Problem.from_toml(path)
    assert str(path) in str(info.value)


def test_configuration_that_is_not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b"# caf\xe9\ntau = 0.05\n")
    with pytest.raises(ValueError, match="not valid TOML: the file is not UTF-8") as info:
        sasc.Problem.from_toml(path)
    assert str(path) in str(info.value)
