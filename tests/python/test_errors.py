"""Bad input raises ValueError (or TypeError for a wrong type) naming the parameter; nothing crashes."""

import numbers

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
        sasc.simulate(paper, np.zeros(99), rng=0)
    with pytest.raises(ValueError, match="u must be finite"):
        sasc.simulate(paper, np.full(100, np.nan), rng=0)


def test_horizon_and_iteration_caps(paper):
    # Refused before anything is allocated: N = 1e12 used to reach the core as an int overflow.
    with pytest.raises(ValueError, match=r"N must be <= 1000000 \(the solvers hold about 1 kB per time step\)"):
        paper.replace(N=10**12)
    with pytest.raises(ValueError, match="max_iter must be <= 1000000"):
        paper.replace(max_iter=2**40)
    assert sasc.problem.MAX_HORIZON == 10**6 and sasc.problem.MAX_ITERATIONS == 10**6
    with pytest.raises(ValueError, match=r"N \(the length of u\) must be <= 1000000"):
        sasc.estimate(paper, np.zeros((10**6 + 2, 2)), np.zeros(10**6 + 1))


def test_numbers_too_large_for_a_double(paper):
    with pytest.raises(ValueError, match="M must be finite, got an integer too large for a double"):
        paper.replace(M=10**400)
    with pytest.raises(ValueError, match="tau must be finite"):
        sasc.CartPole(tau=10**400)


@pytest.mark.parametrize(
    "value, pattern",
    [
        (np.array([1j, 0, 0, 0]), "got dtype complex128"),  # used to drop the imaginary part with a warning
        ([True, False, True, False], "got dtype bool"),  # used to be read as 1.0, 0.0
        (["0", "0", "0", "0"], "got dtype <U1"),
        (np.array(["2020-01-01"] * 4, dtype="datetime64[D]"), "got dtype datetime64"),
        ([[0.0, 1.0], [2.0]], "must be an array of real numbers"),
        ([10**400, 0, 0, 0], "must be an array of real numbers"),
    ],
)
def test_problem_arrays_refuse_other_dtypes(paper, value, pattern):
    with pytest.raises(ValueError, match=rf"x0 must be an array of real numbers.*{pattern}|{pattern}"):
        paper.replace(x0=value)


@pytest.mark.parametrize("x", [np.array([True, False, True, False]), np.zeros(4, dtype="U1"),
                               np.array([1j, 0, 0, 0], dtype=object)])
def test_model_refuses_other_dtypes(x):
    with pytest.raises(ValueError, match="x must be an array of real numbers"):
        sasc.CartPole().step(x, 0.0)


def test_cartpole_arguments_are_named():
    with pytest.raises(TypeError, match="M must be a real number, got str"):
        sasc.CartPole(M="0.6")
    with pytest.raises(TypeError, match="tau must be a real number, got bool"):
        sasc.CartPole(tau=True)
    with pytest.raises(ValueError, match="integrator must be 'euler' or 'rk4', got 4"):
        sasc.CartPole(integrator=4)
    assert sasc.CartPole(M=np.float32(0.5), m=1).M == 0.5


@pytest.mark.parametrize("method", ["step", "continuous", "jacobians"])
@pytest.mark.parametrize("x, u", [([0.0, 1e200, 0.0, 0.0], 0.0), ([0.5, 0.0, 0.0, 0.0], 1.7e308)])
def test_model_overflow_is_an_error_not_inf(method, x, u):
    model = sasc.CartPole()
    with pytest.raises(ValueError, match=r"x, u: .* is not finite in double precision for x = "):
        getattr(model, method)(np.array(x), u)
    with pytest.raises(ValueError, match=r"\(row 1\)"):
        getattr(model, method)(np.array([[0.0, 0.0, 0.0, 0.0], x]), np.array([0.0, u]))
    with pytest.raises(ValueError, match="x: the energy is not finite"):
        model.energy(np.array([0.0, 1e200, 0.0, 0.0]))


