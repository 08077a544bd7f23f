"""The CasADi + IPOPT reference solver (bench/nlp.py), validated against sasc; then sasc's bounded
solvers checked against it.

The reference is independent of the C++ core: its models are written again symbolically and
differentiated by CasADi, and IPOPT solves the multiple-shooting NLP with tolerances 1e-12. casadi
is in the test extra (pyproject.toml), so CI runs all of this; without it the module skips.
"""

import pathlib
import sys

import numpy as np
import pytest

import sasc

pytest.importorskip("casadi")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "bench"))
import nlp  # noqa: E402  (bench/nlp.py)

INF = np.inf
FORCE, TRACK, CASES = nlp.PAPER_FORCE, nlp.PAPER_TRACK, nlp.PAPER_CASES  # the bounds that bind, and why: there


@pytest.fixture(scope="module")
def paper():
    return sasc.Problem.paper()


@pytest.fixture(scope="module")
def references(paper):
    """The NLP's optimum for each case, solved once."""
    out = {}
    for name, bounds in CASES.items():
        ref = nlp.solve_nlp(paper, **bounds)
        assert ref["status"] == "Solve_Succeeded", (name, ref["status"])
        out[name] = ref
    return out


def stage_cost(problem, x, u):
    """Eqs. (41)-(42) about the origin, in numpy: 0.5 x'Qx + R u^2 per stage, 0.5 x(N)'S x(N) at the end."""
    S = problem.terminal_weight()
    return float(0.5 * np.einsum("ki,ij,kj->", x[:-1], problem.Q, x[:-1]) + problem.R * np.sum(u**2)
                 + 0.5 * x[-1] @ S @ x[-1])


def rollout(problem, u):
    """x(0..N) under the controls u through the C++ plant's step."""
    plant = problem.plant()
    x = [np.asarray(problem.x0, dtype=float)]
    for k in range(problem.N):
        x.append(np.asarray(plant.step(x[-1], u[k])))
    return np.array(x)


def assert_feasible(problem, x, u, atol=1e-9):
    """x(0) = x0 and each x(k+1) = f(x(k), u(k)) by the C++ plant, step by step (an open-loop rollout
    would amplify IPOPT's 1e-12 defects by the upright's growth, 1.32 per step on the cart-pole)."""
    plant = problem.plant()
    np.testing.assert_array_equal(x[0], problem.x0)
    for k in range(problem.N):
        np.testing.assert_allclose(x[k + 1], plant.step(x[k], u[k]), rtol=0, atol=atol)


# --- the reference's dynamics --------------------------------------------------------------------

MODELS = {
    "cartpole-euler": lambda: sasc.Problem.paper(),
    "cartpole-rk4": lambda: sasc.Problem.paper().replace(integrator="rk4"),
    "cartpole-other-parameters": lambda: sasc.Problem(M=1.3, m=0.1, l=0.8, g=9.0, tau=0.02),
    "double-pendulum-euler": lambda: sasc.Problem.double_pendulum(),
    "double-pendulum-rk4": lambda: sasc.Problem.double_pendulum().replace(
        model=sasc.DoublePendulumCart(M=0.9, m1=0.3, m2=0.1, l1=0.5, l2=0.25, integrator="rk4")),
}


