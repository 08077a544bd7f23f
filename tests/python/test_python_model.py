"""PythonModel and DynamicModel (bind_dynamic_model.cpp): the numpy cart-pole against sasc.CartPole,
every error message, Python exceptions through C++ with the GIL released, and the lifetime of the
Python callables when C++ copies and drops the model without the GIL."""

import gc
import re
import subprocess
import sys
import textwrap
import traceback
import weakref

import numpy as np
import pytest

import numpy_cartpole
import sasc
from conftest import signal_when_ready
from sasc import _core

X = np.array([0.1, 0.2, 0.3, 0.4])
U = np.array([0.5])
POINT = "x = (0.1, 0.2, 0.3, 0.4), u = (0.5,)"


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-3.1, 3.1, n), rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n)])
    return x, rng.uniform(-20, 20, n)


def rel(a, b):
    return np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))


def model_of(f=None, h=None, **kw):
    """A 4-state, 1-control, 2-output PythonModel with the numpy cart-pole's functions unless replaced."""
    return _core.PythonModel(f or numpy_cartpole.step, h or numpy_cartpole.output, 4, 1, 2, **kw)


# The ways a model's function is reached: the bound method, and C++ with the GIL released (as a
# solver calls it), in the calling thread or in a new C++ thread.
def direct(model, what, x=X, u=U):
    if what == "step":
        return model.step(x, u)
    if what == "jacobians":
        return model.jacobians(x, u)
    return getattr(model, what)(x)


def released(model, what, x=X, u=U):
    return _core._exercise_model(model, x, u, what=what)[0]


def in_cpp_thread(model, what, x=X, u=U):
    return _core._exercise_model(model, x, u, what=what, thread=True)[0]


PATHS = pytest.mark.parametrize("call", [direct, released, in_cpp_thread], ids=["direct", "gil_released", "cpp_thread"])


# --- the numpy cart-pole against the C++ one -----------------------------------------------------