def test_simulate_overflow_is_an_error(paper):
    with pytest.raises(ValueError, match=r"u, x0, G, Q_w: the simulated state is not finite in double precision "
                                         r"from k = 2"):
        sasc.simulate(paper, np.full(paper.N, 1e300), rng=0)
    with pytest.raises(ValueError, match=r"^u, x0: the simulated state is not finite .* under this control;"):
        sasc.simulate(paper, np.full(paper.N, 1e300), noise=False, rng=0)
    with pytest.raises(ValueError, match=r"u, x0, G, Q_w: .* or this noise G w"):  # the noise alone overflows
        sasc.simulate(paper.replace(G=1e300 * np.eye(4)), np.zeros(paper.N), rng=0)
    with pytest.raises(TypeError, match="random_x0 must be True or False"):
        sasc.simulate(paper, random_x0="yes", rng=0)
    with pytest.raises(TypeError, match="noise must be True or False"):
        sasc.simulate(paper, noise=None, rng=0)


def test_model_parameters_out_of_double_range(paper):
    # M + m - m cos^2(0) rounds to zero: the linearisation is not finite.
    with pytest.raises(ValueError, match="M, m, l, g, tau: the model's Jacobians at its equilibrium"):
        sasc.solve(paper.replace(M=1e-20), rng=0)
    with pytest.raises(ValueError, match="S: S is None, which means the Riccati solution P, but the Riccati equation"):
        sasc.ilqr(paper.replace(tau=1e10))
    assert not paper.replace(tau=1e10).lqr()["converged"]


def test_ilqr_arguments(paper):
    with pytest.raises(ValueError, match="max_iter must be >= 1, got 0"):
        sasc.ilqr(paper, max_iter=0)
    with pytest.raises(TypeError, match="max_iter must be an integer, got float"):
        sasc.ilqr(paper, max_iter=1.5)
    with pytest.raises(ValueError, match="tol must be finite and > 0, got 0"):
        sasc.ilqr(paper, tol=0.0)
    with pytest.raises(ValueError, match="tol must be finite"):
        sasc.ilqr(paper, tol=np.nan)
    with pytest.raises(ValueError, match=r"u_init must have shape \(100,\), got \(3,\)"):
        sasc.ilqr(paper, u_init=np.zeros(3))


def test_solve_flags(paper):
    with pytest.raises(TypeError, match="random_x0 must be True or False, got str"):
        sasc.solve(paper, random_x0="no", rng=0)
    assert sasc.solve(paper, noise=np.False_, max_iter=2, rng=0).noise == "none"


def test_cost_and_gradient_overflow_is_an_error(paper):
    with pytest.raises(ValueError, match=r"v: the noise-free rollout under v overflows double precision"):
        sasc.cost_and_gradient(paper, np.full(paper.N, 1e300))
    with pytest.raises(ValueError, match=r"v must have shape \(100,\)"):
        sasc.cost_and_gradient(paper, np.zeros(5))


def test_estimate_measurements_beyond_the_divergence_threshold(paper):
    # Used to overflow in the MSE (a RuntimeWarning, or inf outside pytest).
    with pytest.raises(ValueError, match=r"y\(0\) must have entries of magnitude <= 10000000000"):
        sasc.estimate(paper, np.full((101, 2), 1e300), np.zeros(100))


def test_anderson_depth_is_checked_by_name(paper):
    with pytest.raises(ValueError, match="anderson_depth must be <= 8, got 9"):
        paper.replace(anderson_depth=9)
    with pytest.raises(ValueError, match="anderson_depth must be >= 0, got -1"):
        paper.replace(anderson_depth=-1)
    with pytest.raises(TypeError, match="anderson_depth must be an integer"):
        paper.replace(anderson_depth=2.5)


# --- types that are not numbers, and exceptions raised while converting ------------------------

POLICY_SHAPES = {"u_ff": (5,), "K": (5, 4), "x_ref": (5, 4)}


def policy_args(**changes):
    args = {name: np.zeros(shape) for name, shape in POLICY_SHAPES.items()}
    args.update(changes)
    return args


