import numpy as np
import pytest

import sasc
from conftest import stopped_in


def assert_finite(result):
    """Every array finite; the cost too, and the last of cost_history, unless there is no
    iterate at all (the initial rollout overflowed): then +inf, never NaN or 0."""
    for name in ("x", "u", "K", "cost_history"):
        assert np.all(np.isfinite(getattr(result, name))), name
    if result.cost_history.size:
        assert np.isfinite(result.cost) and result.cost == result.cost_history[-1]
    else:
        assert result.status == "diverged" and result.iterations == 0 and result.cost == np.inf


def test_same_inputs_bit_identical(paper):
    a, b = sasc.ilqr(paper), sasc.ilqr(paper)
    assert a.converged and a.cost == b.cost and a.iterations == b.iterations
    for name in ("x", "u", "K", "cost_history"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    u0 = np.linspace(-3.0, 3.0, paper.N)
    np.testing.assert_array_equal(sasc.ilqr(paper, u0).u, sasc.ilqr(paper, u0).u)


@pytest.mark.parametrize("scale", [1e10, 1e300])
def test_overflowing_start_is_diverged_without_nan(paper, scale):
    # The initial rollout used to be handed back: x full of inf and NaN.
    result = sasc.ilqr(paper, u_init=np.full(paper.N, scale))
    assert result.status == "diverged" and not result.converged
    assert "diverged before the first iteration: the initial rollout (from u_init) overflows" in result.message
    assert_finite(result)
    assert result.cost_history.size == 0
    assert not np.any(result.x) and not np.any(result.u) and not np.any(result.K)
    assert result.cost == np.inf  # it used to be 0.0, below every real cost


def test_overflowing_lqr_start_has_no_cost_rather_than_zero(paper):
    # The example: from x0 = (1, 0, 0, 0) the equilibrium (upright) LQR policy's rollout overflows.
    result = sasc.ilqr(paper.replace(x0=[1.0, 0.0, 0.0, 0.0]))
    assert result.status == "diverged" and "of the equilibrium LQR policy" in result.message
    assert result.cost == np.inf and "the cost is inf" in result.message
    assert_finite(result)


def test_capped_run_is_finite_and_says_so(paper):
    result = sasc.ilqr(paper, max_iter=1, tol=1e-300)
    assert result.status == "max_iterations" and "max_iter = 1" in result.message
    assert_finite(result)
    assert result.cost_history.shape == (2,) and result.cost_history[1] <= result.cost_history[0]


def test_ddp_reaches_the_ilqr_optimum_in_fewer_iterations(paper):
    # Same optimum from the same start, but quadratic convergence: fewer iterations, and the last
    # step is far below the tolerance's square root where Gauss-Newton creeps linearly.
    gn, ddp = sasc.ilqr(paper), sasc.ilqr(paper, second_order=True)
    assert gn.converged and ddp.converged
    assert ddp.cost == pytest.approx(gn.cost, rel=1e-12)
    np.testing.assert_allclose(ddp.u, gn.u, atol=1e-8)
    assert ddp.iterations < gn.iterations
    # From a poor start (u = 0: the pendulum spins) it only ever descends and returns finite arrays
    # whatever its status (here it ends "diverged": no descent left even at the largest mu).
    far = sasc.ilqr(paper, u_init=np.zeros(paper.N), second_order=True, max_iter=500)
    assert far.status in ("converged", "max_iterations", "diverged") and far.message
    assert np.all(np.diff(far.cost_history) <= 1e-12 * far.cost_history[0])
    assert_finite(far)


def test_ddp_refuses_rk4_by_name(paper):
    with pytest.raises(ValueError, match="second_order: the second-order \\(DDP\\) pass needs the model's second derivatives, which the cartpole model does not provide here \\(they need integrator 'euler'\\)"):
        sasc.ilqr(paper.replace(integrator="rk4"), second_order=True)
    with pytest.raises(TypeError, match="second_order must be True or False"):
        sasc.ilqr(paper, second_order=1)


@pytest.mark.parametrize(
    "second_order, u_init, max_iter, status",
    [
        (False, None, 200, "converged"),
        (True, None, 200, "converged"),
        (False, None, 3, "max_iterations"),
        (True, None, 3, "max_iterations"),
        (False, np.full(100, 1e300), 200, "diverged"),  # the initial rollout overflows
        (True, np.full(100, 1e300), 200, "diverged"),
        (True, np.full(100, 30.0), 200, "diverged"),  # DDP: no descent even at the largest mu
    ],
)
def test_iterations_is_the_iteration_the_message_names(paper, second_order, u_init, max_iter, status):
    result = sasc.ilqr(paper, u_init, max_iter=max_iter, second_order=second_order)
    assert result.status == status, result.message
    assert stopped_in(result.message) == result.iterations
    # The initial rollout's J, then one per completed iteration; a diverged iteration completes none.
    assert result.cost_history.shape == (result.iterations + 1 - (status == "diverged"),)
    assert_finite(result)
