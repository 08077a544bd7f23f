"""Results: dataclasses of numpy arrays, time-major, with a status that says whether to trust them."""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from . import _display
from .labels import LABELS
from ._io import atomic_write
from .problem import ESTIMATORS, INITIAL_ESTIMATES, NOISE_MODES, STEP_RULES, VARIANTS, any_finite_bound

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from ._figures import ResultFigure
    from .policy import Policy
    from .problem import Problem

#: The paper's Table 3, for comparison only (never used by the solver).
PAPER_TABLE3 = {"cost": 700.6111, "mse": 2.8634e-6, "iterations": 45, "elapsed_s": 1.439}


@_display.summarised(_display.history_summary)
@_display.arrays_compared()
@dataclass(frozen=True)
class History:
    """Per-iteration numbers of a SASC run: one entry per completed iteration.

    Each array has `Result.iterations` entries, one fewer for a diverged run (the iteration that
    diverged completed nothing to record); entry i - 1 belongs to iteration i.

    Attributes
    ----------
    cost : J of eq. (33) after each iteration's forward pass.
    grad_norm : ``max_k |dJ/dv(k)|`` (open loop: ``max_k |dH/du(k)|``).
    dx : ``max_k |xhat(k)^(i+1) - xhat(k)^(i)|``.
    du : ``max_k |u(k)^(i) - u(k)^(i-1)|`` of the applied control (inf at the first iteration).
    dv : ``max_k |step on v(k)|`` (open loop: on u(k)).
    a1, a2 : gains used.
    mse : mean squared error of y_hat against the measured y.
    mixing : Anderson acceleration: how many earlier iterates were mixed into the step taken (0: the
        step rule's own step, unmixed: the first iteration, a restart, or acceleration off).
    """

    cost: np.ndarray
    grad_norm: np.ndarray
    dx: np.ndarray
    du: np.ndarray
    dv: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    mse: np.ndarray
    mixing: np.ndarray