@pytest.mark.parametrize("field", list(POLICY_SHAPES))
@pytest.mark.parametrize(
    "make, pattern",
    [
        (lambda s: np.zeros(s, dtype=bool), "got dtype bool"),  # used to be read as 0.0
        (lambda s: np.full(s, "1.5"), "got dtype <U3"),  # used to be parsed as 1.5
        (lambda s: np.full(s, 1j), "got dtype complex128"),  # used to drop the imaginary part with a warning
        (lambda s: np.zeros(s, dtype="datetime64[D]"), "got dtype datetime64"),
        (lambda s: np.zeros(s, dtype="timedelta64[D]"), "got dtype timedelta64"),
        (lambda s: np.zeros(s).tolist()[:-1] + [np.zeros(s[1:]).tolist()[:-1] + [True]] if len(s) == 2
         else [True] + np.zeros(s).tolist()[1:], "found a bool"),  # numpy makes this float64
    ],
)
def test_policy_refuses_what_problem_refuses(field, make, pattern):
    with pytest.raises(ValueError, match=rf"^policy {field} must be an array of real numbers.*{pattern}"):
        sasc.Policy("p", **policy_args(**{field: make(POLICY_SHAPES[field])}))
    with pytest.raises(ValueError, match=r"^policy u_ff must have shape \(N,\) with N >= 1, got \(0,\)"):
        sasc.Policy("p", **policy_args(u_ff=np.zeros(0)))
    with pytest.raises(ValueError, match=r"^policy K must have shape \(5, 4\), got \(4, 4\)"):
        sasc.Policy("p", **policy_args(K=np.zeros((4, 4))))
    with pytest.raises(ValueError, match="^u_ff must be an array of real numbers"):
        sasc.Policy.feedback("p", [True, 0.0], np.zeros(4))
    with pytest.raises(ValueError, match="^K must be an array of real numbers"):
        sasc.Policy.feedback("p", np.zeros(2), np.zeros(4, dtype=bool))


HIDDEN = [
    ([True, 0.0, -1.0, 0.0], r"a bool \(True\) at \[0\]"),  # numpy picks float64: used to become x0 = (1, 0, -1, 0)
    ((0.0, np.True_, -1.0, 0.0), r"a bool \(True\) at \[1\]"),
    ([0.0, 0.0, -1.0, np.array(False)], r"a bool array at \[3\]"),
    (np.array([True, 0.0, -1.0, 0.0], dtype=object), r"a bool at flat index 0"),
    (np.array(["1.5", 0.0, -1.0, 0.0], dtype=object), r"a str at flat index 0"),  # used to be parsed as 1.5
    (np.array([0.0, np.timedelta64(3, "D"), 0.0, 0.0], dtype=object), r"a timedelta64 at flat index 1"),
    (np.array([0.0, 0.0, np.datetime64("2020-01-01"), 0.0], dtype=object), r"a datetime64 at flat index 2"),
    (np.array([0.0, 0.0, 0.0, np.complex128(1j)], dtype=object), r"a complex128 at flat index 3"),
]


@pytest.mark.parametrize("value, where", HIDDEN)
def test_entries_that_are_not_real_numbers_are_refused_in_python(paper, value, where):
    # A TypeError (a wrong type) that is also a ValueError, like every dtype refusal of _check_array.
    with pytest.raises(TypeError, match=rf"^x0 must be an array of real numbers with shape \(4,\), found {where}"):
        paper.replace(x0=value)
    rows = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    rows[2][2] = True
    with pytest.raises(ValueError, match=r"^G must be an array of real numbers with shape \(4, 4\), found a bool "
                                         r"\(True\) at \[2, 2\]"):
        paper.replace(G=rows)
    with pytest.raises(ValueError, match=r"^G .* found a bool array at \[3\]"):
        paper.replace(G=[np.eye(4)[0], np.eye(4)[1], np.eye(4)[2], np.array([False, False, False, True])])


