"""A user's own plant through every solver: the cart-pole written in numpy as a Python model
(against the built-in C++ one), and a linear model with two inputs and three outputs (against the
closed-form finite-horizon LQR, which solves its noise-free problem exactly).
"""

import re

import numpy as np
import pytest

import sasc

import numpy_cartpole


@pytest.fixture(scope="module")
def paper():
    return sasc.Problem.paper()


@pytest.fixture(scope="module", params=["analytic", "differences"])
def numpy_problem(request, paper):
    given = request.param == "analytic"
    model = numpy_cartpole.make_model(jacobians=given, output_jacobian=given)
    return sasc.Problem(model=model, x0=paper.x0, Q=paper.Q, R=paper.R)


def test_the_numpy_cartpole_reaches_the_built_in_optimum(paper, numpy_problem):
    ours = sasc.solve(numpy_problem, noise="none", rng=0)
    builtin = sasc.solve(paper, noise="none", rng=0)
    assert ours.status == "converged", ours.message
    assert ours.cost == pytest.approx(736.9097827, rel=1e-8)
    assert ours.cost == pytest.approx(builtin.cost, rel=1e-8)
    assert sasc.ilqr(numpy_problem).cost == pytest.approx(builtin.cost, rel=1e-8)
    assert ours.model == "numpy_cartpole" and ours.x_hat.shape == (paper.N + 1, 4)


def test_with_noise_the_same_seed_gives_the_built_in_result(paper, numpy_problem):
    # The draws depend on the sizes and the seed only: the same realisation, the same iterates.
    ours, builtin = sasc.solve(numpy_problem, rng=5), sasc.solve(paper, rng=5)
    assert ours.iterations == builtin.iterations
    # The iterates differ by rounding (the Jacobians are evaluated differently), well inside eps.
    np.testing.assert_allclose(ours.x_true, builtin.x_true, rtol=0, atol=1e-8)
    assert ours.cost == pytest.approx(builtin.cost, rel=1e-8)


@pytest.mark.parametrize("estimator", ["sa", "ekf"])
def test_monte_carlo_statistics_equal_the_built_ins_for_the_same_seed(paper, numpy_problem, estimator):
    policy = sasc.lqr(paper)
    ours = sasc.monte_carlo(numpy_problem, policy, 200, rng=3, threads=2, estimator=estimator, random_x0=True,
                            progress=False)
    builtin = sasc.monte_carlo(paper, policy, 200, rng=3, threads=2, estimator=estimator, random_x0=True,
                               progress=False)
    np.testing.assert_allclose(ours.cost, builtin.cost, rtol=1e-8)
    assert ours.mean == pytest.approx(builtin.mean, rel=1e-9)
    assert ours.std == pytest.approx(builtin.std, rel=1e-6)
    np.testing.assert_allclose(ours.x_mean, builtin.x_mean, rtol=1e-7, atol=1e-12)