@_display.summarised(_display.result_summary, html_table=True)
@_display.arrays_compared(untimed=("elapsed_s",), key_hint="id() or result.seed")
@dataclass(frozen=True)
class Result:
    """A SASC solve of the paper's problem (P).

    Trajectories are time-major: row k is time step k, time k * tau seconds.

    Printed, a Result is a summary of a few lines (a notebook shows it as a table); `plot` draws
    Figures 2-5. ``==`` compares every field but the wall time `elapsed_s` (arrays entry by entry,
    `sasc._display`), so two solves with the same seed are equal, and so is a saved Result loaded
    back; a Result is not hashable (it holds numpy arrays): key on ``id()`` or `seed`.

    Attributes
    ----------
    Shapes are the cart-pole's for `Problem.paper()` (nx = 4, ny = 2, one input); for another
    model they are its own, and the controls of a model with nu > 1 inputs are (N, nu).

    x_true : (N+1, nx) array
        The "real" system's states (simulated with eqs. 21-22).
    x_hat : (N+1, nx) array
        State estimate, eq. (31).
    x_bar : (N+1, nx) array
        State sweep forward, eq. (37): xbar(k+1) = f(xhat(k), u(k)), xbar(0) = x0_bar.
    y : (N+1, ny) array
        Measured output y(k) = h(x_true(k)) + eta(k).
    y_hat : (N+1, ny) array
        Output estimate h(xhat(k)), eq. (32).
    y_bar : (N+1, ny) array
        Output of the state sweep, eq. (39): ybar(k) = h(xbar(k)) (the cart-pole's (theta, x_cart)
        of x_bar), computed in the core with the model's output map.
    u : (N,) array
        Applied control (the cart-pole's force [N]): v(k) - K (xhat(k) - x_eq) (stabilized) or the
        optimised u(k) (open loop).
    v : (N,) array
        The control parameters of this iterate: u = v - K (x_hat - x_eq) (open loop: v equals u).
    dH_du : (N,) array
        Stationary condition, eq. (45): dJ/dv(k) (open loop: dH/du(k)).
    costate : (N+1, nx) array
        Costate p(k), eq. (38).
    K : (nx,) array, or (nu, nx)
        Feedback gain of the stabilized variant (zeros for open loop), applied as
        u(k) = v(k) - K (x_hat(k) - x_eq).
    history : History
        One entry per completed iteration; ``history.cost[-1] == cost`` when it is not empty.
    cost : float
        J of eq. (33) at the returned iterate. For a diverged run that is the last finite iterate
        (the one the arrays show), never a solution's cost; +inf when there is none (the first
        iteration diverged).
    mse : float
        Mean squared error of y_hat against the measured y (what the paper's Table 3 calls MSE),
        at the returned iterate; +inf when the first iteration diverged.
    mse_true : float
        Mean squared error of y_hat against the noise-free output h(x_true), likewise.
    est_rmse : (nx,) array
        The state estimate's error against the true state: root mean square of x_hat - x_true
        over k = 0..N, per component (the cart-pole's theta [rad], theta_dot [rad/s], x [m],
        x_dot [m/s]). The output MSEs see the measured components only; this shows a drifting
        velocity estimate. All +inf when the first iteration diverged.
    est_rmse_total : float
        The same over all nx (N+1) entries, sqrt(mean(est_rmse**2)); +inf likewise.
    cost_mean, cost_std : float
        Mean and standard deviation of J over the second half of the completed iterations (std 0
        when that half holds one): with noise="fresh", the SA estimate of the expected cost (25)
        and its spread. Both +inf when the first iteration diverged.
    iterations : int
        The number of iterations started. A message naming "iteration i" counts from 1 and names
        the iteration the run stopped in, so i == iterations; ``len(history.cost)`` is
        `iterations`, or ``iterations - 1`` when the run diverged.
    elapsed_s : float
        Wall time of the C++ solve [s].
    status : str
        "converged", "max_iterations" or "diverged". Only "converged" met the tolerance. Whatever
        the status every array is finite (history.du[0] is inf by definition), and so is every
        number of a converged or max_iterations run. A diverged run carries the last finite
        iterate and its numbers, or, when the first iteration already diverged, the initial
        iterate (x_hat = x0, u = 0, the rest zeros) with cost, mse, mse_true, cost_mean and
        cost_std +inf and an empty history. No number is NaN.
    message : str
        What happened, in words (for "diverged": the iteration and the quantity).
    variant, step_rule, noise : str
    seed : int
        The seed the noise was drawn with, also when `solve` drew it from fresh entropy
        (rng=None): ``solve(problem, rng=result.seed)`` repeats the run bit for bit.
    tau : float
    estimator, initial_estimate : str
        The settings of that name the run used ("sa" or "ekf"; "prior" or "measured").
    model : str
        The model's name ("cartpole", "double_pendulum", or a model's own).
    x_eq : (nx,) array
        The model's equilibrium, about which the cost and the feedback K are taken (zeros for the
        built-in models).
    control_violation, state_violation : float
        The largest violation of the control bounds by u and of the state bounds by x_bar (the
        state sweep the cost is evaluated on); 0 within them and without bounds. With bounds,
        "converged" means stationary for the bounded problem and every bound met to tolerance.
    u_min, u_max, x_min, x_max : arrays or None
        The problem's bounds ((nu,), (nx,); +-inf entries are none), for the figures.
    """

    x_true: np.ndarray
    x_hat: np.ndarray
    x_bar: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    y_bar: np.ndarray
    u: np.ndarray
    v: np.ndarray
    dH_du: np.ndarray
    costate: np.ndarray
    K: np.ndarray
    history: History
    cost: float
    mse: float
    mse_true: float
    est_rmse: np.ndarray
    est_rmse_total: float
    cost_mean: float
    cost_std: float
    iterations: int
    elapsed_s: float
    status: str
    message: str
    variant: str
    step_rule: str
    noise: str
    seed: int
    tau: float
    estimator: str
    initial_estimate: str
    model: str = "cartpole"
    x_eq: np.ndarray | None = None
    control_violation: float = 0.0
    state_violation: float = 0.0
    u_min: np.ndarray | None = None
    u_max: np.ndarray | None = None
    x_min: np.ndarray | None = None
    x_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.x_eq is None:
            object.__setattr__(self, "x_eq", np.zeros(self.x_hat.shape[1]))

    @property
    def converged(self) -> bool:
        """True when the tolerance was met: the only status whose numbers are a solution."""
        return self.status == "converged"

    @property
    def has_bounds(self) -> bool:
        """True when the problem had a finite bound."""
        return any_finite_bound(self.u_min, self.u_max, self.x_min, self.x_max)

    def bounds_text(self) -> str:
        """The finite bounds in words, e.g. ``"|u| <= 5, x_cart in [-1.2, inf]"``."""
        return describe_bounds(self.model, self.u_min, self.u_max, self.x_min, self.x_max)

    @property
    def t(self) -> np.ndarray:
        """Time of each state row, k * tau [s]."""
        return np.arange(self.x_hat.shape[0]) * self.tau

    def policy(self) -> "Policy":
        """The solved control as a policy: u(k) = v(k) - K (xhat(k) - x_eq) (open loop: K = 0, u = v)."""
        from .policy import Policy

        return Policy.feedback(f"SASC ({self.variant})", self.v, self.K, self.x_eq)

    def table(self) -> str:
        """Table 3 of the paper beside this run's numbers (the paper's row for the cart-pole only).

        A diverged run has no optimal cost: its row shows "- (diverged)" for the cost and "-" for
        the MSEs (the last finite iterate's numbers stay in `cost`, `mse`, `mse_true`), so that
        nothing in the table can be read as a solution's cost.
        """
        diverged = self.status == "diverged"
        ours = (("- (diverged)", "-", "-", "-") if diverged else
                (f"{self.cost:.4f}", f"{self.mse:.4e}", f"{self.mse_true:.4e}", f"{self.est_rmse_total:.4e}"))
        rows = [
            (f"SASC, sasc ({self.variant}, {self.step_rule})", *ours, str(self.iterations), f"{self.elapsed_s:.6f}",
             self.status),
        ]
        if self.model == "cartpole":  # the paper's row belongs beside the paper's plant only
            rows.insert(0, ("SASC, paper (Table 3)", f"{PAPER_TABLE3['cost']:.4f}", f"{PAPER_TABLE3['mse']:.4e}", "-",
                            "-", str(PAPER_TABLE3["iterations"]), f"{PAPER_TABLE3['elapsed_s']:.3f}", "-"))
        head = ("Algorithm", "Optimal cost", "MSE (y)", "MSE (h(x))", "RMSE (x)", "Iterations", "Elapsed time (s)",
                "Status")
        widths = [max(len(r[i]) for r in (head, *rows)) for i in range(len(head))]
        fmt = "  ".join("{:<%d}" % w for w in widths)
        lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r) for r in rows]
        lines.append(f"noise: {self.noise}, seed {self.seed}; {self.message}.")
        if self.has_bounds:
            lines.append(f"bounds: {self.bounds_text()}; largest violation: control {self.control_violation:.3e}, "
                         f"state (x_bar) {self.state_violation:.3e}")
        lines.append("MSE (y): y_hat against the measured output; MSE (h(x)): against the noise-free output; "
                     "RMSE (x): x_hat against the true state.")
        if not diverged:
            from .labels import state_labels

            each = ", ".join(f"{name} {e:.3e}{(' ' + unit) if unit else ''}"
                             for (name, unit), e in zip(state_labels(self.model, self.est_rmse.size), self.est_rmse))
            lines.append(f"state estimate ({self.estimator}, x_hat(0) {self.initial_estimate}), RMSE against x_true: "
                         f"{each}")
        if self.noise == "fresh" and not diverged:
            lines.append(f"expected cost (eq. 25), SA estimate over the last half: {self.cost_mean:.4f} "
                         f"+- {self.cost_std:.4f} (std)")
        return "\n".join(lines)

    @overload
    def plot(self, which: Literal["all"] = "all", *, problem: Problem | None = None) -> list[Figure]: ...

    @overload
    def plot(self, which: ResultFigure, *, problem: Problem | None = None) -> Figure: ...

    def plot(self, which: str = "all", *, problem: Problem | None = None) -> Figure | list[Figure]:
        """The paper's Figures 2-5 of this run, drawn by `sasc.plot` (needs matplotlib).

        Parameters
        ----------
        which : {"all", "output", "states", "control", "stationary"}
            "output": Figure 2, y_hat against the measured y, one panel per output; "states":
            Figure 3, x_hat against x_true, one panel per state; "control": Figure 4, the applied u,
            one panel per input; "stationary": Figure 5, the stationary condition (dH/du, or dJ/dv
            for the stabilized variant). "all" (default): the four, in that order.
        problem : Problem, optional
            The problem this run solved: adds the paper's dH/du of eq. (45) to Figure 5 for the
            stabilized variant (`sasc.plot.figure_stationary`).

        Returns
        -------
        matplotlib.figure.Figure, or a list of the four for "all"
            Figures made without pyplot (save them with ``fig.savefig``; a notebook shows them).
        """
        from ._figures import result_figures

        return result_figures(self, which, problem)

    def summary(self) -> dict[str, Any]:
        """The scalar fields, JSON-ready."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if not isinstance(getattr(self, f.name), (np.ndarray, History)) and f.name not in _BOUND_ARRAYS}

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write every array and scalar to one .npz file, atomically."""
        arrays = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                  if isinstance(getattr(self, f.name), np.ndarray)}
        arrays.update({f"history_{k}": v for k, v in dataclasses.asdict(self.history).items()})
        summary = json.dumps(self.summary())

        def write(tmp: str) -> None:
            with open(tmp, "wb") as fh:
                np.savez(fh, summary=np.array(summary), **arrays)

        atomic_write(path, write)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "Result":
        """Read a file written by `save`, checking every field.

        Raises
        ------
        ValueError
            Naming the file, when it is not an npz written by `save` (truncated, corrupt, another
            format, pickled arrays), when a key is missing or unexpected, or when a field is wrong:
            arrays of float64 with shapes consistent with N and the model's sizes (x_hat (N+1, nx),
            u (N,) or (N, nu), each history array (iterations,)), for the cart-pole y_bar equal to
            h(x_bar) (eq. 39; a file written before y_bar existed gets it from x_bar), finite (except history.du[0], inf by definition, and a
            diverged run's cost, which may be +inf), the status, variant, step rule and noise one
            of their names, the scalars of the right type and range.
        OSError
            When the file cannot be read (absent, no permission, ...).
        """
        path = os.fspath(path)
        with open(path, "rb") as fh:
            raw = fh.read()
        return _result_from_npz(raw, path)


