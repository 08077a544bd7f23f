"""Bad input raises ValueError (or TypeError for a wrong type) naming the parameter; nothing crashes."""

import numpy as np
import pytest

import sasc


@pytest.mark.parametrize("name", ["M", "m", "l", "g", "tau"])
@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, np.inf])
def test_model_parameters(name, value):
    with pytest.raises(ValueError, match=rf"^{name} "):
        sasc.CartPole(**{name: value})
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        sasc.Problem(**{name: value})


def test_integrator_name():
    with pytest.raises(ValueError, match="integrator"):
        sasc.CartPole(integrator="midpoint")
    with pytest.raises(ValueError, match="integrator"):
        sasc.Problem(integrator="midpoint")


@pytest.mark.parametrize(
    "x, u, pattern",
    [
        (np.zeros(3), 0.0, r"x must have shape \(4,\) or \(n, 4\), got \(3,\)"),
        (np.zeros((2, 5)), np.zeros(2), r"x must have shape"),
        (np.zeros((2, 4)), np.zeros(3), r"u must have shape \(2,\)"),
        (np.zeros(4), np.zeros(2), r"u must be a scalar"),
        (np.array([0, np.nan, 0, 0]), 0.0, r"x must be finite"),
        (np.zeros(4), np.inf, r"u must be finite"),
        ("abcd", 0.0, r"x must be an array"),
        (np.zeros(4, dtype=complex), 0.0, r"x must be an array of real numbers"),
        ([[1, 2], [3]], 0.0, r"x must be an array"),
        (None, 0.0, r"x must be an array"),
    ],
)
def test_model_inputs(x, u, pattern):
    model = sasc.CartPole()
    for method in (model.step, model.jacobians, model.continuous):
        with pytest.raises(ValueError, match=pattern):
            method(x, u)


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("M0", np.zeros((4, 4)), "M0 must be positive definite"),
        ("M0", np.eye(3), r"M0 must have shape \(4, 4\)"),
        ("Q_w", -np.eye(4), "Q_w must be positive semi-definite"),
        ("Q_w", np.triu(np.ones((4, 4))), "Q_w must be symmetric"),
        ("R_eta", np.diag([1.0, 0.0]), "R_eta must be positive definite"),
        ("R_eta", np.full((2, 2), np.nan), "R_eta must be finite"),
        ("G", np.full((4, 4), np.inf), "G must be finite"),
        ("x0", np.zeros(3), r"x0 must have shape \(4,\)"),
        ("Q", -np.eye(4), "Q must be positive semi-definite"),
        ("S", np.eye(2), r"S must have shape \(4, 4\)"),
        ("R", 0.0, "R must be > 0"),
        ("N", 0, "N must be >= 1"),
    ],
)
def test_problem_fields(paper, field, value, pattern):
    with pytest.raises(ValueError, match=pattern):
        paper.replace(**{field: value})


def test_wrong_types_are_type_errors(paper):
    with pytest.raises(TypeError, match="N must be an integer"):
        paper.replace(N=10.5)
    with pytest.raises(TypeError, match="tau must be a real number"):
        paper.replace(tau="0.05")
    with pytest.raises(TypeError, match="rng must be an int seed"):
        sasc.simulate(paper, rng="zero")


def test_simulate_control_length(paper):
    with pytest.raises(ValueError, match=r"u must have shape \(100,\)"):
        sasc.simulate(paper, np.zeros(99))
    with pytest.raises(ValueError, match="u must be finite"):
        sasc.simulate(paper, np.full(100, np.nan))
