"""The problem definition: the paper's model, noise and cost parameters, and the solver settings.

`Problem.paper()` gives Tables 1-2 of the article plus the choices the article leaves open, each
stated in the field's comment and in docs/method.md. `Problem.literal()` gives the same tables with the
iteration of section 3.4 as the article writes it (plain steps (31) and (46) on the force sequence)
and the values the article leaves open stated. `PRESETS` names both (``sasc run --preset``).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import string
import sys
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import _core, _display

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - exercised on 3.9/3.10 only
    import tomli as tomllib

#: The choices of the settings, as the core names them (settings.hpp, step_rule.hpp), in the core's
#: enumerator order: the control variable, the step rules of eqs. (31) and (46), the gain sequences,
#: the state estimators and the rules for xhat(0).
VARIANTS = tuple(_core.VARIANTS)
STEP_RULES = tuple(_core.STEP_RULES)
GAINS = tuple(_core.GAIN_SCHEDULES)
ESTIMATORS = tuple(_core.STATE_ESTIMATORS)
INITIAL_ESTIMATES = tuple(_core.INITIAL_ESTIMATES)
#: The noise modes of `solve` (and of a Result's summary).
NOISE_MODES = tuple(_core.NOISE_MODES)
INTEGRATORS = ("euler", "rk4")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """`value` if it is one of `choices`; otherwise the core's ValueError for a refused choice."""
    return _core.require_choice(name, value, choices)


def _as_real(name: str, value: Any) -> float:
    """A real number (not a bool) as a float: TypeError otherwise, ValueError when it does not fit in
    a double. Whether its value is allowed is the core's check."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"{name} must be finite, got an integer too large for a double") from None


def _as_int(name: str, value: Any) -> int:
    """An integer (not a bool) as an int: TypeError otherwise. Its range is the core's check."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__}")
    return int(value)


def _check_real(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False) -> float:
    v = _as_real(name, value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {v}")
    if nonnegative and not v >= 0:
        raise ValueError(f"{name} must be >= 0, got {v}")
    return v


def _check_int(name: str, value: Any, *, minimum: int, maximum: int | None = None, why: str = "") -> int:
    value = _as_int(name, value)
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}{why}, got {value}")
    return value


def _check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {type(value).__name__}")
    return bool(value)


#: The gains of `Problem.literal()` (the article gives none). A1: the plain estimator step (31) is
#: stable for a1 < 2 / lambda_max(M0^-1 + C'R_eta^-1 C) = 2 / (1/0.2 + 1/1e-5) = 2.0e-5 (Table 2);
#: 1e-5 is about 1 / lambda_max, so the measured components land on their minimiser in one step
#: (factor |1 - 1e-5 * 100005| = 5e-5) and the unmeasured velocities contract by 1 - 5e-5 per
#: iteration, the best any constant a1 below the bound gives them within a factor of two.
#: A2: the plain control step (46) on u is stable near u for a2 < 2 / lambda_max of the Hessian of
#: J(u); at the initial control u = 0 (Gauss-Newton Hessian, noise-free, S = Q) lambda_max =
#: 1.5e5, so a2 < 1.33e-5, and 1e-5 is the largest round gain below it. Near the upright optimum
#: lambda_max is 1.7e23 (dx(N)/du(0) is 1.6e11 there, the open-loop growth 1.32^100), so no
#: constant gain is stable along the whole way: see docs/fidelity.md for what the iteration then does.
LITERAL_A1 = 1e-5
LITERAL_A2 = 1e-5

#: Caps on the horizon and on iteration counts, refused before anything is allocated: the
#: SASC solver holds about 1 kB per time step (about 1 GB at N = MAX_HORIZON). The largest
#: Anderson depth. All the core's.
MAX_HORIZON = int(_core.MAX_HORIZON)
MAX_ITERATIONS = int(_core.MAX_ITERATIONS)
MAX_ANDERSON_DEPTH = int(_core.MAX_ANDERSON_DEPTH)

#: The core's defaults of the SASC settings, which `Settings` takes for its own.
_DEFAULTS = _core.SascSettings()


class EntryTypeError(TypeError, ValueError):
    """An array argument whose entries are not real numbers: a wrong type (TypeError), and a
    ValueError like the core's refusal of the same dtype (the documented error for bad arrays)."""


def _not_real(entry: Any) -> str:
    """Why an entry of an object array is not a real number ("a bool", "a str", ...), or ""."""
    if type(entry) is float or type(entry) is int:  # the common case, first
        return ""
    if isinstance(entry, (bool, np.bool_, np.timedelta64)) or not isinstance(entry, numbers.Real):
        return f"a {type(entry).__name__}"  # timedelta64 is an np.integer: it would be cast to its count
    return ""