@pytest.mark.parametrize("name", MODELS)
def test_symbolic_step_equals_the_plants_step(name):
    problem = MODELS[name]()
    f, plant = nlp.model_step(problem), problem.plant()
    rng = np.random.default_rng(20240601)
    nx = plant.nx
    for _ in range(50):
        x = rng.uniform(-1.5, 1.5, nx) * np.r_[np.ones(nx // 2), 3 * np.ones(nx - nx // 2)]  # rates larger
        u = rng.uniform(-20.0, 20.0)
        mine = np.asarray(f(x, u)).ravel()
        np.testing.assert_allclose(mine, plant.step(x, u), rtol=1e-12, atol=1e-12)


# --- the reference's optimum, unbounded ----------------------------------------------------------

@pytest.mark.parametrize("name", ["cartpole-euler", "cartpole-rk4", "double-pendulum-euler"])
def test_unbounded_optimum_equals_ilqrs(name):
    problem = MODELS[name]()
    ref = nlp.solve_nlp(problem)
    il = sasc.ilqr(problem)
    assert ref["status"] == "Solve_Succeeded" and il.status == "converged"
    assert abs(ref["cost"] - il.cost) <= 1e-8 * il.cost
    if name == "cartpole-euler":
        assert ref["cost"] == pytest.approx(736.9097827363, rel=1e-12)  # the README's noise-free optimum
    # Its trajectory is feasible for the C++ plant, and its cost is eq. (41)-(42)'s of it.
    assert_feasible(problem, ref["x"], ref["u"])
    if problem.model is None:
        assert stage_cost(problem, ref["x"], ref["u"]) == pytest.approx(ref["cost"], rel=1e-12)
        assert stage_cost(problem, il.x, il.u) == pytest.approx(il.cost, rel=1e-12)


def test_warm_start_reaches_the_same_optimum(paper, references):
    cold = references["unbounded"]
    warm = nlp.solve_nlp(paper, u_init=sasc.ilqr(paper).u)
    assert warm["status"] == "Solve_Succeeded"
    assert warm["iterations"] < cold["iterations"]
    assert warm["cost"] == pytest.approx(cold["cost"], rel=1e-12)


# --- the reference's optimum, bounded ------------------------------------------------------------

def test_force_limit_is_met_and_costs(paper, references):
    free, ref = references["unbounded"], references["force"]
    assert np.abs(free["u"]).max() > 2 * FORCE["u_max"] * 0.95  # the limit is about half the free peak
    assert np.all(ref["u"] >= FORCE["u_min"]) and np.all(ref["u"] <= FORCE["u_max"])
    assert np.sum(np.abs(ref["u"]) > FORCE["u_max"] - 1e-9) >= 1  # it binds
    assert ref["cost"] > free["cost"] * (1 + 1e-3)
    # Any feasible control costs at least the optimum: the unbounded optimum's controls clipped.
    clipped = np.clip(free["u"], FORCE["u_min"], FORCE["u_max"])
    assert stage_cost(paper, rollout(paper, clipped), clipped) >= ref["cost"]
    # A looser limit costs less, and no more than the free optimum.
    looser = nlp.solve_nlp(paper, u_min=-6.5, u_max=6.5)
    assert free["cost"] < looser["cost"] < ref["cost"]
    assert_feasible(paper, ref["x"], ref["u"])


def test_track_limit_is_met_and_costs(paper, references):
    free, ref = references["unbounded"], references["track"]
    assert free["x"][:, 2].min() < TRACK["x_min"][2]  # the free optimum leaves the track
    assert np.all(ref["x"][1:, 2] >= TRACK["x_min"][2]) and np.all(ref["x"][1:, 2] <= TRACK["x_max"][2])
    assert np.sum(ref["x"][1:, 2] < TRACK["x_min"][2] + 1e-9) >= 1  # it binds
    assert ref["cost"] > free["cost"] * (1 + 1e-3)
    # The trajectory is the C++ plant's under the NLP's controls, step by step.
    assert_feasible(paper, ref["x"], ref["u"])
    both = references["force+track"]
    assert both["cost"] > max(ref["cost"], references["force"]["cost"])
    assert np.all(np.abs(both["u"]) <= FORCE["u_max"]) and np.all(both["x"][1:, 2] >= TRACK["x_min"][2])


def test_bounds_default_to_the_problems_fields(paper):
    class WithBounds:  # a stand-in until sasc.Problem has the fields: solve_nlp reads them by name
        def __init__(self, problem, **bounds):
            self.__dict__.update(bounds, _p=problem)

        def __getattr__(self, name):
            return getattr(self._p, name)

    given = nlp.solve_nlp(WithBounds(paper, **FORCE))
    explicit = nlp.solve_nlp(paper, **FORCE)
    assert given["cost"] == explicit["cost"]
    np.testing.assert_array_equal(given["u"], explicit["u"])


# --- sasc's bounded solvers against the reference -------------------------------------------------

def control_tolerance(paper, bounds, ref):
    """How far a solver's controls may be from the NLP's, from its stopping rules.

    The bounded solvers accept a state-bound violation up to the constraint tolerance
    (`Settings.constraint_tol`): their
    optimum is the NLP's with the state bound moved by up to that much. The NLP's controls move with
    the bound by s = max_k |du(k)/db| (measured here by moving the bound 1e-5; 180-250 N/m on the
    paper's problem), so that accounts for s * tol, counted ten times for the inner iteration's own
    error on top; the floor 1e-6 N is the inner tolerances (SASC's eps 1e-8, iLQR's 1e-10 on the
    steps) with room for a linear convergence factor up to 0.99. Force bounds alone: the floor.
    """
    if "x_min" not in bounds:
        return 1e-6
    moved = {**bounds, "x_min": bounds["x_min"] - 1e-5 * np.isfinite(bounds["x_min"])}
    s = np.abs(nlp.solve_nlp(paper, **moved)["u"] - ref["u"]).max() / 1e-5
    tol = paper.settings.constraint_tol
    return 1e-6 + 10 * s * tol


@pytest.mark.parametrize("case", CASES)
def test_ilqr_reaches_the_nlps_optimum(paper, references, case):
    problem = paper.replace(**CASES[case])
    ref = references[case]
    assert nlp.solve_nlp(problem)["cost"] == pytest.approx(ref["cost"], rel=1e-12)  # reads the fields
    il = sasc.ilqr(problem)
    assert il.status == "converged", il.message
    assert abs(il.cost - ref["cost"]) <= 1e-6 * ref["cost"]
    np.testing.assert_allclose(il.u, ref["u"], rtol=0, atol=control_tolerance(paper, CASES[case], ref))


@pytest.mark.parametrize("case", CASES)
def test_noise_free_sasc_reaches_the_nlps_optimum(paper, references, case):
    problem = paper.replace(**CASES[case])
    ref = references[case]
    r = sasc.solve(problem, noise="none", rng=0)
    assert r.status == "converged", r.message
    assert abs(r.cost - ref["cost"]) <= 1e-6 * ref["cost"]
    np.testing.assert_allclose(r.u, ref["u"], rtol=0, atol=control_tolerance(paper, CASES[case], ref))