@pytest.mark.parametrize("value, where", HIDDEN)
def test_entries_that_are_not_real_numbers_are_refused_in_cpp(paper, value, where):
    with pytest.raises(ValueError, match=rf"^x must be an array of real numbers, found {where}"):
        sasc.CartPole().step(value, 0.0)
    u = [0.0] * paper.N
    u[7] = True
    with pytest.raises(ValueError, match=r"^u must be an array of real numbers, found a bool \(True\) at \[7\]"):
        sasc.simulate(paper, u, rng=0)
    with pytest.raises(ValueError, match=r"^u must be an array of real numbers, found a bool \(True\) at \[7\]"):
        sasc.estimate(paper, np.zeros((paper.N + 1, 2)), u)
    with pytest.raises(ValueError, match=r"^v must be an array of real numbers, found a bool"):
        sasc.cost_and_gradient(paper, u)
    with pytest.raises(ValueError, match=r"^u_init must be an array of real numbers, found a bool"):
        sasc.ilqr(paper, u, max_iter=1)
    y = np.zeros((paper.N + 1, 2)).tolist()
    y[3][1] = np.True_
    for estimator in (sasc.estimate, sasc.ekf):
        with pytest.raises(ValueError, match=r"^y must be an array of real numbers, found a bool \(True\) at \[3, 1\]"):
            estimator(paper, y, np.zeros(paper.N))
    with pytest.raises(ValueError, match=r"^u must be an array of real numbers, found a bool \(True\) at \[1\]"):
        sasc.CartPole().step(np.zeros((2, 4)), [0.0, True])


def test_a_bool_in_a_toml_array_is_refused(tmp_path):
    path = tmp_path / "problem.toml"
    path.write_text("x0 = [true, 0.0, -1.0, 0.0]\n")
    with pytest.raises(ValueError, match=r"problem\.toml: x0 must be an array of real numbers .* a bool \(True\) at \[0\]"):
        sasc.Problem.from_toml(path)


class NotWalked(np.ndarray):
    """A numeric array whose elements must not be visited one by one (that would be slow)."""

    def __iter__(self):
        raise AssertionError("a numeric ndarray was walked element by element")

    def __getitem__(self, index):
        raise AssertionError("a numeric ndarray was walked element by element")


def test_numeric_arrays_are_not_walked(paper):
    # Only Python lists/tuples and object arrays are scanned entry by entry; a numeric ndarray
    # (alone or inside a list) is judged by its dtype.
    row = np.zeros(4).view(NotWalked)
    assert paper.replace(x0=row).x0.tolist() == [0.0] * 4
    assert paper.replace(G=[row, row, row, row]).G.tolist() == [[0.0] * 4] * 4
    np.testing.assert_array_equal(sasc.CartPole().step(row, 0.0), sasc.CartPole().step(np.zeros(4), 0.0))
    np.testing.assert_array_equal(sasc.CartPole().step([row, row], [0.0, 0.0]),
                                  sasc.CartPole().step(np.zeros((2, 4)), np.zeros(2)))


class RaisesInArray:
    """An argument whose conversion to an array raises `exc`."""

    def __init__(self, exc):
        self.exc = exc

    def __array__(self, dtype=None, copy=None):
        raise self.exc


class RaisesInGetitem:
    """A sequence of length 4 whose items raise `exc`."""

    def __init__(self, exc):
        self.exc = exc

    def __len__(self):
        return 4

    def __getitem__(self, i):
        raise self.exc


class RaisesInFloat:
    """A real number (registered as numbers.Real) whose conversion to float raises `exc`."""

    def __init__(self, exc):
        self.exc = exc

    def __float__(self):
        raise self.exc


numbers.Real.register(RaisesInFloat)


def conversions(paper, make):
    """Every entry point that converts an array argument, with `make()` as that argument."""
    y, u = np.zeros((paper.N + 1, 2)), np.zeros(paper.N)
    return {
        "Problem x0": lambda: paper.replace(x0=make()),
        "Policy u_ff": lambda: sasc.Policy("p", **policy_args(u_ff=make())),
        "CartPole.step x": lambda: sasc.CartPole().step(make(), 0.0),
        "simulate u": lambda: sasc.simulate(paper, u=make(), rng=0),
        "estimate y": lambda: sasc.estimate(paper, make(), u),
        "estimate u": lambda: sasc.estimate(paper, y, make()),
        "ekf y": lambda: sasc.ekf(paper, make(), u),
        "ekf u": lambda: sasc.ekf(paper, y, make()),
    }