def _hidden_entry(value: Any, raw: np.ndarray) -> str:
    """Where an entry that is not a real number hides behind the dtype numpy chose, or "".

    numpy makes [True, 0.5] float64, so a bool inside a list or tuple (a Python or numpy bool, or a
    bool array) is looked for in the lists themselves; an object array casts bools, strings,
    dates and durations to float, so its entries are looked at one by one. The entries of a
    numeric ndarray are never visited: its dtype says what they are.
    """
    if raw.dtype.kind == "O":
        for i, entry in enumerate(raw.flat):
            why = _not_real(entry)
            if why:
                return f"{why} at flat index {i}"
        return ""
    if not isinstance(value, (list, tuple)):
        return ""
    stack: list[tuple[Any, tuple[int, ...]]] = [(value, ())]
    while stack:  # no recursion: the nesting is as deep as the array's ndim (numpy allows 64)
        seq, path = stack.pop()
        for i, entry in enumerate(seq):
            if type(entry) is float:
                continue
            if isinstance(entry, (list, tuple)):
                stack.append((entry, path + (i,)))
            elif isinstance(entry, (bool, np.bool_)):
                return f"a bool ({entry}) at {list(path + (i,))}"
            elif isinstance(entry, np.ndarray) and entry.dtype.kind == "b":
                return f"a bool array at {list(path + (i,))}"
    return ""


def _shape_str(shape: tuple[int | str, ...]) -> str:
    dims = [str(d) for d in shape]
    return "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"