def describe_bounds(model: str, u_min: Any, u_max: Any, x_min: Any, x_max: Any) -> str:
    """The finite bounds of a problem in words, with the model's labels ("F in [-5, 5], x in [-1.2, inf]")."""
    from .labels import control_labels, state_labels

    parts = []
    for lo, hi, labels in ((u_min, u_max, None), (x_min, x_max, "states")):
        if lo is None and hi is None:
            continue
        n = len(lo if lo is not None else hi)
        lo = np.full(n, -np.inf) if lo is None else np.asarray(lo)
        hi = np.full(n, np.inf) if hi is None else np.asarray(hi)
        names = state_labels(model, n) if labels else control_labels(model, n)
        for i, (name, _unit) in enumerate(names):
            if np.isfinite(lo[i]) or np.isfinite(hi[i]):
                parts.append(f"{name} in [{lo[i]:g}, {hi[i]:g}]")
    return ", ".join(parts) if parts else "none"


_SUMMARY_REALS = ("cost", "mse", "mse_true", "est_rmse_total", "cost_mean", "cost_std", "elapsed_s", "tau",
                  "control_violation", "state_violation")
#: The bounds: arrays saved only when set, whose entries may be +-inf (no bound).
_BOUND_ARRAYS = {"u_min": "nu", "u_max": "nu", "x_min": "nx", "x_max": "nx"}
#: Summary keys of files saved before the bounds existed: those runs had none.
_SUMMARY_BEFORE_BOUNDS = {"control_violation": 0.0, "state_violation": 0.0}
#: +inf in a diverged run that has no finite iterate (its first iteration diverged); finite otherwise.
_DIVERGED_MAY_BE_INF = ("cost", "mse", "mse_true", "est_rmse_total", "cost_mean", "cost_std")
_SUMMARY_CHOICES = {"status": ("converged", "max_iterations", "diverged"), "variant": VARIANTS,
                    "step_rule": STEP_RULES, "noise": NOISE_MODES, "estimator": ESTIMATORS,
                    "initial_estimate": INITIAL_ESTIMATES}