@pytest.mark.parametrize("exc", [KeyboardInterrupt, MemoryError, SystemExit, RecursionError, RuntimeError])
@pytest.mark.parametrize("kind", [RaisesInArray, RaisesInGetitem])
def test_exceptions_raised_while_converting_propagate(paper, exc, kind):
    # Only TypeError, ValueError and OverflowError are conversion failures (a ValueError naming the
    # argument); anything else, Ctrl-C above all, is the caller's and propagates as itself.
    for where, call in conversions(paper, lambda: kind(exc("raised by the argument"))).items():
        with pytest.raises(exc, match="raised by the argument"):
            call()
            pytest.fail(where)


@pytest.mark.parametrize("exc", [KeyboardInterrupt, MemoryError])
def test_exceptions_raised_by_an_entry_propagate(paper, exc):
    entry = RaisesInFloat(exc("raised by the entry"))
    for where, call in conversions(paper, lambda: np.array([entry, 0.0, 0.0, 0.0], dtype=object)).items():
        with pytest.raises(exc, match="raised by the entry"):
            call()
            pytest.fail(where)
    with pytest.raises(exc, match="raised by the entry"):
        sasc.CartPole(M=entry)  # a scalar read by the core


@pytest.mark.parametrize("exc, pattern", [(TypeError, "no array here"), (ValueError, "no array here"),
                                          (OverflowError, "no array here")])
def test_conversion_failures_are_value_errors_naming_the_argument(paper, exc, pattern):
    for where, call in conversions(paper, lambda: RaisesInArray(exc(pattern))).items():
        name = where.split()[-1]
        with pytest.raises(ValueError, match=rf"^(policy )?{name} must be an array of real numbers.*{pattern}"):
            call()


# --- messages name the user's parameter ----------------------------------------------------------

def test_a_control_weight_whose_double_overflows_is_refused_as_R(paper):
    # The solvers use 2R (the curvature of R u^2): R = 1e308 used to fail later as "r must be finite".
    with pytest.raises(ValueError, match=r"^R must be <= 8\.988465674311579e\+307 \(the solvers use 2R"):
        paper.replace(R=1e308)
    big = paper.replace(R=np.finfo(float).max / 2)
    for call in (big.terminal_weight, big.lqr, lambda: sasc.lqr(big), lambda: sasc.solve(big, max_iter=2, rng=0)):
        try:
            call()
        except ValueError as exc:
            assert not str(exc).startswith("r "), str(exc)


def test_ekf_process_noise_overflow_names_G_and_Q_w(paper):
    # G Q_w G' = 1.69e308 I is finite, its symmetrisation 0.5 (Q + Q') used to overflow with a
    # RuntimeWarning and then fail as "Q_proc must be finite".
    p = paper.replace(G=1.3e154 * np.eye(4), Q_w=np.eye(4))
    with pytest.raises(ValueError, match=r"^G, Q_w: "):
        sasc.ekf(p, np.zeros((p.N + 1, 2)), np.zeros(p.N))
    with pytest.raises(ValueError, match=r"^G, Q_w: the process noise in state coordinates, G Q_w G', overflows"):
        sasc.ekf(paper.replace(G=1e300 * np.eye(4)), np.zeros((paper.N + 1, 2)), np.zeros(paper.N))
    # Finite but so large that the covariance overflows in the filter: a status, and no warning.
    p = paper.replace(G=5e153 * np.eye(4), Q_w=np.eye(4))
    assert sasc.ekf(p, np.zeros((p.N + 1, 2)), np.zeros(p.N)).status == "diverged"


def test_lqr_names_the_model_parameters(paper):
    # sasc.lqr used to call CartPole.jacobians itself and fail as "x, u: ...".
    with pytest.raises(ValueError, match=r"^M, m, l, g, tau: the model's Jacobians at its equilibrium"):
        sasc.lqr(paper.replace(M=1e-20))