def _check_array(name: str, value: Any, shape: tuple[int | str, ...]) -> np.ndarray:
    """A finite, read-only float64 copy of `value` with this shape (a name such as "N": any length).

    Booleans, complex numbers, strings and dates are refused rather than cast (a cast would drop an
    imaginary part or read True as 1.0), also when they hide in a list numpy makes float64: an
    EntryTypeError, a TypeError and a ValueError naming `name`. A TypeError, ValueError or
    OverflowError of the conversion is a ValueError naming `name`; anything else raised while
    converting (KeyboardInterrupt, MemoryError, an error of the argument's own __array__) propagates.
    """
    want = f"{name} must be an array of real numbers with shape {_shape_str(shape)}"
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{want}: {exc}") from None
    if raw.dtype.kind not in "fiuO":
        raise EntryTypeError(f"{want}, got dtype {raw.dtype}")
    hidden = _hidden_entry(value, raw)
    if hidden:
        raise EntryTypeError(f"{want}, found {hidden}")
    try:
        a = raw.astype(float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ValueError(f"{want}: {exc}") from None
    if a.ndim != len(shape) or any(isinstance(d, int) and d != n for d, n in zip(shape, a.shape)):
        raise ValueError(f"{name} must have shape {_shape_str(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    a.setflags(write=False)
    return a


#: The largest TOML file read (problem and sweep files are a few kB).
MAX_TOML_BYTES = 4 * 1024 * 1024


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The tables of a TOML file; invalid TOML, a file that is not UTF-8 and nesting too deep to
    parse are a ValueError naming the file (problem files and sweep files alike). So are a file of
    more than MAX_TOML_BYTES and one that is neither a regular file nor a pipe (a device such as
    /dev/zero, a socket): either would be read without bound. A directory is IsADirectoryError."""
    import stat

    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            if not (stat.S_ISREG(mode) or stat.S_ISFIFO(mode)):
                raise ValueError(f"{path}: not a regular file or a pipe; a TOML file is read whole")
            data = fh.read(MAX_TOML_BYTES + 1)
        if len(data) > MAX_TOML_BYTES:
            raise ValueError(f"{path}: larger than {MAX_TOML_BYTES // (1024 * 1024)} MiB, too large for a problem "
                             f"or sweep file")
        return tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: the file is not UTF-8 ({exc})") from exc
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ValueError(f"{path}: arrays or inline tables nested too deeply to read") from None


@dataclass(frozen=True)
class Settings:
    """How the SASC iteration is run (section 3.4). The article gives none of these values.

    The defaults, choices and limits are the C++ core's (`sasc._core.SascSettings`), and so is the
    check of the values: `to_core` gives the core's struct.

    Attributes
    ----------
    variant : {$variants}
        "open_loop" takes the control steps on the force sequence u(k) itself, the variable of the
        paper's eq. (46), with whichever step rule is set (only `Problem.literal()` also takes the
        paper's plain steps). "stabilized" writes u(k) = v(k) - K xhat(k) with K the
        infinite-horizon LQR gain at the model's equilibrium (the cart-pole's upright) and takes the
        SA steps on v; see
        docs/method.md for why. Default $variant.
    step_rule : {$step_rules}
        Control update (eq. 46). "gradient" is the plain step v <- v - a2 dJ/dv (with variant
        "open_loop" that is eq. 46 itself, u <- u - a2 dH/du). "newton" divides each component by
        the curvature of the cost-to-go in u(k), 2R + B(k)' P B(k), with P the Riccati solution.
        "adam" uses Adam moment estimates. Default $step_rule.
    estimator_step : {$step_rules}
        State-estimate update (eq. 31). "newton" scales the gradient (30) by the inverse Hessian of
        J_sse, (M0^-1 + C'R_eta^-1 C)^-1: J_sse is quadratic, so a1 = 1 lands on its minimiser.
        "gradient" is the paper's plain step (31), stable only for a1 below
        2 / lambda_max(M0^-1 + C'R_eta^-1 C) (Table 2: 2 / (1/0.2 + 1/1e-5) = 2.0e-5).
        Default $estimator_step.
    estimator : {$estimators}
        The state estimator inside the iteration. "sa" is the paper's, eqs. (29)-(32): each
        xhat(k) weighs y(k) against its prior xbar(k) alone, so with a diagonal M0 the unmeasured
        velocities are never corrected by the measurements (dead reckoning). "ekf" is the extended
        Kalman filter: xhat(k) is filtered from y(0..k) and the applied u, with prior
        N(x0_bar, M0) and noise G Q_w G', R_eta; xbar(k+1) = f(xhat(k), u(k)) stays the state sweep
        of eq. (37) and the costate sweep and control update are unchanged (estimator_step,
        estimator_gain and a1 are then not used). Default $estimator.
    initial_estimate : {$initial_estimates}
        "prior": xhat(0) = x0_bar, the boundary condition of eq. (40). "measured": xhat(0) is
        estimated from y(0) like every other step (an SA step on J_sse with prior x0_bar, or the
        EKF's first update), as the solver did before it followed eq. (40). Default
        $initial_estimate.
    gain, estimator_gain : {$gains}
        Gain sequence of a2 and of a1: a_i = a, or Spall's a_i = a / (i + 1 + A)^alpha.
        Defaults $gain and $estimator_gain.
    a1, a2 : float
        Gain scale of the estimator (eq. 31) and of the control update (eq. 46), > 0 (defaults $a1
        and $a2). The defaults suit the Newton rules; with "gradient" or "adam" pass gains of your
        own (see the step-rule table of docs/method.md).
    spall_A, spall_alpha : float
        Stability constant A >= 0 and decay exponent alpha > 0 of the Spall sequence, for both
        gains (defaults $spall_A and $spall_alpha).
    anderson_depth : int
        Anderson acceleration of the control iteration, 0 <= depth <= $max_anderson_depth (default
        $anderson_depth; 0 takes the step rule's own steps unmixed, which are eq. 46's plain steps
        only with step_rule "gradient"). The next v is the least-squares combination of the last
        depth + 1 iterates and their steps (Walker & Ni, 2011); it has the plain iteration's fixed
        points and reaches them in fewer passes (docs/method.md, "Step rules, measured"). Applied where the iteration
        is a fixed map: noise "none" or "common" with step_rule "newton" or "gradient"; fresh noise
        and Adam take plain steps. It restarts from a plain step whenever the step grows twofold.
    eps : float
        Tolerance, > 0 (default $eps): stop when ``max_k |change of xhat(k)|``, ``max_k |change of the
        applied u(k)|`` and ``max_k |step on v(k)|`` are all below eps (under acceleration both the plain
        step and the step taken count).
    max_iter : int
        Iteration cap, 1 <= max_iter <= $max_iterations (default $max_iter).
    constraint_tol, penalty, penalty_growth, penalty_max, max_outer
        The state bounds' augmented Lagrangian (used by `solve` and `ilqr` only when the problem
        has a finite x_min or x_max; control bounds are met exactly, by projection): the largest
        state-bound violation accepted as converged (default $constraint_tol), the initial penalty
        rho (default $penalty), its growth factor when the violation did not shrink fourfold
        (default $penalty_growth), its cap (default $penalty_max) and the number of outer
        iterations, multiplier updates (1 <= max_outer <= $max_outer_limit, default $max_outer).
    """

    variant: str = _DEFAULTS.variant
    step_rule: str = _DEFAULTS.step_rule
    estimator_step: str = _DEFAULTS.estimator_rule
    gain: str = _DEFAULTS.a2.schedule
    estimator_gain: str = _DEFAULTS.a1.schedule
    a1: float = _DEFAULTS.a1.a
    a2: float = _DEFAULTS.a2.a
    spall_A: float = _DEFAULTS.a2.A  # the core's a1 and a2 share their A and alpha by default (tested)
    spall_alpha: float = _DEFAULTS.a2.alpha
    anderson_depth: int = _DEFAULTS.anderson_depth
    eps: float = _DEFAULTS.eps
    max_iter: int = _DEFAULTS.max_iter
    estimator: str = _DEFAULTS.estimator
    initial_estimate: str = _DEFAULTS.initial_estimate
    constraint_tol: float = _DEFAULTS.constraints.tol
    penalty: float = _DEFAULTS.constraints.penalty
    penalty_growth: float = _DEFAULTS.constraints.penalty_growth
    penalty_max: float = _DEFAULTS.constraints.penalty_max
    max_outer: int = _DEFAULTS.constraints.max_outer

    def __repr__(self) -> str:
        """The fields that differ from the defaults, as the call that makes these settings."""
        return _display.settings_text(self)

    def __post_init__(self) -> None:
        # The types here (the core cannot tell a bool from an int, nor say which Python type it got);
        # the values in the core, whose messages these are.
        for name, choices in _SETTINGS_CHOICES.items():
            _check_choice(name, getattr(self, name), choices)
        for name in ("a1", "a2", "spall_A", "spall_alpha", "eps", "constraint_tol", "penalty", "penalty_growth",
                     "penalty_max"):
            object.__setattr__(self, name, _as_real(name, getattr(self, name)))
        for name in ("anderson_depth", "max_iter", "max_outer"):
            object.__setattr__(self, name, _as_int(name, getattr(self, name)))
        _core.validate(self.to_core())

    def to_core(self) -> _core.SascSettings:
        """These settings as the core's struct, which the solvers take (noise, random_x0, seed and
        explode at the core's defaults: `solve` sets the first three)."""
        core = _core.SascSettings()
        core.variant = self.variant
        core.step_rule = self.step_rule
        core.estimator_rule = self.estimator_step
        core.estimator = self.estimator
        core.initial_estimate = self.initial_estimate
        for gain, schedule, scale in ((core.a1, self.estimator_gain, self.a1), (core.a2, self.gain, self.a2)):
            gain.schedule = schedule
            gain.a = scale
            gain.A = self.spall_A
            gain.alpha = self.spall_alpha
        core.anderson_depth = self.anderson_depth
        core.eps = self.eps
        core.max_iter = self.max_iter
        core.constraints = self.constraints_to_core()
        return core

    def constraints_to_core(self) -> _core.ConstraintSettings:
        """The augmented Lagrangian's settings as the core's struct (SASC's and iLQR's)."""
        c = _core.ConstraintSettings()
        c.tol = self.constraint_tol
        c.penalty = self.penalty
        c.penalty_growth = self.penalty_growth
        c.penalty_max = self.penalty_max
        c.max_outer = self.max_outer
        return c


#: The choice fields of `Settings` and their choices.
_SETTINGS_CHOICES = {"variant": VARIANTS, "step_rule": STEP_RULES, "estimator_step": STEP_RULES, "gain": GAINS,
                     "estimator_gain": GAINS, "estimator": ESTIMATORS, "initial_estimate": INITIAL_ESTIMATES}


def _doc_value(value: Any) -> str:
    return f'"{value}"' if isinstance(value, str) else repr(value)


if Settings.__doc__:  # None under python -OO
    Settings.__doc__ = string.Template(Settings.__doc__).substitute(
        {f.name: _doc_value(f.default) for f in dataclasses.fields(Settings)},
        variants=", ".join(map(_doc_value, VARIANTS)), step_rules=", ".join(map(_doc_value, STEP_RULES)),
        gains=", ".join(map(_doc_value, GAINS)), estimators=", ".join(map(_doc_value, ESTIMATORS)),
        initial_estimates=", ".join(map(_doc_value, INITIAL_ESTIMATES)), max_anderson_depth=MAX_ANDERSON_DEPTH,
        max_iterations=MAX_ITERATIONS, max_outer_limit=int(_core.MAX_OUTER))


#: The model classes a Problem takes: the built-in plants and the run-time-sized model (Python and
#: linear models).
MODEL_TYPES = (_core.CartPole, _core.DoublePendulumCart, _core.DynamicModel)

#: The cart-pole's parameters as Problem fields (Table 1), used when `model` is None.
_CARTPOLE_FIELDS = ("M", "m", "l", "g", "tau", "integrator")


#: The Problem fields that are arrays (vectors or matrices), by name.
ARRAY_FIELDS = ("x0", "M0", "G", "Q_w", "R_eta", "Q", "S")
#: The bounds: on the applied control (nu,) and on the state (nx,); +-inf entries are none.
BOUND_FIELDS = ("u_min", "u_max", "x_min", "x_max")


def any_finite_bound(*bounds: np.ndarray | None) -> bool:
    """True when some entry of the given bounds (None: none) is finite, i.e. is a bound at all."""
    return any(b is not None and bool(np.any(np.isfinite(b))) for b in bounds)


def _check_bound(name: str, value: Any, n: int) -> np.ndarray:
    """A bound as an (n,) float array: a number applies to every entry; +-inf is allowed (no bound),
    NaN, bools and non-numbers are refused naming `name`."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise TypeError(f"{name} must be a number or an array of {n} numbers, got {type(value).__name__}")
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number or an array of {n} numbers ({exc})") from None
    if arr.dtype.kind not in "fiu" or arr.dtype.kind == "b":
        raise TypeError(f"{name} must be real numbers, got dtype {arr.dtype}")
    arr = arr.astype(float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a number or have shape ({n},), got shape {arr.shape}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must not contain NaN (use -inf or inf for no bound), found NaN at index "
                         f"{int(np.flatnonzero(np.isnan(arr))[0])}")
    return arr


def _array_shapes(nx: int, ny: int) -> dict[str, tuple[int, ...]]:
    return {"x0": (nx,), "M0": (nx, nx), "G": (nx, nx), "Q_w": (nx, nx), "R_eta": (ny, ny), "Q": (nx, nx),
            "S": (nx, nx)}


def _check_model(model: Any) -> Any:
    if not isinstance(model, MODEL_TYPES):
        names = ", ".join(f"sasc.{t.__name__}" for t in MODEL_TYPES)
        raise TypeError(f"model must be a model ({names}, or one made by sasc.Model.from_python), got "
                        f"{type(model).__name__}")
    return model


def _model_key(model: Any) -> Any:
    """What two equal models share: a built-in plant's type and parameters (its pickled state); a
    run-time model is equal only to itself. (A CartPole model never gets here: Problem stores it as
    its own fields.)"""
    if model is None:
        return None
    if isinstance(model, _core.DoublePendulumCart):
        return (type(model).__name__, model.__getstate__())
    return id(model)


@_display.summarised(_display.problem_summary, html_table=True)
@dataclass(frozen=True, eq=False)
class Problem:
    """The stochastic optimal control problem (P) of the paper, eqs. (21)-(25) and (41)-(42), for a model.

    With `model` None (the default) the plant is the paper's cart-pole with the parameters M, m,
    l, g, tau and integrator, and every default is the paper's Tables 1-2; `G`, `S` and the solver
    settings are our choices. With a model of your own (`model=sasc.DoublePendulumCart()`,
    `sasc.Model.from_python(...)`, ...) pass x0 and Q; the other arrays default to Table 2's values
    with the model's sizes (M0 = 0.2 I, Q_w = 1e-5 I, R_eta = 1e-5 I, G = I, R = 0.1 I).

    Attributes
    ----------
    model : model or None
        The plant f, h (the model concept: `sasc.CartPole`, `sasc.DoublePendulumCart`, a model from
        `sasc.Model.from_python` or `sasc.LinearModel`). None: the cart-pole of the fields below.
        The cost and the stabilising LQR gain are taken about the model's equilibrium
        (`model.x_eq`, `model.u_eq`; the origin for the built-in models).
    M, m, l, g : float
        Cart mass [kg], pendulum mass [kg], rod length [m], gravity [m/s^2] (Table 1); the
        cart-pole's only (refused with another `model`).
    tau : float
        Sampling time [s] (Table 2); the cart-pole's. A built-in model has its own; for a model
        written in Python it only labels the time axis of results and figures.
    N : int
        Final time step (Table 2): controls u(0..N-1), states x(0..N).
    x0 : (nx,) array
        Mean initial state x0_bar; for the cart-pole (theta, theta_dot, x_cart, x_cart_dot) (Table 2).
    M0 : (nx, nx) array
        Initial-state covariance (Table 2), positive definite.
    G : (nx, nx) array
        Process-noise input matrix of eq. (21). Not given in the paper; we take the identity, so
        each state receives noise of covariance Q_w per step.
    Q_w : (nx, nx) array
        Process-noise covariance (Table 2), positive semi-definite.
    R_eta : (ny, ny) array
        Measurement-noise covariance (Table 2), positive definite.
    Q : (nx, nx) array
        State weight of L, eq. (42), positive semi-definite.
    R : float, or (nu, nu) array for a model with several inputs
        Control weight of L, eq. (42): L = 0.5 x'Qx + u'Ru (no 1/2 on the control term).
    S : (nx, nx) array or None
        Terminal weight S(N) of eq. (41). Not given in the paper. None (default) takes the solution
        P of the discrete algebraic Riccati equation at the model's equilibrium (with Q and 2R), so
        the terminal cost is the LQR cost-to-go and the horizon cut-off does not distort the
        problem; `terminal_weight()` returns the matrix used.
    integrator : {"euler", "rk4"}
        The cart-pole's: the paper's Euler step (eqs. 15-18) or RK4.
    settings : Settings
        How the SASC iteration is run.
    u_min, u_max : float or (nu,) array or None
        Bounds on the applied control, u_min <= u(k) <= u_max (an actuator that saturates): a
        number for every input, or one entry per input; -inf / inf (or None, the default) is no
        bound. `solve` and `ilqr` honour them exactly (projected steps, box-constrained DDP) and
        the Monte Carlo plant saturates at them.
    x_min, x_max : (nx,) array or None
        Bounds on the state, x_min <= x(k) <= x_max for k = 1..N (the cart's track): -inf / inf
        entries are no bound; x0 must lie within them. Honoured by an augmented Lagrangian
        (`Settings.constraint_tol`, ...); every result reports its largest violation.
    """

    M: float = 0.6
    m: float = 0.3
    l: float = 0.35
    g: float = 9.81
    tau: float = 0.05
    N: int = 100
    x0: np.ndarray | None = None
    M0: np.ndarray | None = None
    G: np.ndarray | None = None
    Q_w: np.ndarray | None = None
    R_eta: np.ndarray | None = None
    Q: np.ndarray | None = None
    R: float | np.ndarray = 0.1
    S: np.ndarray | None = None
    integrator: str = "euler"
    settings: Settings = field(default_factory=Settings)
    model: Any = None
    u_min: Any = None
    u_max: Any = None
    x_min: np.ndarray | None = None
    x_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        # frozen dataclass:
        set_: Callable[[str, Any], None] = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        if self.model is not None:
            _check_model(self.model)
            if isinstance(self.model, _core.CartPole):
                # A CartPole model is the cart-pole fields: one description of the plant, not two.
                for name in _CARTPOLE_FIELDS:
                    default = next(f.default for f in dataclasses.fields(Problem) if f.name == name)
                    given, own = getattr(self, name), getattr(self.model, name)
                    if given != default and given != own:
                        raise ValueError(f"{name} = {given!r} disagrees with the model's {name} = {own!r}; set it on "
                                         "the model")
                    set_(name, own)
                set_("model", None)
            else:
                # tau stays the time axis of a model without a sampling time of its own.
                own = [n for n in _CARTPOLE_FIELDS if n != "tau" or hasattr(self.model, "tau")]
                changed = [n for n in own
                           if getattr(self, n) != next(f.default for f in dataclasses.fields(Problem) if f.name == n)]
                if changed:
                    raise ValueError(f"{', '.join(changed)}: the cart-pole's parameters, but the model is "
                                     f"{self.model.name!r}; set its parameters on the model")
        for name in ("M", "m", "l", "g", "tau"):
            set_(name, _check_real(name, getattr(self, name), positive=True))
        _check_choice("integrator", self.integrator, INTEGRATORS)
        plant = self.plant()
        nx, nu, ny = plant.nx, plant.nu, plant.ny
        cartpole = self.model is None
        defaults = {"M0": 0.2 * np.eye(nx), "G": np.eye(nx), "Q_w": 1e-5 * np.eye(nx), "R_eta": 1e-5 * np.eye(ny)}
        if cartpole:  # Table 2
            defaults.update(x0=np.array([0.01, 0.0, -1.0, 0.0]), Q=np.diag([10.0, 1.0, 100.0, 1.0]))
        for name, value in defaults.items():
            if getattr(self, name) is None:
                set_(name, value)
        for name in ("x0", "Q"):
            if getattr(self, name) is None:
                raise ValueError(f"{name} is required with model={plant.name!r} (the defaults are the cart-pole's)")
        self._set_control_weight(nu)
        set_("N", _check_int("N", self.N, minimum=1, maximum=MAX_HORIZON,
                             why=" (the solvers hold about 1 kB per time step)"))
        for name, shape in _array_shapes(nx, ny).items():
            if name == "S" and self.S is None:
                continue
            set_(name, _check_array(name, getattr(self, name), shape))
        _core.require_covariance("M0", self.M0, nx, True)
        _core.require_covariance("Q_w", self.Q_w, nx, False)
        _core.require_covariance("R_eta", self.R_eta, ny, True)
        _core.require_covariance("Q", self.Q, nx, False)
        if self.S is not None:
            _core.require_covariance("S", self.S, nx, False)
        if not isinstance(self.settings, Settings):
            raise TypeError(f"settings must be a sasc.Settings, got {type(self.settings).__name__}")
        for name, n in (("u_min", nu), ("u_max", nu), ("x_min", nx), ("x_max", nx)):
            if getattr(self, name) is not None:
                set_(name, _check_bound(name, getattr(self, name), n))
        if any(b is not None for b in self.bounds.values()):
            _core.validate_bounds(model=plant, x0=self.x0, **self.bounds)  # the core's check: min < max, x0 inside

    def _set_control_weight(self, nu: int) -> None:
        R = self.R
        if nu == 1 or isinstance(R, numbers.Real) and not isinstance(R, (bool, np.bool_)):
            if nu == 1 and isinstance(R, np.ndarray) and R.size == 1:
                R = R.item()
            value = _check_real("R", R, positive=True)
            if not math.isfinite(2.0 * value):
                raise ValueError(f"R must be <= {sys.float_info.max / 2!r} (the solvers use 2R, the curvature of R u^2, "
                                 f"which must be finite in double precision), got {value!r}")
            if nu > 1:  # a number means R I
                object.__setattr__(self, "R", value * np.eye(nu))
                return
            object.__setattr__(self, "R", value)
            return
        arr = _check_array("R", R, (nu, nu))
        if not np.all(np.isfinite(2.0 * arr)):
            raise ValueError("R: 2R (the curvature of u'Ru) overflows double precision")
        _core.require_covariance("R", arr, nu, True)
        object.__setattr__(self, "R", arr)

    @classmethod
    def paper(cls) -> "Problem":
        """The article's example: Table 1 (model) and Table 2 (estimation and control), solved with
        our defaults (the stabilized variant, Newton steps, Anderson mixing, S = P)."""
        return cls()

    @classmethod
    def literal(cls) -> "Problem":
        """Tables 1-2 with the SASC iteration of section 3.4 as the article writes it.

        Equation by equation: the plain estimator step (31) on the gradient (30) (estimator_step
        "gradient"), the costate (38) with p(N) = S xbar(N), the stationary condition (45) and the
        plain control step (46) on the force sequence u(k) itself (variant "open_loop", step_rule
        "gradient"), constant gains, no acceleration (anderson_depth 0), the Euler model (15)-(18),
        L and phi of eqs. (41)-(42). What the article leaves open is stated, not taken from it:
        S(N) = Q (the article gives no S(N); Q is the state weight of L), a1 = `LITERAL_A1` and
        a2 = `LITERAL_A2` (the article gives no gains; see their comment for why these), G = I,
        eps and max_iter at the defaults of `Settings`, and the data y_p, which `solve` simulates.
        """
        tables = cls.paper()
        return dataclasses.replace(tables, S=tables.Q, settings=Settings(
            variant="open_loop", step_rule="gradient", estimator_step="gradient", gain="constant",
            estimator_gain="constant", a1=LITERAL_A1, a2=LITERAL_A2, anderson_depth=0))

    @classmethod
    def double_pendulum(cls) -> "Problem":
        """The second built-in plant's example: the double inverted pendulum on a cart
        (`sasc.DoublePendulumCart()`, tau = 0.01 s) at rest with the cart 0.5 m from the origin and
        the links tilted 0.05 and -0.05 rad, brought upright over the origin in N = 300 steps
        (3 s). Q weighs the cart position and both angles as the paper weighs the cart-pole's
        (position 100, angles 10, rates 1), R = 0.1; the noise is Table 2's (M0 = 0.2 I,
        Q_w = 1e-5 I, R_eta = 1e-5 I) with the cart position and both angles measured.

        SASC starts from the LQR closed loop at the upright. With the cart 1 m out (the paper's
        displacement) or the links at +-0.1 rad that start is already too far from the upright for
        the linear feedback to hold both links, and the iteration diverges in its first
        iterations (iLQR, a descent method with a line search, still converges from 1 m); at
        0.5 m and +-0.05 rad the optimal trajectory swings the links to 0.27 rad and SASC converges
        in 17 iterations (noise-free) to iLQR's optimum.
        """
        return cls(model=_core.DoublePendulumCart(), N=300, x0=np.array([-0.5, 0.05, -0.05, 0.0, 0.0, 0.0]),
                   Q=np.diag([100.0, 10.0, 10.0, 1.0, 1.0, 1.0]), R=0.1)

    @property
    def bounds(self) -> dict[str, np.ndarray | None]:
        """u_min, u_max, x_min, x_max by name (None: no bound), as the solvers take them."""
        return {name: getattr(self, name) for name in BOUND_FIELDS}

    @property
    def has_bounds(self) -> bool:
        """True when some bound is finite."""
        return any_finite_bound(*self.bounds.values())

    def plant(self) -> Any:
        """The model: `model`, or the C++ cart-pole with this problem's parameters when it is None."""
        if self.model is not None:
            return self.model
        return _core.CartPole(M=self.M, m=self.m, l=self.l, g=self.g, tau=self.tau, integrator=self.integrator)

    def core_arguments(self, model: Any = None) -> dict[str, Any]:
        """The keyword arguments the core's solvers, Monte Carlo runner and MPC controller all take
        from a problem: the model (`model`, default `plant()`), G, Q_w, R_eta, M0, x0, N, Q, R and the
        bounds. S is left to each caller (the solver takes `S`, None for the Riccati solution; the
        Monte Carlo runner `terminal_weight()`; MPC uses neither)."""
        if model is not None:
            own = self.plant()
            sizes = [(k, int(getattr(model, k)), int(getattr(own, k))) for k in ("nx", "nu", "ny")
                     if hasattr(model, k) and int(getattr(model, k)) != int(getattr(own, k))]
            if sizes:
                raise ValueError("model: " + ", ".join(f"{k} = {got}" for k, got, _ in sizes) +
                                 f", but the problem's model ({own.name}) has " +
                                 ", ".join(f"{k} = {want}" for k, _, want in sizes) +
                                 "; the model must be of the problem's sizes")
        return dict(model=self.plant() if model is None else model, G=self.G, Q_w=self.Q_w, R_eta=self.R_eta,
                    M0=self.M0, x0=self.x0, N=self.N, Q=self.Q, R=self.R, **self.bounds)

    @property
    def sampling_time(self) -> float:
        """The model's sampling time [s], the time axis of results: the model's own `tau` (the
        built-in models), else this problem's `tau` (a model written in Python has none)."""
        return float(getattr(self.plant(), "tau", self.tau))

    def lqr(self) -> dict[str, Any]:
        """DARE at the model's equilibrium of the discrete map, stage cost 0.5 x'Qx + u'Ru.

        Returns a dict with P (nx, nx), K ((nx,) for one input, else (nu, nx); u = u_eq - K (x - x_eq)),
        iterations and converged.
        """
        return _core.equilibrium_lqr(model=self.plant(), Q=self.Q, R=self.R)

    def terminal_weight(self) -> np.ndarray:
        """S(N) as used: `S`, or the Riccati solution P when `S` is None.

        Raises ValueError when `S` is None and the Riccati equation did not converge.
        """
        if self.S is not None:
            return self.S
        lqr = self.lqr()
        if not lqr["converged"]:
            raise ValueError("S: S is None, which means the Riccati solution P, but the Riccati equation at the model's "
                             "equilibrium did not converge for this model and Q, R (the model's parameters count too: "
                             "a time step tau too large for the plant can make its discretisation impossible to "
                             "stabilise); pass S explicitly")
        return lqr["P"]

    def replace(self, **changes: Any) -> "Problem":
        """`dataclasses.replace`, with unknown names in `changes` routed to `settings`."""
        own = {f.name for f in dataclasses.fields(self)}
        setting_names = {f.name for f in dataclasses.fields(Settings)}
        unknown = set(changes) - own - setting_names
        if unknown:
            raise ValueError(f"unknown problem or settings field(s): {', '.join(sorted(unknown))}")
        settings = {k: changes.pop(k) for k in list(changes) if k not in own}
        if settings:
            changes["settings"] = dataclasses.replace(changes.get("settings", self.settings), **settings)
        return dataclasses.replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        """Every field equal (arrays as `sasc._display.values_equal` compares them: shape, dtype kind
        and entries); a built-in model by its type and parameters, a run-time model by identity."""
        if not isinstance(other, Problem):
            return NotImplemented
        return all(_model_key(getattr(self, f.name)) == _model_key(getattr(other, f.name)) if f.name == "model"
                   else _display.values_equal(getattr(self, f.name), getattr(other, f.name))
                   for f in dataclasses.fields(self))

    def __hash__(self) -> int:
        """Not hashable (it holds numpy arrays): a TypeError."""
        return _display.not_hashable(self)

    # --- TOML ---------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain Python values (lists for arrays), with the settings as a nested table."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "settings":
                out["settings"] = dataclasses.asdict(v)
            elif f.name == "model" and v is not None:
                out["model"] = _model_table(v)
            elif v is None:
                continue  # TOML has no null: an absent key means the default
            elif isinstance(v, np.ndarray):
                out[f.name] = v.tolist()
            else:
                out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "configuration") -> "Problem":
        """Build from `to_dict` output. Unknown keys and wrong types raise ValueError naming the key."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a table of problem fields")
        own = {f.name: f for f in dataclasses.fields(cls)}
        unknown = set(data) - set(own)
        if unknown:
            raise ValueError(f"{source}: unknown key(s): {', '.join(sorted(unknown))}")
        kwargs = dict(data)
        if "model" in kwargs:
            kwargs["model"] = _model_from_table(kwargs["model"], source)
        if "settings" in kwargs:
            table = kwargs["settings"]
            if not isinstance(table, dict):
                raise ValueError(f"{source}: key 'settings' must be a table")
            names = {f.name for f in dataclasses.fields(Settings)}
            bad = set(table) - names
            if bad:
                raise ValueError(f"{source}: unknown key(s) in [settings]: {', '.join(sorted(bad))}")
            try:
                kwargs["settings"] = Settings(**table)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{source}: [settings] {exc}") from exc
            except RecursionError:  # the repr of a value nested thousands deep, in a message
                raise ValueError(f"{source}: [settings] a value is nested too deeply") from None
        try:
            return cls(**kwargs)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from exc
        except RecursionError:
            raise ValueError(f"{source}: a value is nested too deeply") from None

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> "Problem":
        """Read a problem written by `to_toml` (missing keys take the paper's defaults)."""
        path = os.fspath(path)
        return cls.from_dict(read_toml(path), source=path)

    def to_toml(self, path: str | os.PathLike[str]) -> None:
        """Write every field, atomically (a temporary file renamed into place)."""
        from ._io import atomic_write_text

        atomic_write_text(path, _dump_toml(self.to_dict()))


#: The built-in models a TOML file can name in its [model] table: type -> (class, parameters).
_TOML_MODELS = {"double_pendulum": ("DoublePendulumCart", ("M", "m1", "m2", "l1", "l2", "g", "tau", "integrator"))}


def _model_table(model: Any) -> dict[str, Any]:
    for kind, (cls_name, params) in _TOML_MODELS.items():
        if type(model).__name__ == cls_name:
            return {"type": kind, **{p: getattr(model, p) for p in params}}
    raise ValueError(f"model: the {model.name!r} model is defined in code and cannot be written to TOML (the "
                     f"built-in models can: {', '.join(['cartpole', *_TOML_MODELS])})")


def _model_from_table(table: Any, source: str) -> Any:
    if not isinstance(table, dict):
        raise ValueError(f"{source}: key 'model' must be a table with a 'type'")
    kind = table.get("type")
    if kind not in _TOML_MODELS:
        raise ValueError(f"{source}: [model] type must be one of {', '.join(map(repr, _TOML_MODELS))} (the cart-pole "
                         f"is the problem's own fields), got {kind!r}")
    cls_name, params = _TOML_MODELS[kind]
    bad = set(table) - {"type", *params}
    if bad:
        raise ValueError(f"{source}: unknown key(s) in [model]: {', '.join(sorted(bad))}")
    try:
        return getattr(_core, cls_name)(**{k: v for k, v in table.items() if k != "type"})
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: [model] {exc}") from exc


#: The named problems of `sasc run --preset`: the default first.
PRESETS = {"paper": Problem.paper, "literal": Problem.literal, "double_pendulum": Problem.double_pendulum}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _dump_toml(data: dict[str, Any]) -> str:
    lines = ["# sasc problem: the paper's names (see sasc.Problem)"]
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    for k, v in data.items():
        if k not in tables:
            lines.append(f"{k} = {_toml_value(v)}")
    for name, table in tables.items():
        lines.append("")
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"