#: Summary keys of files saved before they existed, and what those runs were: the SA estimator
#: with x_hat(0) estimated from y(0); their estimation error is computed from x_hat and x_true.
_SUMMARY_BEFORE_EST = {"estimator": "sa", "initial_estimate": "measured"}
#: Relative agreement required between a file's est_rmse and the one its x_hat and x_true give.
_EST_RMSE_RTOL = 1e-9


def _check_npz_sizes(raw: bytes, path: str) -> None:
    """Before any array is read: each member of the zip is stored uncompressed (as np.savez writes
    them), and the array its .npy header declares fits in the member. A compressed member could
    unpack to far more than the file (a 336 kB file took 669 MB), and a header could claim an array
    larger than memory (MemoryError) with nothing behind it."""
    import zipfile

    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as zf:
            for info in zf.infolist():
                what = f"{path}: not a result file written by Result.save (member {info.filename!r}"
                if info.compress_type != zipfile.ZIP_STORED:
                    raise ValueError(f"{what} is compressed; Result.save stores its arrays uncompressed)")
                if info.file_size > len(raw):
                    raise ValueError(f"{what} claims {info.file_size} bytes in a file of {len(raw)})")
                with zf.open(info) as member:
                    version = np.lib.format.read_magic(member)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(member)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(member)
                    else:
                        raise ValueError(f"{what} has .npy format version {version})")
                    header = member.tell()
                nbytes = math.prod(shape) * dtype.itemsize
                if dtype.hasobject or nbytes > info.file_size - header:
                    raise ValueError(f"{what} declares an array of shape {shape} and dtype {dtype}, "
                                     f"{nbytes} bytes, with {info.file_size - header} bytes behind its header)")
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - zipfile and numpy raise many types on corrupt bytes
        raise ValueError(f"{path}: not a result file written by Result.save (corrupt or truncated npz: "
                         f"{type(exc).__name__}: {exc})") from None