@PATHS
def test_step_and_output_match_cartpole(call):
    model, cp = numpy_cartpole.make_model(), sasc.CartPole()
    x, u = random_states(100, 1)
    for xi, ui in zip(x, u):
        np.testing.assert_allclose(call(model, "step", xi, ui), cp.step(xi, ui), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(call(model, "output", xi), xi[[0, 2]])


@pytest.mark.parametrize("analytic", [True, False], ids=["given", "central_differences"])
@PATHS
def test_jacobians_match_cartpole(call, analytic):
    model = numpy_cartpole.make_model(jacobians=analytic, output_jacobian=analytic)
    cp = sasc.CartPole(M=0.6, m=0.3, l=0.35, g=9.81, tau=0.05)
    x, u = random_states(100, 2)
    for xi, ui in zip(x, u):
        A, B = call(model, "jacobians", xi, ui)
        A_ref, B_ref = cp.jacobians(xi, ui)
        assert A.shape == (4, 4) and B.shape == (4, 1)
        assert rel(A, A_ref) < 1e-6 and rel(B, B_ref) < 1e-6
        C = call(model, "output_jacobian", xi)
        assert C.shape == (2, 4) and rel(C, cp.C) < 1e-9


def test_other_parameters_are_passed_through():
    model, cp = numpy_cartpole.make_model(M=1.0, l=0.5, tau=0.01), sasc.CartPole(M=1.0, l=0.5, tau=0.01)
    x, u = random_states(20, 3)
    for xi, ui in zip(x, u):
        np.testing.assert_allclose(model.step(xi, ui), cp.step(xi, ui), rtol=0, atol=1e-12)
        assert rel(model.jacobians(xi, ui)[0], cp.jacobians(xi, ui)[0]) < 1e-9


def test_properties_and_repr():
    model = numpy_cartpole.make_model()
    assert isinstance(model, _core.DynamicModel)
    assert (model.nx, model.nu, model.ny, model.name) == (4, 1, 2, "numpy_cartpole")
    assert model.x_eq.shape == (4,) and model.u_eq.shape == (1,) and not model.x_eq.any() and not model.u_eq.any()
    assert model.has_equilibrium and not model.linear_output
    assert repr(model) == ("PythonModel(name='numpy_cartpole', nx=4, nu=1, ny=2, jacobians=given, "
                           "output_jacobian=given)")
    fd = numpy_cartpole.make_model(jacobians=False, output_jacobian=False, equilibrium=False, name="fd")
    assert not fd.has_equilibrium
    assert repr(fd) == ("PythonModel(name='fd', nx=4, nu=1, ny=2, jacobians=central differences, "
                        "output_jacobian=central differences)")


def test_arguments_are_fresh_float64_arrays():
    seen = []

    def f(x, u):
        seen.append((x.dtype, x.shape, u.shape, x.flags.writeable))
        x[0] = 99.0  # the solver's buffer is not the user's
        return x

    model = model_of(f)
    x = X.copy()
    out = model.step(x, 0.5)
    assert seen == [(np.float64, (4,), (1,), True)]
    np.testing.assert_array_equal(x, X)
    assert out[0] == 99.0


def test_results_of_other_layouts_and_numeric_types_are_accepted():
    A_ref, B_ref = numpy_cartpole.jacobians(X, U)
    views = [
        lambda x, u: (np.asfortranarray(A_ref), B_ref.tolist()),  # Fortran order, nested lists
        lambda x, u: (np.ascontiguousarray(A_ref.T).T, B_ref.astype(np.float32)),  # a transposed view
        lambda x, u: (A_ref[::-1][::-1], B_ref.astype(">f8")),  # negative strides, big-endian
    ]
    for jac in views:
        A, B = model_of(jacobians=jac).jacobians(X, U)
        np.testing.assert_array_equal(A, A_ref)
        np.testing.assert_allclose(B, B_ref, rtol=1e-7)
    ints = model_of(lambda x, u: [1, 2, 3, np.int64(4)])
    np.testing.assert_array_equal(ints.step(X, U), [1, 2, 3, 4])
    # A scalar is an array of one entry where one is expected (ny = 1).
    one = _core.PythonModel(lambda x, u: x, lambda x: x[0] * 2, 2, 1, 1)
    np.testing.assert_array_equal(one.output([1.5, 0.0]), [3.0])


def test_inputs_to_the_methods_are_checked():
    model = numpy_cartpole.make_model()
    with pytest.raises(ValueError, match=re.escape("x must have shape (4,), got (3,)")):
        model.step(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match=re.escape("u must have shape (1,), got (2,)")):
        model.step(np.zeros(4), np.zeros(2))
    with pytest.raises(ValueError, match="x must be finite"):
        model.output([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match=re.escape("x must have shape (4,), got (4, 1)")):
        _core._exercise_model(model, np.zeros((4, 1)), 0.0)
    with pytest.raises(ValueError, match="what must be 'step', 'jacobians', 'output' or 'output_jacobian'"):
        _core._exercise_model(model, X, U, what="nothing")


# --- construction --------------------------------------------------------------------------------

def test_the_equilibrium_is_checked():
    model = model_of(equilibrium=(np.zeros(4), 0.0))
    assert model.has_equilibrium
    with pytest.raises(ValueError, match=re.escape(
            "equilibrium: (x_eq, u_eq) is not an equilibrium: |f(x_eq, u_eq) - x_eq|_inf = 0.")):
        model_of(equilibrium=(np.zeros(4), [1.0]))
    with pytest.raises(ValueError, match=re.escape(  # f's own message, though f's non-finite values are not errors
            "equilibrium: (x_eq, u_eq) is not an equilibrium: f(x, u) returned a non-finite value at index 2 (nan) "
            "for x = (0, 0, 0, 0), u = (0,)")):
        model_of(nan_at(2), equilibrium=(np.zeros(4), 0.0))
    with pytest.raises(ValueError, match=re.escape("equilibrium: x_eq must have shape (4,), got (3,)")):
        model_of(equilibrium=(np.zeros(3), [0.0]))
    with pytest.raises(ValueError, match=re.escape("equilibrium: u_eq must have shape (1,), got (2,)")):
        model_of(equilibrium=(np.zeros(4), np.zeros(2)))
    with pytest.raises(ValueError, match=re.escape("equilibrium must be a pair (x_eq, u_eq) or None, got ndarray "
                                                   "of length 4")):
        model_of(equilibrium=np.zeros(4))
    with pytest.raises(ValueError, match=re.escape("equilibrium: x_eq must be finite")):
        model_of(equilibrium=([np.inf, 0, 0, 0], [0.0]))


@pytest.mark.parametrize("kwargs, error, message", [
    ({"f": 1}, TypeError, "f must be callable as f(x, u) -> x_next, got int"),
    ({"h": None}, TypeError, "h must be callable as h(x) -> y, got NoneType"),
    ({"jacobians": "A"}, TypeError, "jacobians must be callable as jacobians(x, u) -> (A, B) or None, got str"),
    ({"output_jacobian": 1.0}, TypeError, "output_jacobian must be callable as output_jacobian(x) -> C or None, got float"),
    ({"nx": 0}, ValueError, "nx must be >= 1, got 0"),
    ({"nu": -2}, ValueError, "nu must be >= 1, got -2"),
    ({"ny": 10**30}, ValueError, "ny must be <= 1000, got " + str(10**30)),
    ({"ny": -10**30}, ValueError, "ny must be >= 1, got " + str(-10**30)),
    ({"nx": 4.0}, TypeError, "nx must be an int, got float"),
    ({"nu": True}, TypeError, "nu must be an int, got bool"),
    ({"name": 3}, TypeError, "name must be a str, got int"),
    ({"name": ""}, ValueError, "name must not be empty"),
])
def test_constructor_errors_name_the_parameter(kwargs, error, message):
    args = {"f": numpy_cartpole.step, "h": numpy_cartpole.output, "nx": 4, "nu": 1, "ny": 2, **kwargs}
    with pytest.raises(error, match="^" + re.escape(message)):
        _core.PythonModel(**args)


def test_numpy_integers_are_sizes():
    assert _core.PythonModel(numpy_cartpole.step, numpy_cartpole.output, np.int64(4), 1, np.uint8(2)).nx == 4


# --- what a function returns ---------------------------------------------------------------------

def nan_at(i, v=np.nan):
    def f(x, u):
        out = numpy_cartpole.step(x, u)
        out[i] = v
        return out
    return f


def a_with(entry, v=np.nan):
    def jac(x, u):
        A, B = numpy_cartpole.jacobians(x, u)
        A[entry] = v
        return A, B
    return jac


RESULT_ERRORS = [
    # (model arguments, what is called, the message)
    ({"f": lambda x, u: x[:3]}, "step", "f(x, u) must return an array of shape (4,), got shape (3,)"),
    ({"f": lambda x, u: x[:, None]}, "step", "f(x, u) must return an array of shape (4,), got shape (4, 1)"),
    ({"f": lambda x, u: None}, "step", "f(x, u) must return an array of shape (4,), got None"),
    ({"f": lambda x, u: 1.0}, "step", "f(x, u) must return an array of shape (4,), got shape ()"),
    ({"h": lambda x: x}, "output", "h(x) must return an array of shape (2,), got shape (4,)"),
    ({"jacobians": lambda x, u: np.eye(4)}, "jacobians", "jacobians(x, u) must return a pair (A, B), got a ndarray"),
    ({"jacobians": lambda x, u: (np.eye(4),) * 3}, "jacobians",
     "jacobians(x, u) must return a pair (A, B), got a tuple of length 3"),
    ({"jacobians": lambda x, u: (np.eye(4), np.zeros(4))}, "jacobians",
     "jacobians(x, u) must return B of shape (4, 1), got shape (4,)"),
    ({"jacobians": lambda x, u: (np.eye(3), np.zeros((4, 1)))}, "jacobians",
     "jacobians(x, u) must return A of shape (4, 4), got shape (3, 3)"),
    ({"output_jacobian": lambda x: np.zeros((4, 2))}, "output_jacobian",
     "output_jacobian(x) must return an array of shape (2, 4), got shape (4, 2)"),
    # not real numbers
    ({"f": lambda x, u: x + 1j}, "step", "f(x, u) must return real numbers, got an array of dtype complex128"),
    ({"f": lambda x, u: x > 0}, "step", "f(x, u) must return real numbers, got an array of dtype bool"),
    ({"f": lambda x, u: [1.0, True, 0.0, 0.0]}, "step", "f(x, u) must return real numbers, got a bool at index [1]"),
    ({"f": lambda x, u: [1.0, None, 0.0, 0.0]}, "step",
     "f(x, u) must return real numbers, got a NoneType (None) at index 1"),
    ({"f": lambda x, u: np.array([1.0, "a", 0, 0], dtype=object)}, "step",
     "f(x, u) must return real numbers, got a str ('a') at index 1"),
    ({"f": lambda x, u: ["1", "2", "3", "4"]}, "step", "f(x, u) must return real numbers, got an array of dtype <U1"),
    # issue 22: a timedelta64 among floats (an object array) was cast to its count
    ({"f": lambda x, u: np.array([1.0, np.timedelta64(5, "s"), 0.0, 0.0], dtype=object)}, "step",
     "f(x, u) must return real numbers, got a timedelta64 (np.timedelta64(5,'s')) at index 1"),
    ({"f": lambda x, u: [1.0, np.timedelta64(5, "s"), 0.0, 0.0]}, "step",
     "f(x, u) must return real numbers, got a timedelta64 (np.timedelta64(5,'s')) at index 1"),
    ({"f": lambda x, u: [1.0, [2.0, 3.0], 0.0, 0.0]}, "step",
     "f(x, u) must return an array of shape (4,), got a list that is not an array of numbers ("),
    ({"jacobians": lambda x, u: (np.eye(4), np.zeros((4, 1), complex))}, "jacobians",
     "jacobians(x, u) must return real numbers, got B as an array of dtype complex128"),
    ({"output_jacobian": lambda x: np.array([[1, 0, 0, 0], [0, 0, 1, None]], dtype=object)}, "output_jacobian",
     "output_jacobian(x) must return real numbers, got a NoneType (None) at index (1, 3)"),
]


# Not finite: the function, the index, the value and the point. The model's own methods refuse such a
# result; a solver gets it as it is, as it gets a compiled model's overflow (issue 22, item 19).
NON_FINITE_RESULTS = [
    # (model arguments, what is called, the message of the method, the entries of the results that are not
    # finite: (which result, index))
    ({"f": nan_at(2)}, "step", f"f(x, u) returned a non-finite value at index 2 (nan) for {POINT}", [(0, 2)]),
    ({"f": nan_at(0, -np.inf)}, "jacobians", "f(x, u) returned a non-finite value at index 0 (-inf) for x = (",
     [(0, (0, slice(None))), (1, (0, slice(None)))]),  # central differences: row 0 of A and of B
    ({"h": lambda x: [x[0], np.inf]}, "output",
     "h(x) returned a non-finite value at index 1 (inf) for x = (0.1, 0.2, 0.3, 0.4)", [(0, 1)]),
    ({"jacobians": a_with((1, 0))}, "jacobians",
     f"jacobians(x, u) returned a non-finite value in A at index (1, 0) (nan) for {POINT}", [(0, (1, 0))]),
    ({"output_jacobian": lambda x: [[1, 0, 0, 0], [0, 0, np.nan, 0]]}, "output_jacobian",
     "output_jacobian(x) returned a non-finite value at index (1, 2) (nan) for x = (0.1, 0.2, 0.3, 0.4)", [(0, (1, 2))]),
]


@pytest.mark.parametrize("kwargs, what, message, entries", NON_FINITE_RESULTS)
def test_the_methods_refuse_a_non_finite_result_naming_the_function(kwargs, what, message, entries):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        direct(model_of(**kwargs), what)


@pytest.mark.parametrize("kwargs, what, message, entries", NON_FINITE_RESULTS)
@pytest.mark.parametrize("call", [released, in_cpp_thread], ids=["gil_released", "cpp_thread"])
def test_a_solver_gets_a_non_finite_result_as_it_is(call, kwargs, what, message, entries):
    result = call(model_of(**kwargs), what)
    arrays = result if isinstance(result, tuple) else (result,)
    bad = [np.zeros(a.shape, bool) for a in arrays]
    for which, index in entries:
        bad[which][index] = True
    for a, b in zip(arrays, bad):
        np.testing.assert_array_equal(np.isfinite(a), ~b)  # just those entries, the others finite


@pytest.mark.parametrize("kwargs, what, message", RESULT_ERRORS)
@PATHS
def test_bad_results_are_value_errors_naming_the_function(call, kwargs, what, message):
    model = model_of(**kwargs)
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        call(model, what)


def test_an_overflowing_rollout_is_a_divergence_as_with_a_compiled_model():
    # issue 22, item 19: f's overflow stopped the solvers with "f(x, u) returned a non-finite value"
    # (SASC: h(x) at x = nan) where the same model compiled (LinearModel) gives status "diverged".
    A = 1.2 * np.array([[1.0, 0.1], [0.0, 1.0]])
    B = np.array([[0.0], [0.1]])

    def f(x, u):
        with np.errstate(over="ignore", invalid="ignore"):  # the rollout overflows on purpose
            return A @ x + B @ u

    python = sasc.Model.from_python(f, lambda x: x[:1], nx=2, nu=1, ny=1, jacobians=lambda x, u: (A, B))
    compiled = sasc.LinearModel(A, B, np.array([[1.0, 0.0]]))
    N = 4000  # 1.2^N overflows near N = 3900
    outcomes = []
    for model in (python, compiled):
        problem = sasc.Problem(model=model, x0=np.array([1.0, 0.0]), N=N, Q=np.eye(2), S=np.eye(2))
        il = sasc.ilqr(problem, np.zeros(N))
        sa = sasc.solve(problem, 0)
        zero = sasc.Policy("zero", np.zeros(N), np.zeros((N, 2)), np.zeros((N, 2)))
        episodes = sasc.monte_carlo(problem, zero, 2, 0, threads=2)
        outcomes.append((il.status, il.message, sa.status, sa.message, tuple(episodes.finite)))
    assert outcomes[0][0] == outcomes[0][2] == "diverged" and outcomes[0][4] == (False, False)
    assert "overflow" in outcomes[0][1] and "exploded" in outcomes[0][3]
    assert outcomes[0] == outcomes[1]


def test_an_output_near_the_top_of_double_precision_gives_no_runtime_warning():
    # Issue 22, item 20: estimate's MSE squared h(x_hat) = 1e300 and leaked "overflow encountered in
    # square" from solvers.py (an error under this suite's filterwarnings); now +inf, the run diverged.
    A = np.array([[1.0, 0.05], [-0.05, 0.98]])
    B = np.array([[0.0], [0.05]])
    model = sasc.Model.from_python(lambda x, u: A @ x + B @ u, lambda x: np.array([x[0] + (1e300 if x[1] > 0.5 else 0.0)]),
                                   nx=2, nu=1, ny=1, jacobians=lambda x, u: (A, B),
                                   output_jacobian=lambda x: np.array([[1.0, 0.0]]), check_jacobians=False)
    problem = sasc.Problem(model=model, x0=np.array([0.0, 1.0]), N=20, Q=np.eye(2), S=np.eye(2))
    est = sasc.estimate(problem, np.zeros((21, 1)), np.zeros(20))
    assert est.status == "diverged" and est.mse == np.inf and "exploded" in est.message


def test_central_differences_report_the_perturbed_point():
    model = model_of(nan_at(3))
    x0 = 0.1 + np.cbrt(np.finfo(float).eps)  # the first evaluation: x(0) + h(0), h = cbrt(eps) max(1, |x(0)|)
    with pytest.raises(ValueError, match=re.escape("f(x, u) returned a non-finite value at index 3 (nan) for "
                                                   f"x = ({float(x0)!r}, 0.2, 0.3, 0.4), u = (0.5,)")):
        model.jacobians(X, U)


# --- exceptions raised by the functions ----------------------------------------------------------

class ModelFailure(Exception):
    pass


def raising(exc):
    raised = []

    def fn(*args):
        e = exc() if isinstance(exc, type) else exc
        raised.append(e)
        raise e
    return fn, raised


RAISERS = [("f", "step", "f(x, u)"), ("f", "jacobians", "f(x, u)"), ("jacobians", "jacobians", "jacobians(x, u)"),
           ("h", "output", "h(x)"), ("h", "output_jacobian", "h(x)"),
           ("output_jacobian", "output_jacobian", "output_jacobian(x)")]


@pytest.mark.parametrize("param, what, fn_name", RAISERS)
@PATHS
def test_a_users_exception_comes_back_as_itself_with_a_note(call, param, what, fn_name):
    fn, raised = raising(ModelFailure("the table has no entry here"))
    model = model_of(**{param: fn})
    with pytest.raises(ModelFailure) as info:
        call(model, what)
    assert info.value is raised[0] and str(info.value) == "the table has no entry here"
    notes = getattr(info.value, "__notes__", [])
    if sys.version_info >= (3, 11):
        assert len(notes) == 1
        assert notes[0].startswith(f"raised by the model's {fn_name} (model 'python') at x = (")
        if (param, what) not in {("f", "jacobians"), ("h", "output_jacobian")}:  # else at a perturbed point
            assert notes[0].endswith(POINT if fn_name.endswith("(x, u)") else "x = (0.1, 0.2, 0.3, 0.4)")
    # The traceback still reaches into the user's function.
    assert "fn" in [frame.name for frame in traceback.extract_tb(info.value.__traceback__)]


@PATHS
def test_builtin_exception_types_are_kept(call):
    model = model_of(lambda x, u: 1 / 0)
    with pytest.raises(ZeroDivisionError, match="division by zero"):
        call(model, "step")
    model = model_of(h=lambda x: {}["missing"])
    with pytest.raises(KeyError):
        call(model, "output")


@pytest.mark.parametrize("exc", [KeyboardInterrupt, SystemExit, MemoryError])
@PATHS
def test_keyboard_interrupt_stays_a_keyboard_interrupt(call, exc):
    fn, raised = raising(exc)
    model = model_of(fn)
    with pytest.raises(exc) as info:
        call(model, "step")
    assert info.value is raised[0]
    if not issubclass(exc, Exception):
        assert not hasattr(info.value, "__notes__")  # only Exception subclasses get a note


def test_an_exception_in_the_equilibrium_check_comes_back():
    fn, raised = raising(ModelFailure)
    with pytest.raises(ModelFailure) as info:
        model_of(fn, equilibrium=(np.zeros(4), [0.0]))
    assert info.value is raised[0]


def test_an_exception_that_cannot_be_printed_still_travels():
    class Unprintable(Exception):
        def __str__(self):
            raise RuntimeError("no")

    fn, raised = raising(Unprintable)
    with pytest.raises(Unprintable):
        released(model_of(fn), "step")


def test_ctrl_c_reaches_a_python_model_evaluated_with_the_gil_released():
    script = textwrap.dedent("""
        import sys, time, numpy as np
        from sasc import _core
        model = _core.PythonModel(lambda x, u: x, lambda x: x[:2], 4, 1, 2)
        print("ready", flush=True)
        t = time.monotonic()
        try:
            _core._exercise_model(model, np.zeros(4), 0.0, calls=10**9, what=sys.argv[1])
        except KeyboardInterrupt:
            print("KeyboardInterrupt", flush=True)
            sys.exit(0)
        print("finished", flush=True)
    """)
    for what in ("step", "jacobians"):
        code, seconds, out, err = signal_when_ready([sys.executable, "-c", script, what])
        assert (code, out.strip()) == (0, "KeyboardInterrupt"), err
        assert seconds < 2


# --- lifetime of the Python callables ------------------------------------------------------------

class Callable:
    """A function object that weakref can watch."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, *args):
        return self.fn(*args)


def watched_model():
    f, h = Callable(numpy_cartpole.step), Callable(numpy_cartpole.output)
    jac = Callable(numpy_cartpole.jacobians)
    return model_of(f, h, jacobians=jac), [weakref.ref(f), weakref.ref(h), weakref.ref(jac)]


def test_the_callables_are_released_with_the_last_copy():
    model, refs = watched_model()
    for what in ("step", "jacobians"):
        released(model, what)
        in_cpp_thread(model, what)
    gc.collect()
    assert all(r() is not None for r in refs)
    del model
    gc.collect()
    assert all(r() is None for r in refs)


@pytest.mark.parametrize("thread", [False, True], ids=["calling_thread", "cpp_thread"])
def test_the_last_reference_can_drop_in_cpp_without_the_gil(thread):
    refs = []

    def factory():  # the model's only Python reference is dropped before C++ evaluates its copy
        model, watched = watched_model()
        refs.extend(watched)
        return model

    out, _ = _core._exercise_model(factory, X, U, calls=3, what="jacobians", thread=thread)
    assert rel(out[0], numpy_cartpole.jacobians(X, U)[0]) < 1e-12
    assert refs and all(r() is None for r in refs)  # freed by the C++ copy's destructor, GIL taken


def test_an_exception_carried_through_cpp_releases_its_references():
    failure = Callable(lambda x, u: 1 / 0)
    ref = weakref.ref(failure)

    def factory():
        return model_of(failure)

    for thread in (False, True):
        with pytest.raises(ZeroDivisionError):
            _core._exercise_model(factory, X, U, thread=thread)
    del failure, factory
    gc.collect()
    assert ref() is None


def test_no_gil_errors_under_python_dev_mode():
    # -X dev turns on the debug memory allocator, which aborts on an object freed without the GIL.
    # Python threads and C++ threads copy, evaluate and drop models at once; errors travel through
    # them; and a daemon thread is still evaluating a Python model when the interpreter exits.
    script = textwrap.dedent("""
        import gc, threading, numpy as np
        from sasc import _core
        import numpy_cartpole

        def factory():
            return numpy_cartpole.make_model(jacobians=False)

        def work(i):
            for k in range(20):
                model = factory() if k % 2 else None
                _core._exercise_model(model or factory, np.full(4, 0.1), 0.5, calls=5, what="jacobians",
                                      thread=bool(i % 2))
                try:
                    _core._exercise_model(lambda: _core.PythonModel(lambda x, u: 1 / 0, lambda x: x[:2], 4, 1, 2),
                                          np.zeros(4), 0.0, thread=bool(k % 2))
                except ZeroDivisionError:
                    pass
                del model
                gc.collect()

        threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
        for t in threads: t.start()
        for t in threads: t.join()
        forever = numpy_cartpole.make_model()
        threading.Thread(target=_core._exercise_model, args=(forever, np.zeros(4), 0.0, 10**9, "step", False),
                         daemon=True).start()
        threading.Thread(target=_core._exercise_model, args=(forever, np.zeros(4), 0.0, 10**9, "step", True),
                         daemon=True).start()
        print("done", flush=True)
    """)
    proc = subprocess.run([sys.executable, "-X", "dev", "-c", script], capture_output=True, text=True, timeout=120,
                          cwd=str(__import__("pathlib").Path(__file__).parent))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "done"
    assert "Fatal" not in proc.stderr and "Exception" not in proc.stderr, proc.stderr


# --- DynamicModel.linear from Python -------------------------------------------------------------

def test_linear_model_of_any_size():
    rng = np.random.default_rng(4)
    A, B, C = rng.normal(size=(3, 3)), rng.normal(size=(3, 2)), rng.normal(size=(5, 3))
    model = _core.DynamicModel.linear(A, B, C, name="lin")
    assert (model.nx, model.nu, model.ny, model.name, model.linear_output) == (3, 2, 5, "lin", True)
    assert repr(model) == "DynamicModel(name='lin', nx=3, nu=2, ny=5, linear)"
    x, u = rng.normal(size=3), rng.normal(size=2)
    np.testing.assert_allclose(model.step(x, u), A @ x + B @ u, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(model.output(x), C @ x, rtol=1e-14, atol=1e-14)
    Ad, Bd = model.jacobians(x, u)
    np.testing.assert_array_equal(Ad, A)
    np.testing.assert_array_equal(Bd, B)
    np.testing.assert_array_equal(model.output_jacobian(x), C)
    np.testing.assert_allclose(released(model, "step", x, u), A @ x + B @ u, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("args, message", [
    ((np.eye(3), np.ones((2, 2)), np.ones((1, 3))), "B must have nx = 3 rows (A is (3, 3)), got (2, 2)"),
    ((np.ones((3, 2)), np.ones((3, 1)), np.ones((1, 3))), "A must be square (nx, nx), got (3, 2)"),
    ((np.eye(3), np.ones((3, 1)), np.ones((1, 2))), "C must have nx = 3 columns (A is (3, 3)), got (1, 2)"),
    ((np.eye(3), np.ones(3), np.ones((1, 3))), "B must be a 2-d array, got shape (3,)"),
    ((np.eye(2) * np.nan, np.ones((2, 1)), np.ones((1, 2))), "A must be finite"),
])
def test_linear_model_errors_name_the_matrix(args, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        _core.DynamicModel.linear(*args)