@pytest.mark.parametrize("estimator", [sasc.estimate, sasc.ekf], ids=["estimate", "ekf"])
def test_estimators_say_which_length_is_inconsistent(paper, estimator):
    y = np.zeros((101, 2))
    with pytest.raises(ValueError, match=r"^u must have length len\(y\) - 1 = 100 \(y has 101 rows\), got 99"):
        estimator(paper, y, np.zeros(99))
    with pytest.raises(ValueError, match=r"^u must have length len\(y\) - 1 = 100 \(y has 101 rows\), got 0"):
        estimator(paper, y, np.zeros(0))
    with pytest.raises(ValueError, match=r"^y must have shape \(n, 2\), got \(101,\)"):
        estimator(paper, np.zeros(101), np.zeros(100))
    with pytest.raises(ValueError, match=r"^y must have at least 2 rows \(y\(0\), \.\.\., y\(N\) with N >= 1\), "
                                         r"got shape \(1, 2\)"):
        estimator(paper, np.zeros((1, 2)), np.zeros(0))


def test_ekf_names_no_internal_argument(paper):
    # x_bar used to be rebuilt in Python from u[k] (a second read of the argument, and a failure
    # naming "x, u" of CartPole.step); an object with only __array__ must do.
    class OnlyArray:
        def __init__(self, a):
            self.a = a

        def __array__(self, dtype=None, copy=None):
            return np.asarray(self.a, dtype=dtype)

    sim = sasc.simulate(paper, np.zeros(paper.N), rng=0)
    est = sasc.ekf(paper, OnlyArray(sim.y), OnlyArray(np.zeros(paper.N)))
    ref = sasc.ekf(paper, sim.y, np.zeros(paper.N))
    np.testing.assert_array_equal(est.x_bar, ref.x_bar)
    np.testing.assert_array_equal(est.x_bar[1:], sasc.CartPole().step(est.x_hat[:-1], np.zeros(paper.N)))
    assert est.mse == ref.mse


_UNINITIALISED_SCAN = r'''
import inspect, pickle, sys
import sasc._core as core

checked = 0
for name in sorted(dir(core)):
    cls = getattr(core, name)
    if not inspect.isclass(cls) or issubclass(cls, BaseException):
        continue
    try:
        obj = cls.__new__(cls)
    except TypeError:
        continue  # refused outright: nothing to check
    # the slots first: a method called through one used to give the object a raw value
    for slot in (repr, str, pickle.dumps):
        try:
            slot(obj)
        except TypeError as e:
            assert "__new__ without __init__" in str(e) or slot is str, (name, slot, str(e))
    for attr in sorted(a for a in dir(cls) if not a.startswith("__")):
        try:
            value = getattr(obj, attr)
        except TypeError as e:
            assert "__new__ without __init__" in str(e), (name, attr, str(e))
        else:
            # only what the class itself holds may be read (enum members, static methods, ...)
            assert attr in vars(cls) and not isinstance(vars(cls)[attr], property), (name, attr, value)
            if callable(value) and not isinstance(vars(cls)[attr], (staticmethod, classmethod)):
                raise AssertionError(f"{name}.{attr} is callable on an uninitialised object")
    checked += 1
print(checked)
'''


def test_objects_made_by_new_without_init_refuse_every_use():
    # T.__new__(T) makes an object pybind11 gives no C++ value; on its first call pybind11 allocated
    # one it never constructed and the method read that raw memory (IlqrSolverCartPole.solve crashed
    # the interpreter, DynamicModel's repr raised MemoryError). In a subprocess: a crash fails the
    # test instead of the worker.
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", _UNINITIALISED_SCAN], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert int(run.stdout) >= 15  # every bound class of the module: solvers, models, settings


def test_a_constructed_object_and_an_unpickled_one_still_work():
    import pickle

    model = sasc.CartPole(M=2.0)
    again = pickle.loads(pickle.dumps(model))  # made by __new__, constructed by __setstate__
    assert repr(again) == repr(model)
    x = np.array([0.1, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(again.step(x, 1.0), model.step(x, 1.0))