def _read_npz(raw: bytes, path: str) -> tuple[dict[str, np.ndarray], Any]:
    """Every array of the npz in `raw`, and the parsed summary (None when absent)."""
    if not raw.startswith(b"PK\x03\x04"):
        raise ValueError(f"{path}: not a result file written by Result.save (not an npz file)")
    _check_npz_sizes(raw, path)
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:  # an NpzFile: the bytes start as a zip
            arrays = {k: data[k] for k in data.files}
    except MemoryError:
        raise
    except Exception as exc:  # noqa: BLE001 - zipfile and numpy raise many types on corrupt bytes
        raise ValueError(f"{path}: not a result file written by Result.save (corrupt or truncated npz: "
                         f"{type(exc).__name__}: {exc})") from None
    if "summary" not in arrays:
        return arrays, None
    summary = arrays.pop("summary")
    if summary.shape != () or summary.dtype.kind != "U":
        raise ValueError(f"{path}: summary must be one string (JSON), got an array of {summary.dtype} "
                         f"with shape {summary.shape}")
    try:
        fields = json.loads(str(summary))
    except (ValueError, RecursionError) as exc:
        raise ValueError(f"{path}: summary is not JSON ({type(exc).__name__})") from None
    if not isinstance(fields, dict):
        raise ValueError(f"{path}: summary must be a JSON object, got {type(fields).__name__}")
    return arrays, fields


def _check_keys(path: str, what: str, found: set[str], expected: set[str],
                optional: set[str] | frozenset[str] = frozenset()) -> None:
    missing, unexpected = expected - found - optional, found - expected
    if missing:
        raise ValueError(f"{path}: not a complete result file, {what} missing: {', '.join(sorted(missing))}")
    if unexpected:
        raise ValueError(f"{path}: not a result file written by Result.save, {what} unexpected: "
                         f"{', '.join(sorted(unexpected))}")


