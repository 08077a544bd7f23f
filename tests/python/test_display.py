"""Results that read well and compare as values: short reprs, notebook tables, ==, hash, pickle."""

import dataclasses
import importlib
import pickle
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import sasc
from sasc import _display

compare_module = importlib.import_module("sasc.compare")

SMALL = sasc.Problem.paper().replace(N=20)
BOUNDED = SMALL.replace(u_min=-6.0, u_max=6.0, x_min=[-np.inf, -np.inf, -1.1, -np.inf])
MAX_LINES, MAX_COLUMNS = 10, 120


def objects():
    """One of every kind of object sasc returns, in its usual and its unusual states: name -> object."""
    paper = sasc.Problem.paper()
    result = sasc.solve(SMALL, rng=0)
    ilqr = sasc.ilqr(SMALL)
    lqr = sasc.lqr(SMALL)
    zero = sasc.Policy("zero", np.zeros(SMALL.N), np.zeros((SMALL.N, 4)), np.zeros((SMALL.N, 4)))
    blows_up = sasc.Policy.feedback("bad", np.zeros(SMALL.N), -50 * lqr.K)
    first = sasc.solve(paper, rng=0, variant="open_loop", a2=1e6)  # diverges in iteration 1: empty history
    assert first.status == "diverged" and first.history.cost.size == 0
    later = sasc.solve(paper, rng=0, variant="open_loop")  # diverges in iteration 2
    assert later.status == "diverged" and later.history.cost.size > 0
    overflow = sasc.ilqr(SMALL, u_init=np.full(SMALL.N, 1e300))
    assert overflow.status == "diverged" and overflow.cost == np.inf
    huge = SMALL.replace(G=5e153 * np.eye(4), Q_w=np.eye(4))
    linear = sasc.LinearModel(np.array([[1.0, 0.1], [0.0, 1.0]]), [0.0, 0.1])
    python = sasc.Model.from_python(lambda x, u: x, lambda x: x, nx=2, nu=1, ny=2, name="identity")
    return {
        "problem": paper, "problem literal": sasc.Problem.literal(), "problem double pendulum":
            sasc.Problem.double_pendulum(), "problem bounded": BOUNDED,
        "problem linear": sasc.Problem(model=linear, x0=[1.0, 0.0], Q=np.eye(2), R=np.eye(1)),
        "settings": paper.settings, "settings literal": sasc.Problem.literal().settings,
        "result": result, "result bounded": sasc.solve(BOUNDED, rng=0), "result fresh":
            sasc.solve(SMALL, rng=0, noise="fresh", max_iter=10), "result diverged first": first,
        "result diverged later": later, "history": result.history, "history empty": first.history,
        "ilqr": ilqr, "ilqr diverged": overflow,
        "estimate": sasc.estimate(SMALL, result.y, result.u), "ekf": sasc.ekf(SMALL, result.y, result.u),
        "ekf diverged": sasc.ekf(huge, np.zeros((SMALL.N + 1, 2)), np.zeros(SMALL.N)),
        "monte carlo": sasc.monte_carlo(SMALL, result, 20, rng=0, progress=False),
        "monte carlo blown up": sasc.monte_carlo(SMALL, blows_up, 10, rng=0, progress=False),
        "monte carlo falls": sasc.monte_carlo(SMALL, zero, 10, rng=0, progress=False),
        "monte carlo mpc": sasc.monte_carlo(SMALL, sasc.mpc(SMALL, horizon=10), 1, rng=0, threads=1,
                                            progress=False),
        "simulation": sasc.simulate(SMALL, rng=0), "simulation noise-free": sasc.simulate(SMALL, rng=0, noise=False),
        "lqr": lqr, "policy": result.policy(), "policy ilqr": ilqr.policy(), "mpc": sasc.mpc(SMALL),
        "cartpole": sasc.CartPole(), "double pendulum": sasc.DoublePendulumCart(), "linear model": linear,
        "python model": python,
    }


@pytest.fixture(scope="module")
def every():
    return objects()


#: What a repr must say, by the name of the object in `objects`.
SAYS = {"result": ("converged", "cost"), "result diverged first": ("diverged", "cost inf"),
        "result diverged later": ("diverged", "cost", "last finite iterate"), "ilqr": ("converged", "cost"),
        "ilqr diverged": ("diverged", "cost inf"), "estimate": ("converged", "MSE"), "ekf diverged": ("diverged",),
        "monte carlo": ("expected cost", "seed=0"), "monte carlo blown up": ("expected cost inf", "blew up"),
        "monte carlo mpc": ("MPC",), "history empty": ("empty",), "result bounded": ("bounds", "violation"),
        "problem bounded": ("bounds",), "result fresh": ("expected cost",), "simulation": ("seed=0",),
        "simulation noise-free": ("noise-free",)}


