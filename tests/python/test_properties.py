"""Property-based tests over the Python API (hypothesis): random shapes, dtypes, values (NaN, inf,
huge, tiny, negative) and configurations. The only outcomes allowed are a result whose status is
converged / max_iterations / diverged and whose arrays and numbers are all finite (except the
numbers of a diverged run without a finite iterate, which are +inf), or a ValueError / TypeError
with a message. Anything else (another exception, a warning, which pytest
turns into an error here, a crash, a NaN in a result) fails the test.

The profile (conftest.py) is derandomized, so CI runs the same examples every time."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sasc
from sasc.problem import _dump_toml

STATUSES = {"converged", "max_iterations", "diverged"}
PAPER = sasc.Problem.paper()  # frozen: safe to share between examples

# --- values -------------------------------------------------------------------------------------

def mostly(valid, bad):
    """`valid` about five times out of six, otherwise `bad`."""
    return st.tuples(st.integers(0, 5), valid, bad).map(lambda t: t[2] if t[0] == 0 else t[1])


SPECIAL = [0.0, -0.0, 1.0, -1.0, 5e-324, 1e-300, -1e-300, 1e-12, 1e10, 1e11, 1e150, 1e300, -1e300, 1.7e308,
           -1.7e308, math.nan, math.inf, -math.inf]
floats = st.one_of(st.sampled_from(SPECIAL), st.floats(-10.0, 10.0), st.floats(allow_nan=True, allow_infinity=True))
positive = mostly(st.one_of(st.sampled_from([5e-324, 1e-300, 1e-8, 0.05, 0.3, 1.0, 9.81, 1e8, 1e300]),
                            st.floats(1e-3, 1e3)),
                  st.sampled_from([0.0, -1.0, math.nan, math.inf, -math.inf]))
not_numbers = st.sampled_from([None, "0.5", b"1", True, False, [1.0], {"a": 1}, 1j, 10**400, -(10**400), object()])
scalars = st.one_of(floats, st.integers(-10**6, 10**6), not_numbers)

DTYPES = [np.float64, np.float32, np.float16, np.int64, np.int8, np.uint8, np.bool_, np.complex128, "U3",
          "datetime64[D]", object]


@st.composite
def arrays(draw, shapes):
    """An array of a random dtype and a shape from `shapes` (float64 ones carry NaN, inf, huge)."""
    shape = draw(shapes)
    dtype = draw(st.sampled_from(DTYPES))
    if dtype is np.float64:
        return draw(hnp.arrays(np.float64, shape, elements=floats))
    if dtype is object:
        return draw(hnp.arrays(object, shape, elements=st.one_of(floats, st.integers(-10**400, 10**400), st.none(),
                                                                 BOOLS, st.sampled_from(["1.5", b"2"]))))
    return draw(hnp.arrays(dtype, shape))


BOOLS = st.sampled_from([True, False, np.True_, np.False_])


@st.composite
def with_a_bool(draw, shape):
    """A nested list of floats of `shape` with one entry a bool (Python or numpy): numpy makes it
    float64, so only a look at the entries tells (it used to be read as 1.0 or 0.0)."""
    a = draw(hnp.arrays(np.float64, shape, elements=st.floats(-10.0, 10.0))).tolist()
    index = draw(st.tuples(*(st.integers(0, n - 1) for n in shape)))
    row = a
    for i in index[:-1]:
        row = row[i]
    row[index[-1]] = draw(BOOLS)
    return draw(st.sampled_from([a, tuple(a)]))


def shapes_near(*shapes):
    return st.one_of(st.sampled_from(list(shapes)), hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5))


def inputs(*shapes):
    """Anything a caller might pass where an array of one of `shapes` is expected."""
    good = st.one_of(*(hnp.arrays(np.float64, s, elements=floats) for s in shapes))
    mixed = [with_a_bool(s) for s in shapes if s and all(s)]
    return st.one_of(good, good.map(lambda a: a.tolist()), *mixed, arrays(shapes_near(*shapes)), scalars)


@st.composite
def psd(draw, n):
    """A symmetric positive (semi-)definite n x n matrix, at a scale from 1e-300 to 1e300."""
    scale = draw(st.sampled_from([1e-300, 1e-12, 1e-5, 0.2, 1.0, 1e5, 1e150, 1e300]))
    L = draw(hnp.arrays(np.float64, (n, n), elements=st.floats(-2.0, 2.0)))
    return scale * (L @ L.T + draw(st.sampled_from([0.0, 1e-3, 1.0])) * np.eye(n))


def covariances(n):
    """Mostly positive (semi-)definite matrices; sometimes not symmetric, negative, or anything at all."""
    return st.one_of(psd(n), psd(n).map(lambda M: M + np.triu(np.ones((n, n)), 1)), psd(n).map(lambda M: -M),
                     inputs((n, n)))


# --- outcome checks -----------------------------------------------------------------------------

def outcome(fn):
    """fn() or None when it raised ValueError/TypeError with a message; anything else propagates."""
    try:
        result = fn()
    except (ValueError, TypeError) as exc:
        assert str(exc).strip(), f"{type(exc).__name__} without a message"
        event(type(exc).__name__)
        return None
    event(f"result, status {result.status}" if hasattr(result, "status") else "result")
    return result


#: Per result type: the numbers that are +inf when there is no finite iterate, and how to tell.
NO_ITERATE_NUMBERS = {
    sasc.Result: (("cost", "mse", "mse_true", "est_rmse", "est_rmse_total", "cost_mean", "cost_std"),
                  lambda r: r.history.cost.size == 0),
    sasc.IlqrResult: (("cost",), lambda r: r.cost_history.size == 0),
}


def assert_finite(value, where="result"):
    """Every array and number reachable in a result is finite (History.du[0] is inf by definition),
    except the NO_ITERATE_NUMBERS of a diverged run without a finite iterate, which are +inf."""
    if isinstance(value, (bool, str, int)) or value is None:
        return
    if isinstance(value, float):
        assert math.isfinite(value), where
    elif isinstance(value, np.ndarray):
        assert value.dtype == np.float64, where
        assert np.all(np.isfinite(value)), where
    elif isinstance(value, (tuple, list)):
        for i, v in enumerate(value):
            assert_finite(v, f"{where}[{i}]")
    elif isinstance(value, dict):
        for k, v in value.items():
            assert_finite(v, f"{where}[{k!r}]")
    elif isinstance(value, sasc.History):
        for f in dataclasses.fields(value):
            a = getattr(value, f.name)
            if f.name == "du":
                assert a.size == 0 or np.isinf(a[0]), where
                a = a[1:]
            if f.name == "mixing":  # a count: integers from 0 to the Anderson depth
                assert np.issubdtype(a.dtype, np.integer) and np.all((a >= 0) & (a <= 8)), where
                continue
            assert_finite(a, f"{where}.{f.name}")
    elif dataclasses.is_dataclass(value):
        if hasattr(value, "status"):
            assert value.status in STATUSES, value.status
            assert value.message
        no_iterate = NO_ITERATE_NUMBERS.get(type(value), ((), None))
        for f in dataclasses.fields(value):
            field = getattr(value, f.name)
            if f.name in no_iterate[0] and no_iterate[1](value):
                # A diverged run with no finite iterate has no cost (or MSE): +inf, never NaN or 0.
                assert value.status == "diverged" and np.all(np.asarray(field) == math.inf), f"{where}.{f.name}"
                continue
            assert_finite(field, f"{where}.{f.name}")
    else:
        raise AssertionError(f"{where}: unexpected {type(value).__name__}")


# --- the model ------------------------------------------------------------------------------------

@given(x=inputs((4,), (3, 4)), u=inputs((), (3,)), method=st.sampled_from(["step", "continuous", "jacobians"]))
def test_model_methods(x, u, method):
    result = outcome(lambda: getattr(sasc.CartPole(), method)(x, u))
    if result is not None:
        assert_finite(result)


@given(x=inputs((4,), (2, 4)))
def test_model_energy(x):
    result = outcome(lambda: sasc.CartPole().energy(x))
    if result is not None:
        assert_finite(np.asarray(result, dtype=float))


@given(M=st.one_of(positive, scalars), m=positive, l=positive, g=positive, tau=st.one_of(positive, scalars),
       integrator=st.one_of(st.sampled_from(["euler", "rk4", "RK4", "", "midpoint"]), scalars))
def test_model_parameters(M, m, l, g, tau, integrator):
    model = outcome(lambda: sasc.CartPole(M=M, m=m, l=l, g=g, tau=tau, integrator=integrator))
    if model is not None:
        assert all(math.isfinite(v) and v > 0 for v in (model.M, model.m, model.l, model.g, model.tau))
        result = outcome(lambda: model.jacobians(np.zeros(4), 0.0))
        if result is not None:
            assert_finite(result)


# --- configuration --------------------------------------------------------------------------------

SCALAR_FIELDS = ["M", "m", "l", "g", "tau", "R", "N"]
ARRAY_FIELDS = {"x0": (4,), "M0": (4, 4), "G": (4, 4), "Q_w": (4, 4), "R_eta": (2, 2), "Q": (4, 4), "S": (4, 4)}
SETTINGS = {
    "variant": st.sampled_from(["stabilized", "open_loop", "closed", 1]),
    "step_rule": st.sampled_from(["newton", "adam", "gradient", "Newton"]),
    "estimator_step": st.sampled_from(["newton", "adam", "gradient", None]),
    "gain": st.sampled_from(["constant", "spall", "decay"]),
    "estimator_gain": st.sampled_from(["constant", "spall"]),
    "a1": st.one_of(positive, scalars),
    "a2": st.one_of(positive, scalars),
    "spall_A": st.one_of(positive, scalars),
    "spall_alpha": st.one_of(positive, scalars),
    "eps": st.one_of(positive, scalars),
    "max_iter": st.one_of(st.integers(-2, 6), st.sampled_from([10**6, 10**6 + 1, 10**30]), scalars),
}


@st.composite
def field_changes(draw):
    """A few Problem or Settings fields, each set to a random (often bad) value."""
    changes = {}
    for name in draw(st.lists(st.sampled_from(SCALAR_FIELDS + list(ARRAY_FIELDS) + list(SETTINGS)), max_size=4)):
        if name in ARRAY_FIELDS:
            n = ARRAY_FIELDS[name][0]
            changes[name] = draw(inputs(ARRAY_FIELDS[name]) if name in ("x0", "G") else covariances(n))
        elif name in SETTINGS:
            changes[name] = draw(SETTINGS[name])
        elif name == "N":
            changes[name] = draw(st.one_of(st.integers(-3, 8), st.sampled_from([10**6 + 1, 10**12]), scalars))
        else:
            changes[name] = draw(st.one_of(positive, scalars))
    return changes


@given(changes=field_changes())
def test_problem_and_settings_fields(changes):
    problem = outcome(lambda: PAPER.replace(**changes))
    if problem is not None:
        for name in ARRAY_FIELDS:
            value = getattr(problem, name)
            if value is not None:
                assert value.shape == ARRAY_FIELDS[name] and np.all(np.isfinite(value)) and not value.flags.writeable
        assert 1 <= problem.N <= sasc.problem.MAX_HORIZON
        assert 1 <= problem.settings.max_iter <= sasc.problem.MAX_ITERATIONS


@given(field=st.sampled_from(list(ARRAY_FIELDS)), data=st.data())
def test_a_bool_among_numbers_is_refused(field, data):
    value = data.draw(with_a_bool(ARRAY_FIELDS[field]))
    with pytest.raises(TypeError, match=rf"^{field} must be an array of real numbers with shape .*, found a bool"):
        PAPER.replace(**{field: value})
    N = data.draw(st.integers(1, 3))
    parts = {"u_ff": np.zeros(N), "K": np.zeros((N, 4)), "x_ref": np.zeros((N, 4))}
    name = data.draw(st.sampled_from(list(parts)))
    parts[name] = data.draw(with_a_bool(parts[name].shape))
    with pytest.raises(TypeError, match=rf"^policy {name} must be an array of real numbers.*, (found a bool|got dtype bool)"):
        sasc.Policy("p", **parts)


@given(x=st.one_of(with_a_bool((4,)), with_a_bool((3, 4))), data=st.data())
def test_a_bool_among_numbers_is_refused_by_the_core(x, data):
    u = 0.0 if len(x) == 4 else np.zeros(3)
    with pytest.raises(ValueError, match=r"^x must be an array of real numbers, found a bool \((True|False)\) at \["):
        sasc.CartPole().step(x, u)
    N = PAPER.N
    with pytest.raises(ValueError, match=r"^u must be an array of real numbers, found a bool"):
        sasc.simulate(PAPER, data.draw(with_a_bool((N,))), rng=0)
    with pytest.raises(ValueError, match=r"^y must be an array of real numbers, found a bool"):
        sasc.estimate(PAPER, data.draw(with_a_bool((N + 1, 2))), np.zeros(N))


@given(kwargs=st.fixed_dictionaries({}, optional={k: v for k, v in SETTINGS.items()}))
def test_settings_constructor(kwargs):
    s = outcome(lambda: sasc.Settings(**kwargs))
    if s is not None:
        assert s.a1 > 0 and s.a2 > 0 and s.eps > 0 and s.max_iter >= 1 and math.isfinite(s.spall_alpha)


toml_values = st.recursive(
    st.one_of(st.booleans(), st.integers(-2**63, 2**63 - 1), floats, st.text(max_size=5)),
    lambda inner: st.lists(inner, max_size=5), max_leaves=20)
toml_tables = st.dictionaries(
    st.sampled_from(SCALAR_FIELDS + list(ARRAY_FIELDS) + ["integrator", "bogus"]), toml_values, max_size=4)


@given(top=toml_tables, settings_table=st.one_of(st.none(), st.dictionaries(
    st.sampled_from(list(SETTINGS) + ["steps"]), toml_values, max_size=3)), junk=st.binary(max_size=40))
@settings(max_examples=150)
def test_from_toml(tmp_path_factory, top, settings_table, junk):
    folder = tmp_path_factory.mktemp("toml")
    data = dict(top)
    if settings_table is not None:
        data["settings"] = settings_table
    files = [folder / "structured.toml", folder / "junk.toml"]
    files[0].write_text(_dump_toml(data))
    files[1].write_bytes(junk)
    for path in files:
        try:
            problem = sasc.Problem.from_toml(path)
        except ValueError as exc:
            assert str(path) in str(exc), str(exc)  # every configuration error names the file
        else:
            assert isinstance(problem, sasc.Problem)


# --- solvers ----------------------------------------------------------------------------------------

# Valid but often extreme values, so that most solves run and some diverge or overflow.
extreme = st.one_of(st.floats(-2.0, 2.0), st.sampled_from([0.0, 1e-300, 1e11, -1e11, 1e150, 1e300, -1e300]))
VALID = {
    "M": positive, "m": positive, "l": positive, "g": positive, "tau": positive, "R": positive,
    "x0": hnp.arrays(np.float64, (4,), elements=extreme),
    "G": hnp.arrays(np.float64, (4, 4), elements=extreme),
    "M0": psd(4), "Q_w": psd(4), "R_eta": psd(2), "Q": psd(4), "S": psd(4),
    "integrator": st.sampled_from(["euler", "rk4"]),
    "variant": st.sampled_from(["stabilized", "open_loop"]),
    "step_rule": st.sampled_from(["newton", "adam", "gradient"]),
    "estimator_step": st.sampled_from(["newton", "adam", "gradient"]),
    "gain": st.sampled_from(["constant", "spall"]),
    "estimator_gain": st.sampled_from(["constant", "spall"]),
    "a1": positive, "a2": positive, "eps": positive,
    "spall_A": st.sampled_from([0.0, 10.0, 1e300]), "spall_alpha": positive,
}


@st.composite
def small_problems(draw):
    """A problem with a short horizon and a low iteration cap (each solve takes milliseconds), with
    up to four fields set to valid but often extreme values; None when those are refused."""
    changes = {}
    for name in draw(st.lists(st.sampled_from(list(VALID)), max_size=4, unique=True)):
        changes[name] = draw(VALID[name])
    changes["N"] = draw(st.integers(1, 6))
    changes["max_iter"] = draw(st.integers(1, 6))
    return outcome(lambda: PAPER.replace(**changes))


@given(problem=small_problems(), rng=mostly(st.integers(0, 2**64 - 1), st.one_of(st.integers(-5, -1), scalars)),
       noise=mostly(st.sampled_from([True, False, "common", "fresh", "none"]), scalars),
       random_x0=mostly(st.booleans(), scalars))
@settings(max_examples=400)
def test_solve(problem, rng, noise, random_x0):
    if problem is None:
        event("invalid problem")
        return
    result = outcome(lambda: sasc.solve(problem, rng=rng, noise=noise, random_x0=random_x0))
    if result is not None:
        assert result.iterations <= problem.settings.max_iter
        assert result.u.shape == (problem.N,) and result.x_hat.shape == (problem.N + 1, 4)
        assert_finite(result)
        # One entry per completed iteration; a diverged iteration completes none.
        assert result.history.cost.size == result.iterations - (result.status == "diverged") >= 0
        assert result.history.cost.size == 0 or result.cost == result.history.cost[-1]


@pytest.mark.parametrize("estimator", [sasc.estimate, sasc.ekf], ids=["estimate", "ekf"])
@given(problem=small_problems(), data=st.data())
def test_estimate(estimator, problem, data):
    if problem is None:
        return
    y = data.draw(mostly(hnp.arrays(np.float64, (problem.N + 1, 2), elements=extreme),
                         inputs((problem.N + 1, 2), (problem.N, 2))))
    u = data.draw(mostly(hnp.arrays(np.float64, problem.N, elements=extreme), inputs((problem.N,), (problem.N + 1,))))
    result = outcome(lambda: estimator(problem, y, u))
    if result is not None:
        assert_finite(result)


@given(problem=small_problems(), data=st.data(), rng=mostly(st.integers(0, 2**64 - 1), scalars))
def test_simulate(problem, data, rng):
    if problem is None:
        return
    u = data.draw(mostly(st.one_of(st.none(), hnp.arrays(np.float64, problem.N, elements=extreme)),
                         inputs((problem.N,), (problem.N + 1,))))
    result = outcome(lambda: sasc.simulate(problem, u, rng=rng))
    if result is not None:
        assert result.x.shape == (problem.N + 1, 4)
        assert_finite(result)


@given(problem=small_problems(), data=st.data(),
       max_iter=mostly(st.integers(1, 4), st.one_of(st.integers(-1, 0), st.just(10**6 + 1), scalars)),
       tol=mostly(positive, scalars))
def test_ilqr(problem, data, max_iter, tol):
    if problem is None:
        return
    u_init = data.draw(mostly(st.one_of(st.none(), hnp.arrays(np.float64, problem.N, elements=extreme)),
                              inputs((problem.N,), (problem.N + 1,))))
    result = outcome(lambda: sasc.ilqr(problem, u_init, max_iter=max_iter, tol=tol))
    if result is not None:
        assert result.x.shape == (problem.N + 1, 4) and result.K.shape == (problem.N, 4)
        assert_finite(result)
        assert result.cost_history.size == result.iterations + 1 - (result.status == "diverged")
        assert result.cost_history.size == 0 or result.cost == result.cost_history[-1]


@given(problem=small_problems(), data=st.data())
def test_cost_and_gradient(problem, data):
    if problem is None:
        return
    v = data.draw(mostly(hnp.arrays(np.float64, problem.N, elements=extreme), inputs((problem.N,), (problem.N + 1,))))
    result = outcome(lambda: sasc.cost_and_gradient(problem, v))
    if result is not None:
        assert_finite(result)


# --- baselines and Monte Carlo ---------------------------------------------------------------------

@given(problem=small_problems(), data=st.data(),
       episodes=mostly(st.integers(1, 40), st.one_of(st.integers(-2, 0), scalars)),
       threads=mostly(st.integers(1, 3), st.one_of(st.integers(-1, 0), scalars)),
       estimator=mostly(st.sampled_from(["sa", "ekf"]), st.one_of(st.just("ukf"), scalars)),
       fall_limit=mostly(positive, scalars))
def test_monte_carlo(problem, data, episodes, threads, estimator, fall_limit):
    if problem is None:
        return
    N = problem.N
    parts = [data.draw(mostly(hnp.arrays(np.float64, shape, elements=extreme), inputs(shape, (N + 1,) + shape[1:])))
             for shape in ((N,), (N, 4), (N, 4))]

    def run():
        policy = sasc.Policy("p", *parts)
        return sasc.monte_carlo(problem, policy, episodes, threads=threads, estimator=estimator,
                                fall_limit=fall_limit, progress=False, rng=0)

    result = outcome(run)
    if result is None:
        return
    # Documented: +inf marks a non-finite episode (and the expected cost then; the finite-episode
    # statistics when no episode is finite);
    # NaN never appears, and finite episodes have finite numbers.
    for name in ("cost", "est_rmse", "x_mean", "x_std", "u_mean", "u_std"):
        assert not np.isnan(getattr(result, name)).any(), name
    assert np.all(np.isfinite(result.cost[result.finite])) and np.all(np.isinf(result.cost[~result.finite]))
    assert not any(math.isnan(v) for v in (result.mean, result.std, *result.ci95, result.mean_finite,
                                           result.std_finite, *result.ci95_finite, result.fall_rate,
                                           result.nonfinite_rate))
    assert result.finite.all() == math.isfinite(result.mean)  # the expected cost: inf once an episode blew up
    assert result.finite.any() == math.isfinite(result.mean_finite)