def _check_summary(path: str, fields: dict[str, Any]) -> dict[str, Any]:
    expected = {f.name for f in dataclasses.fields(Result)
                if f.name not in _ARRAY_SHAPES and f.name not in ("history", "est_rmse") and f.name not in _BOUND_ARRAYS}
    new_keys = {"est_rmse_total", *_SUMMARY_BEFORE_EST}
    _check_keys(path, "summary key(s)", set(fields), expected, optional=new_keys | {"model", *_SUMMARY_BEFORE_BOUNDS})
    # files written before other models existed: the cart-pole's; before the bounds: none
    fields = {"model": "cartpole", **_SUMMARY_BEFORE_BOUNDS, **fields}
    if not isinstance(fields["model"], str) or not fields["model"]:
        raise ValueError(f"{path}: model must be a model's name (a non-empty string), got {fields['model']!r:.80}")
    present = new_keys & set(fields)
    if not present:  # a file saved before these existed: est_rmse_total is set from its arrays
        fields = {**fields, **_SUMMARY_BEFORE_EST, "est_rmse_total": 0.0}
    elif present != new_keys:
        raise ValueError(f"{path}: not a complete result file, summary key(s) missing: "
                         f"{', '.join(sorted(new_keys - present))}")
    for name in _SUMMARY_REALS:
        v = fields[name]
        if not isinstance(v, float):  # json gives float for every float save wrote
            raise ValueError(f"{path}: {name} must be a real number, got {type(v).__name__}")
        if name in _DIVERGED_MAY_BE_INF:
            if math.isnan(v) or v == -math.inf:
                raise ValueError(f"{path}: {name} must be finite or +inf (a diverged run), got {v}")
        elif not math.isfinite(v):
            raise ValueError(f"{path}: {name} must be finite, got {v}")
        if name == "tau" and not v > 0:
            raise ValueError(f"{path}: tau must be > 0, got {v}")
        if name in ("mse", "mse_true", "est_rmse_total", "cost_std", "elapsed_s", "control_violation",
                    "state_violation") and not v >= 0:
            raise ValueError(f"{path}: {name} must be >= 0, got {v}")
    for name, lo, hi in (("iterations", 0, None), ("seed", 0, 2**64)):
        v = fields[name]
        if isinstance(v, bool) or not isinstance(v, int):
            raise ValueError(f"{path}: {name} must be an integer, got {type(v).__name__}")
        if v < lo or (hi is not None and v >= hi):
            raise ValueError(f"{path}: {name} must be " + ("in [0, 2**64)" if hi else f">= {lo}") + f", got {v}")
    for name, choices in _SUMMARY_CHOICES.items():
        if not isinstance(fields[name], str) or fields[name] not in choices:
            raise ValueError(f"{path}: {name} must be one of {', '.join(map(repr, choices))}, "
                             f"got {fields[name]!r:.80}")
    for name in _DIVERGED_MAY_BE_INF:
        if fields[name] == math.inf and fields["status"] != "diverged":
            raise ValueError(f"{path}: {name} is +inf but the status is {fields['status']!r}; only a diverged "
                             "run's may be")
    if not isinstance(fields["message"], str):
        raise ValueError(f"{path}: message must be a string, got {type(fields['message']).__name__}")
    return fields


#: Rows of each array in units of N (None: no time axis), and what its columns are: "nx" states,
#: "ny" outputs, "nu" controls (a model with one input has none: (N,)), "K" the gain ((nx,) or (nu, nx)).
_ARRAY_SHAPES = {"x_true": (1, "nx"), "x_hat": (1, "nx"), "x_bar": (1, "nx"), "y": (1, "ny"), "y_hat": (1, "ny"),
                 "y_bar": (1, "ny"), "u": (0, "nu"), "v": (0, "nu"), "dH_du": (0, "nu"), "costate": (1, "nx"),
                 "K": (None, "K"), "x_eq": (None, "nx")}
#: Arrays a file may lack: written before they existed.
_OPTIONAL_ARRAYS = {"history_mixing", "y_bar", "est_rmse", "x_eq"}