def test_every_repr_is_short_and_shows_no_array_contents(every):
    for name, obj in every.items():
        text = repr(obj)
        lines = text.splitlines()
        assert 1 <= len(lines) <= MAX_LINES, (name, text)
        assert max(map(len, lines)) <= MAX_COLUMNS, (name, text)
        assert "array(" not in text and "[[" not in text, (name, text)
        for words in SAYS.get(name, ()):
            assert words in text, (name, words, text)


def test_the_result_repr_says_status_cost_settings_and_shapes(every):
    r = every["result"]
    text = repr(r)
    assert text.startswith(f"Result(converged after {r.iterations} iterations, cost {r.cost:.7g}, MSE {r.mse:.2g}")
    for words in ("variant=stabilized", "step_rule=newton", "estimator=sa", "noise=common", "seed=0",
                  "x_hat (21, 4)", "u (20,)"):
        assert words in text
    assert repr(every["result diverged first"]).startswith("Result(diverged in iteration 1, cost inf")


def test_settings_repr_is_the_call_that_makes_them(every):
    assert repr(sasc.Settings()) == "Settings()"
    literal = every["settings literal"]
    assert eval(repr(literal), {"Settings": sasc.Settings}) == literal  # noqa: S307 - our own text


@pytest.mark.parametrize("name", ["problem", "problem bounded", "result", "result diverged first", "ilqr",
                                  "ilqr diverged", "monte carlo", "monte carlo blown up"])
def test_notebooks_get_a_table_of_the_same_summary(every, name):
    obj = every[name]
    page = obj._repr_html_()
    assert page.startswith("<table")
    table = ET.fromstring(page)  # well-formed: every tag closed, every text escaped
    cells = [(tr[0].text, tr[1].text) for tr in table.iter("tr")]
    assert table.find("caption/b").text == type(obj).__name__ and cells
    text = " ".join(f"{k} {v}" for k, v in cells)
    if hasattr(obj, "cost") and np.ndim(obj.cost) == 0:
        assert f"{obj.cost:.7g}" in text and "cost" in text
    if hasattr(obj, "status"):
        assert obj.status in text
    if isinstance(obj, sasc.MonteCarloResult):
        assert "expected cost" in text and (f"{obj.mean:.7g}" in text)


def test_html_escapes_what_it_shows():
    model = sasc.Model.from_python(lambda x, u: 0.5 * x, lambda x: x, nx=2, nu=1, ny=2, name="<b>&amp")
    result = sasc.solve(sasc.Problem(model=model, x0=[1.0, 0.0], Q=np.eye(2), N=5), rng=0)
    page = result._repr_html_()
    assert "<b>&amp" not in page and "&lt;b&gt;&amp;amp" in page
    ET.fromstring(page)
    assert "model=<b>&amp" in repr(result)


def test_long_names_are_cut_and_the_lines_stay_short():
    policy = sasc.Policy("a very long policy name " * 20, np.zeros(5), np.zeros((5, 4)), np.zeros((5, 4)))
    text = repr(policy)
    assert "..." in text and max(map(len, text.splitlines())) <= _display.WIDTH


def test_compare_results_read_well():
    comparison = compare_module.compare(SMALL.replace(max_iter=3), episodes=4, rng=0, threads=1, progress=False)
    for obj in (comparison, *comparison.rows):
        lines = repr(obj).splitlines()
        assert len(lines) <= MAX_LINES and max(map(len, lines)) <= MAX_COLUMNS and "array(" not in repr(obj)
    assert "seed=0" in repr(comparison) and "noise-free cost" in repr(comparison.rows[0])


# --- equality and hashing ----------------------------------------------------------------------------

ARRAY_TYPES = ("result", "history", "ilqr", "estimate", "monte carlo", "simulation", "lqr", "policy")