def test_estimation_and_simulation_take_it(paper, numpy_problem):
    u = sasc.solve(paper, noise="none", rng=0).u
    sim, ref = sasc.simulate(numpy_problem, u, rng=2), sasc.simulate(paper, u, rng=2)
    np.testing.assert_allclose(sim.x, ref.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sasc.ekf(numpy_problem, sim.y, u).x_hat, sasc.ekf(paper, sim.y, u).x_hat,
                               rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(sasc.estimate(numpy_problem, sim.y, u).x_hat, sasc.estimate(paper, sim.y, u).x_hat,
                               rtol=1e-7, atol=1e-10)


def test_a_model_that_fails_mid_solve_stops_it_naming_the_function(paper):
    calls = {"n": 0}

    def f(x, u):
        calls["n"] += 1
        return numpy_cartpole.step(x, u) if calls["n"] < 500 else np.zeros(3)

    model = sasc.Model.from_python(f, numpy_cartpole.output, nx=4, nu=1, ny=2, jacobians=numpy_cartpole.jacobians)
    with pytest.raises(ValueError, match=r"f\(x, u\) must return an array of shape \(4,\), got shape \(3,\)"):
        sasc.solve(sasc.Problem(model=model, x0=paper.x0, Q=paper.Q), rng=0)

    def raises(x, u):
        raise ZeroDivisionError("the user's own error")

    model = sasc.Model.from_python(raises, numpy_cartpole.output, nx=4, nu=1, ny=2)
    for run in (lambda p: sasc.solve(p, rng=0), lambda p: sasc.ilqr(p),
                lambda p: sasc.monte_carlo(p, sasc.lqr(paper), 4, rng=0)):
        with pytest.raises(ZeroDivisionError, match="the user's own error"):
            run(sasc.Problem(model=model, x0=paper.x0, Q=paper.Q))


def test_a_model_from_python_cannot_be_written_to_toml(paper, numpy_problem, tmp_path):
    with pytest.raises(ValueError, match="model: the 'numpy_cartpole' model is defined in code and cannot be written to TOML"):
        numpy_problem.to_toml(tmp_path / "p.toml")


# --- a linear model with two inputs: the LQ problem has a closed form ---------------------------

A = np.array([[1.0, 0.1, 0.0], [0.2, 1.0, 0.05], [0.0, -0.1, 0.98]])  # unstable (eigenvalue 1.14)
B = np.array([[0.0, 0.1], [0.1, 0.0], [0.05, 0.1]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
Q = np.diag([2.0, 1.0, 0.5])
R = np.diag([0.3, 0.1])
X0 = np.array([1.0, -0.5, 0.3])
N = 60


def _lq_optimum(S=None):
    """Backward Riccati recursion for 0.5 x'Qx + u'Ru (r = 2R) and 0.5 x'Sx, written out here: the
    optimal cost 0.5 x0' P0 x0 and the optimal rollout's controls. S None: the DARE's P, the
    problem's default terminal weight."""
    S = sasc.lqr(linear_problem()).P if S is None else S
    P, Ks = S, []
    for _ in range(N):
        K = np.linalg.solve(2.0 * R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
        Ks.append(K)
    Ks.reverse()
    x, us = X0.copy(), []
    for K in Ks:
        us.append(-K @ x)
        x = A @ x + B @ us[-1]
    return 0.5 * X0 @ P @ X0, np.array(us)


def linear_problem(S=None, **settings):
    model = sasc.LinearModel(A, B, C)
    return sasc.Problem(model=model, N=N, x0=X0, Q=Q, R=R, S=S, settings=sasc.Settings(**settings))


def test_sasc_and_ilqr_solve_a_two_input_linear_problem_exactly():
    J, u = _lq_optimum()
    p = linear_problem()
    sa, il = sasc.solve(p, noise="none", rng=0), sasc.ilqr(p)
    assert sa.status == "converged" and il.status == "converged", (sa.message, il.message)
    assert sa.u.shape == (N, 2) and il.K.shape == (N, 2, 3) and sa.K.shape == (2, 3)
    assert sa.cost == pytest.approx(J, rel=1e-10) and il.cost == pytest.approx(J, rel=1e-10)
    np.testing.assert_allclose(sa.u, u, atol=1e-8)
    np.testing.assert_allclose(il.u, u, atol=1e-8)


def test_the_two_input_problem_under_noise_and_in_closed_loop():
    p = linear_problem()
    r = sasc.solve(p, rng=4)
    assert r.status == "converged" and r.y.shape == (N + 1, 2)
    mc = sasc.monte_carlo(p, r, 300, rng=1, threads=2, progress=False)
    assert mc.u_mean.shape == (N, 2) and np.isfinite(mc.mean)
    # The LQR policy on the linear plant is the LQ optimum's feedback: noise-free, its cost is J.
    J, _ = _lq_optimum()
    lqr = sasc.lqr(p)
    assert lqr.K.shape == (2, 3) and lqr.K_t.shape == (N, 2, 3)
    noise_free = sasc.monte_carlo(p, lqr.policy(time_varying=True), 2, noise=False, progress=False, rng=0)
    np.testing.assert_allclose(noise_free.cost, J, rtol=1e-10)


def test_the_newton_step_uses_the_input_coupling():
    # With S = P the stabilised start u = -K x is already optimal for a linear plant; with S = 20 Q
    # it is not, and the iteration has work to do. The Newton curvature 2R + B'PB is a 2 x 2
    # matrix; plain gradient steps need many more iterations to the same optimum.
    S = 20.0 * Q
    J, u = _lq_optimum(S)
    newton = sasc.solve(linear_problem(S), noise="none", rng=0)
    grad = sasc.solve(linear_problem(S, step_rule="gradient", a2=0.5, anderson_depth=0, max_iter=20000), noise="none",
                      rng=0)
    np.testing.assert_allclose(newton.u, u, atol=1e-8)
    assert newton.cost == pytest.approx(J, rel=1e-10) and grad.cost == pytest.approx(J, rel=1e-7)
    assert newton.iterations < grad.iterations


def test_wrong_jacobians_are_refused_with_both_numbers():
    # B three times too large: without the check SASC stopped "converged" at 28 times the optimal cost.
    def wrong_b(x, u):
        A, B = numpy_cartpole.jacobians(x, u)
        return A, 3.0 * B

    with pytest.raises(ValueError, match=r"jacobians: B = df/du is not the derivative of the model at x = \[0\. 0\. 0\. 0\.\]"
                                         r", u = \[0\.\]: entry \(1, 0\) is \S+ where central differences give \S+") as e:
        sasc.Model.from_python(numpy_cartpole.step, numpy_cartpole.output, nx=4, nu=1, ny=2, jacobians=wrong_b,
                               equilibrium=(np.zeros(4), np.zeros(1)))
    found = re.search(r"entry \(1, 0\) is (\S+) where central differences give (\S+) ", str(e.value))
    assert found, str(e.value)
    given, reference = float(found.group(1)), float(found.group(2))
    assert given == pytest.approx(3.0 * reference, rel=1e-6)
    model = sasc.Model.from_python(numpy_cartpole.step, numpy_cartpole.output, nx=4, nu=1, ny=2, jacobians=wrong_b,
                                   equilibrium=(np.zeros(4), np.zeros(1)), check_jacobians=False)
    assert model.jacobians(np.zeros(4), np.zeros(1))[1][1, 0] == given  # asked for: taken as given
    with pytest.raises(ValueError, match="B = df/du"):
        sasc.Model.check_jacobians(model)


def test_a_wrong_term_that_vanishes_at_the_equilibrium_is_found_around_it():
    # d(x_next[0])/dx[1] wrong only away from the origin: 0 there, so the equilibrium alone would pass it.
    def f(x, u):
        return np.array([x[0] + 0.1 * x[1] + 0.05 * x[1] ** 2, 0.9 * x[1] + 0.1 * u[0]])

    def jacobians(x, u):
        return np.array([[1.0, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.1]])  # misses 0.1 * x[1]

    with pytest.raises(ValueError, match=r"jacobians: A = df/dx .* entry \(0, 1\)"):
        sasc.Model.from_python(f, lambda x: x[:1], nx=2, nu=1, ny=1, jacobians=jacobians)
    right = lambda x, u: (np.array([[1.0, 0.1 + 0.1 * x[1]], [0.0, 0.9]]), np.array([[0.0], [0.1]]))  # noqa: E731
    model = sasc.Model.from_python(f, lambda x: x[:1], nx=2, nu=1, ny=1, jacobians=right)
    assert sasc.Model.check_jacobians(model) < 1e-8


def test_a_wrong_output_jacobian_is_refused():
    with pytest.raises(ValueError, match=r"output_jacobian: C = dh/dx .* entry \(1, 2\) is 2\.0"):
        sasc.Model.from_python(numpy_cartpole.step, numpy_cartpole.output, nx=4, nu=1, ny=2,
                               output_jacobian=lambda x: numpy_cartpole.C * np.array([[1.0], [2.0]]))


def test_the_check_agrees_with_right_jacobians_of_every_kind_of_model():
    given = numpy_cartpole.make_model()
    assert sasc.Model.check_jacobians(given) < 1e-8
    # the built-in models' analytic Jacobians, against differences of their own steps
    assert sasc.Model.check_jacobians(sasc.CartPole()) < 1e-8
    assert sasc.Model.check_jacobians(sasc.CartPole(), [(np.array([2.0, -1.0, 0.5, 3.0]), 7.0)]) < 1e-8
    assert sasc.Model.check_jacobians(sasc.DoublePendulumCart()) < 1e-8
    assert sasc.Model.check_jacobians(sasc.LinearModel(np.eye(3), np.ones((3, 2)))) < 1e-8
    with pytest.raises(ValueError, match="tolerance must be finite and > 0"):
        sasc.Model.check_jacobians(given, tolerance=0.0)


def test_points_where_the_model_is_not_defined_are_skipped():
    # f is defined for x[0] > -0.05 only: the offset point on that side is left out, the others checked.
    def f(x, u):
        if x[0] <= -0.05:
            raise ValueError("outside the domain")
        return np.array([x[0] + 0.1 * np.sqrt(x[0] + 1.0) + 0.1 * u[0]])

    def jacobians(x, u):
        return np.array([[1.0 + 0.05 / np.sqrt(x[0] + 1.0)]]), np.array([[0.1]])

    model = sasc.Model.from_python(f, lambda x: x, nx=1, nu=1, ny=1, jacobians=jacobians,
                                   equilibrium=None)
    assert sasc.Model.check_jacobians(model) < 1e-8