def _result_from_npz(raw: bytes, path: str) -> Result:
    arrays, fields = _read_npz(raw, path)
    history_keys = {f"history_{f.name}" for f in dataclasses.fields(History)}
    # Files written before `mixing` existed lack it: no mixing recorded means plain steps. Files
    # written before `y_bar` existed lack it: it is h(x_bar), eq. (39), taken from x_bar below.
    _check_keys(path, "array(s)", set(arrays) | ({"summary"} if fields is not None else set()),
                set(_ARRAY_SHAPES) | history_keys | {"summary", "est_rmse"} | set(_BOUND_ARRAYS),
                optional=_OPTIONAL_ARRAYS | set(_BOUND_ARRAYS))
    before_est = "estimator" not in fields  # saved before est_rmse existed (or incomplete: refused below)
    fields = _check_summary(path, fields)
    if before_est == ("est_rmse" in arrays):
        raise ValueError(f"{path}: not a complete result file, " +
                         ("summary key(s) missing: est_rmse_total, estimator, initial_estimate" if before_est
                          else "array(s) missing: est_rmse"))

    def check_float(name: str, a: np.ndarray) -> None:
        if a.dtype != np.float64:
            raise ValueError(f"{path}: {name} must be an array of float64, got {a.dtype}")

    # A built-in model's sizes are known (labels.LABELS); another model's come from the arrays.
    known = LABELS.get(fields["model"])
    x_hat = arrays["x_hat"]
    check_float("x_hat", x_hat)
    want_nx = len(known["states"]) if known else None
    cols = want_nx if want_nx else "nx"
    if x_hat.ndim != 2 or x_hat.shape[1] < 1 or (want_nx and x_hat.shape[1] != want_nx):
        raise ValueError(f"{path}: x_hat must have shape (N+1, {cols}), got {x_hat.shape}")
    if x_hat.shape[0] < 2:
        raise ValueError(f"{path}: x_hat must have shape (N+1, {cols}) with N >= 1, got {x_hat.shape}")
    N, nx = x_hat.shape[0] - 1, x_hat.shape[1]
    y, u = arrays["y"], arrays["u"]
    if known:
        ny, nu = len(known["outputs"]), len(known["controls"])
    else:
        ny = y.shape[1] if y.ndim == 2 and y.shape[1] >= 1 else -1
        nu = 1 if u.ndim == 1 else u.shape[1] if u.ndim == 2 and u.shape[1] > 1 else -1
    x_bar = arrays["x_bar"]
    measured = list(known["measured"]) if known else None  # the columns a built-in model's h picks
    if "y_bar" not in arrays and measured and x_bar.ndim == 2 and x_bar.shape[1] == nx:
        arrays["y_bar"] = np.ascontiguousarray(x_bar[:, measured])
    if "x_eq" not in arrays:
        arrays["x_eq"] = np.zeros(nx)  # files written before x_eq existed: the built-in models' origin
    sizes = {"nx": (nx,), "ny": (ny,), "nu": () if nu == 1 else (nu,), "K": (nx,) if nu == 1 else (nu, nx)}
    for name, (rows, cols) in _ARRAY_SHAPES.items():
        a = arrays[name]
        check_float(name, a)
        shape = sizes[cols] if rows is None else (N + rows, *sizes[cols])
        if a.shape != shape or -1 in shape:
            raise ValueError(f"{path}: {name} must have shape {shape} (N = {N} from x_hat), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{path}: {name} must be finite")
    if measured and not np.array_equal(arrays["y_bar"], x_bar[:, measured]):
        raise ValueError(f"{path}: y_bar must equal h(x_bar) (eq. 39: the columns {measured} of x_bar)")
    n_iter = fields["iterations"]
    if "history_mixing" not in arrays:
        arrays["history_mixing"] = np.zeros(len(arrays["history_cost"]), dtype=np.int32)
    for key in sorted(history_keys):
        a = arrays[key]
        if key == "history_mixing":
            if a.dtype.kind not in "iu":
                raise ValueError(f"{path}: {key} must be an array of integers, got {a.dtype}")
        else:
            check_float(key, a)
        # One counting rule: a history entry per completed iteration; a diverged run's last did not complete.
        rows = n_iter - 1 if fields["status"] == "diverged" and n_iter > 0 else n_iter
        if a.shape != (rows,):
            raise ValueError(f"{path}: {key} must have shape ({rows},) (iterations = {n_iter}, status "
                             f"{fields['status']}), got {a.shape}")
        if key == "history_du" and rows:
            if a[0] != math.inf:
                raise ValueError(f"{path}: history_du[0] must be +inf (no earlier control), got {a[0]}")
            if not np.all(np.isfinite(a[1:])):
                raise ValueError(f"{path}: history_du must be finite after the first iteration")
        elif key == "history_mixing":
            if np.any(a < 0):
                raise ValueError(f"{path}: history_mixing must be >= 0")
        elif not np.all(np.isfinite(a)):
            raise ValueError(f"{path}: {key} must be finite")
    history = History(**{f.name: arrays[f"history_{f.name}"] for f in dataclasses.fields(History)})
    fields["est_rmse"] = _check_est_rmse(path, arrays, fields, no_iterate=history.cost.size == 0)
    for name, cols in _BOUND_ARRAYS.items():
        if name not in arrays:
            continue
        a = arrays[name]
        check_float(name, a)
        want = (nx,) if cols == "nx" else (max(nu, 1),)
        if a.shape != want:
            raise ValueError(f"{path}: {name} must have shape {want}, got {a.shape}")
        if np.any(np.isnan(a)):
            raise ValueError(f"{path}: {name} must not contain NaN (+-inf is no bound)")
        fields[name] = a
    array_fields: dict[str, Any] = {k: arrays[k] for k in _ARRAY_SHAPES}  # Any: mypy matches ** against every field
    return Result(history=history, **array_fields, **fields)