def test_a_result_equals_itself_and_a_rerun_with_the_same_seed():
    a, b, other = sasc.solve(SMALL, rng=0), sasc.solve(SMALL, rng=0), sasc.solve(SMALL, rng=1)
    assert a == a and a == b and not a != b
    assert a != other and not a == other
    assert a != 3 and not a == "result" and a != a.history
    assert dataclasses.replace(a, elapsed_s=a.elapsed_s + 1.0) == a  # a wall time is not part of the outcome
    assert dataclasses.replace(a, message=a.message + ".") != a
    history = dataclasses.replace(a.history, cost=a.history.cost + 1e-12)
    assert dataclasses.replace(a, history=history) != a  # nested dataclasses field by field
    assert sasc.ilqr(SMALL) == sasc.ilqr(SMALL) and sasc.lqr(SMALL) == sasc.lqr(SMALL)
    mc = [sasc.monte_carlo(SMALL, a, 10, rng=s, progress=False) for s in (0, 0, 1)]
    assert mc[0] == mc[1] and mc[0] != mc[2]
    assert sasc.simulate(SMALL, rng=0) == sasc.simulate(SMALL, rng=0) != sasc.simulate(SMALL, rng=1)


@pytest.mark.parametrize("name", ARRAY_TYPES)
def test_a_copy_is_equal_and_a_changed_array_is_not(every, name):
    obj = every[name]
    arrays = [f.name for f in dataclasses.fields(obj) if isinstance(getattr(obj, f.name), np.ndarray)]
    copy = dataclasses.replace(obj, **{n: getattr(obj, n).copy() for n in arrays})
    assert copy == obj and copy is not obj
    first = getattr(obj, arrays[0])
    changed = first.astype(float) + 1.0
    assert dataclasses.replace(obj, **{arrays[0]: changed}) != obj


@pytest.mark.parametrize("name", ARRAY_TYPES + ("problem",))
def test_array_holders_are_not_hashable_and_say_so(every, name):
    obj = every[name]
    with pytest.raises(TypeError, match=f"^{type(obj).__name__} is not hashable: it holds numpy arrays; compare "
                                        "with ==, or key on id()"):
        hash(obj)
    with pytest.raises(TypeError, match="not hashable"):
        {obj}
    with pytest.raises(TypeError, match=r"key on id\(\) or result.seed"):
        hash(every["result"])


def test_scalar_only_types_stay_hashable(every):
    assert hash(every["settings"]) == hash(sasc.Settings())
    assert hash(every["mpc"]) == hash(sasc.mpc(SMALL)) and every["mpc"] == sasc.mpc(SMALL)


def test_values_equal():
    nan = np.array([1.0, np.nan])
    assert _display.values_equal(nan, nan.copy())
    assert not _display.values_equal(np.zeros(3), np.zeros((3, 1)))  # shape
    assert not _display.values_equal(np.zeros(3), np.zeros(3, dtype=bool))  # dtype kind
    assert _display.values_equal(np.zeros(3, dtype=np.int32), np.zeros(3, dtype=np.int64))
    assert not _display.values_equal(np.zeros(3), None) and not _display.values_equal(None, np.zeros(3))
    assert _display.values_equal((1.0, np.inf), (1.0, np.inf)) and not _display.values_equal((1.0,), [1.0])
    assert _display.values_equal(float("nan"), float("nan")) and _display.values_equal(None, None)


def test_problem_equality_is_the_same_rule():
    assert SMALL == SMALL.replace() and SMALL != SMALL.replace(N=21) and SMALL != 3
    assert BOUNDED != SMALL and BOUNDED == BOUNDED.replace()
    assert SMALL.replace(S=np.eye(4)) != SMALL  # an array against None


def test_a_saved_result_loads_equal(tmp_path):
    for rng, changes in ((0, {}), (3, {"noise": "fresh", "max_iter": 4}), (0, {"variant": "open_loop", "a2": 1e6})):
        result = sasc.solve(sasc.Problem.paper(), rng=rng, **changes)
        result.save(tmp_path / "r.npz")
        assert sasc.Result.load(tmp_path / "r.npz") == result
    bounded = sasc.solve(BOUNDED, rng=0)
    bounded.save(tmp_path / "b.npz")
    assert sasc.Result.load(tmp_path / "b.npz") == bounded


def test_models_problems_and_results_pickle(every):
    for name in ("cartpole", "double pendulum"):
        model = every[name]
        back = pickle.loads(pickle.dumps(model))
        assert type(back) is type(model) and repr(back) == repr(model)
    for name in ("problem", "problem double pendulum", "problem bounded", "result", "result diverged first", "ilqr",
                 "monte carlo", "simulation", "policy", "lqr", "estimate"):
        obj = every[name]
        assert pickle.loads(pickle.dumps(obj)) == obj, name