def _check_est_rmse(path: str, arrays: dict[str, np.ndarray], fields: dict[str, Any], *, no_iterate: bool) -> np.ndarray:
    """The file's est_rmse, checked against its x_hat and x_true (and est_rmse_total against it); a
    file saved before est_rmse existed gets them from those arrays. +inf only without an iterate."""
    inf_allowed = no_iterate and fields["status"] == "diverged"
    with np.errstate(over="ignore", invalid="ignore"):  # a damaged file's huge entries: +inf, refused below
        err = np.sqrt(np.mean((arrays["x_hat"] - arrays["x_true"]) ** 2, axis=0))
        err_total = float(np.sqrt(np.mean(err**2)))
    if "est_rmse" not in arrays:
        rmse = np.full(arrays["x_hat"].shape[1], math.inf) if inf_allowed else err
        fields["est_rmse_total"] = math.inf if inf_allowed else err_total
        return rmse
    rmse = arrays["est_rmse"]
    if rmse.dtype != np.float64:
        raise ValueError(f"{path}: est_rmse must be an array of float64, got {rmse.dtype}")
    nx = arrays["x_hat"].shape[1]
    if rmse.shape != (nx,):
        raise ValueError(f"{path}: est_rmse must have shape ({nx},), got {rmse.shape}")
    total = fields["est_rmse_total"]
    if np.all(rmse == math.inf) and total == math.inf:
        if not inf_allowed:
            raise ValueError(f"{path}: est_rmse is +inf but the run has an iterate (status {fields['status']!r}, "
                             f"{fields['iterations']} iterations); only a diverged run without one may have")
        return rmse
    if not np.all(np.isfinite(rmse)) or not math.isfinite(total):
        raise ValueError(f"{path}: est_rmse and est_rmse_total must be finite, or all +inf (a diverged run "
                         "without an iterate)")
    if not np.allclose(rmse, err, rtol=_EST_RMSE_RTOL, atol=0.0):
        raise ValueError(f"{path}: est_rmse {rmse.tolist()} is not the RMS of x_hat - x_true in the file "
                         f"({err.tolist()})")
    with np.errstate(over="ignore"):
        rms = float(np.sqrt(np.mean(rmse**2)))
    if not math.isclose(total, rms, rel_tol=_EST_RMSE_RTOL, abs_tol=0.0):
        raise ValueError(f"{path}: est_rmse_total {total} is not sqrt(mean(est_rmse**2))")
    return rmse
