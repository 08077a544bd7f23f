"""How results read and compare: short summaries (repr, HTML for notebooks) and value equality.

A result holds arrays of hundreds of numbers; its repr is a summary of a few lines instead (status,
cost, iterations, the settings that tell runs apart, the arrays' shapes, never their contents),
at most `MAX_LINES` lines of at most `WIDTH` columns. `summarised` gives a class that repr (and,
with ``html_table=True``, the ``_repr_html_`` a notebook shows: a table of the same summary) from one
of the ``*_summary`` functions here.

`arrays_compared` gives a frozen dataclass of arrays the equality it should have: ``a == b`` when
both are of the same type and every field is equal (arrays of the same shape, of the same kind
of dtype, with equal entries, NaN equal to NaN; nested dataclasses, lists and tuples field by
field), NotImplemented against another type, so ``result != 3`` is True. Wall times are
measurements of a run, not part of its outcome, and are left out: two solves with the same seed
are equal. Such a type is not hashable (numpy arrays can be changed in place): ``hash`` raises a
TypeError that says what to key on. Types of scalars alone (`Settings`, `MpcPolicy`) keep the
dataclass's equality and hash.
"""

from __future__ import annotations

import dataclasses
import html
import math
from typing import TYPE_CHECKING, Any, Callable, NamedTuple, Sequence, TypeVar

import numpy as np

if TYPE_CHECKING:
    from .compare import Comparison, MethodRow
    from .monte_carlo import MonteCarloResult
    from .mpc import MpcController, MpcPolicy
    from .policy import Lqr, Policy
    from .problem import Problem, Settings
    from .result import History, Result
    from .simulation import Simulation
    from .solvers import Estimate, IlqrResult

#: The widest line of a repr, and the most lines it has.
WIDTH = 100
MAX_LINES = 8
#: The longest name or text a summary shows of something it did not write (a model's, a policy's).
MAX_TEXT = 48

_T = TypeVar("_T")


# --- the summary ----------------------------------------------------------------------------------

class Item(NamedTuple):
    """One entry of a summary: `key` and `value` are the HTML table's row, `text` the repr's words."""

    key: str
    value: str
    text: str


def item(key: str, value: Any) -> Item:
    """``key value``, e.g. "cost 744.5589"."""
    return Item(key, str(value), f"{key} {value}")


def setting(key: str, value: Any) -> Item:
    """``key=value``, e.g. "variant=stabilized"."""
    return Item(key, str(value), f"{key}={value}")


def said(key: str, text: str) -> Item:
    """An entry whose words say it all, e.g. "converged after 16 iterations" (key "status")."""
    return Item(key, text, text)


class Group(NamedTuple):
    """Entries shown together: joined by ", " in the repr (groups by "; "); in HTML one row per
    entry, or one row named `title` holding them all."""

    items: Sequence[Item]
    title: str = ""


class Summary(NamedTuple):
    """What a repr and a notebook's table show of an object named `name`."""

    name: str
    groups: Sequence[Group]

    def text(self) -> str:
        """``name(...)``: the entries joined by ", " (groups by "; "), at most `WIDTH` columns and
        `MAX_LINES` lines; a line never breaks inside an entry, and a group that does not fit on
        the rest of a line starts the next one."""
        groups = [[i.text for i in g.items] for g in self.groups if g.items]
        indent = " " * (len(self.name) + 1)
        lines: list[str] = []
        line, empty = f"{self.name}(", True
        for gi, texts in enumerate(groups):
            last_group = gi == len(groups) - 1
            words = [t + ("" if last_group and k == len(texts) - 1 else ";" if k == len(texts) - 1 else ",")
                     for k, t in enumerate(texts)]
            for k, word in enumerate(words):
                ahead = len(" ".join(words)) if k == 0 else len(word)  # a group starts where it fits whole
                if not empty and len(line) + 1 + ahead > WIDTH - 1:
                    lines.append(line)
                    line, empty = indent, True
                line, empty = line + ("" if empty else " ") + word, False
        lines.append(line)
        if len(lines) > MAX_LINES:
            lines = lines[:MAX_LINES]
            lines[-1] = lines[-1][:WIDTH - 5] + " ..."
        return "\n".join(lines) + ")"

    def html(self) -> str:
        """A small HTML table of the same entries (every text escaped)."""
        rows: list[str] = []
        for g in self.groups:
            if not g.items:
                continue
            pairs = [(g.title, ", ".join(i.text for i in g.items))] if g.title else [(i.key, i.value) for i in g.items]
            rows.extend(f'<tr><th style="text-align:left">{html.escape(k)}</th>'
                        f'<td style="text-align:left">{html.escape(v)}</td></tr>' for k, v in pairs)
        return (f'<table class="sasc-summary"><caption style="text-align:left"><b>{html.escape(self.name)}</b>'
                f'</caption><tbody>{"".join(rows)}</tbody></table>')


def summarised(summary: Callable[[Any], Summary], *, html_table: bool = False) -> Callable[[type[_T]], type[_T]]:
    """A class decorator: ``repr(obj)`` is ``summary(obj).text()``; with `html`, a notebook shows
    ``summary(obj).html()`` (``_repr_html_``) with `html_table`. Put it above ``@dataclass``, whose repr it replaces."""

    def decorate(cls: type[_T]) -> type[_T]:
        def __repr__(self: Any) -> str:
            return summary(self).text()

        __repr__.__doc__ = f"A summary of the {cls.__name__} in a few lines (sasc._display)."
        setattr(cls, "__repr__", __repr__)
        if html_table:
            def _repr_html_(self: Any) -> str:
                return summary(self).html()

            _repr_html_.__doc__ = f"The {cls.__name__}'s summary as an HTML table, for notebooks."
            setattr(cls, "_repr_html_", _repr_html_)
        return cls

    return decorate


# --- equality ---------------------------------------------------------------------------------------

def values_equal(a: Any, b: Any) -> bool:
    """Whether two field values are equal: arrays by shape, dtype kind and entries (NaN equal to
    NaN); lists and tuples entry by entry; everything else (nested dataclasses too) by ==."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if not (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)):
            return False
        return (a.shape == b.shape and a.dtype.kind == b.dtype.kind
                and bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")))
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(values_equal(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    same = a == b
    return same if isinstance(same, bool) else bool(same) if isinstance(same, np.bool_) else False


def not_hashable(self: Any, key_hint: str = "id()") -> int:
    """The __hash__ of a type holding numpy arrays: a TypeError saying what to key on instead."""
    raise TypeError(f"{type(self).__name__} is not hashable: it holds numpy arrays; compare with ==, or key on "
                    f"{key_hint}")


def arrays_compared(*, untimed: tuple[str, ...] = (), key_hint: str = "id()") -> Callable[[type[_T]], type[_T]]:
    """A decorator for a frozen dataclass holding arrays: == compares the type and every field but
    the wall times named in `untimed` (see the module's docstring); hash raises a TypeError that
    suggests `key_hint`. Put it above ``@dataclass``."""

    def decorate(cls: type[_T]) -> type[_T]:
        names = tuple(f.name for f in dataclasses.fields(cls) if f.compare and f.name not in untimed)  # type: ignore[arg-type]
        missing = set(untimed) - {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        if missing:
            raise TypeError(f"{cls.__name__} has no field(s) {', '.join(sorted(missing))}")

        def __eq__(self: Any, other: object) -> bool:
            if type(other) is not type(self):
                return NotImplemented
            return all(values_equal(getattr(self, n), getattr(other, n)) for n in names)

        def __hash__(self: Any) -> int:
            return not_hashable(self, key_hint)

        skipped = f" (not the wall time{'s' if len(untimed) > 1 else ''} {', '.join(untimed)})" if untimed else ""
        __eq__.__doc__ = (f"Same type and every field equal{skipped}: arrays of the same shape and dtype kind with "
                          "equal entries (NaN equal to NaN).")
        __hash__.__doc__ = f"Not hashable (it holds numpy arrays): a TypeError; key on {key_hint}."
        setattr(cls, "__eq__", __eq__)
        setattr(cls, "__hash__", __hash__)
        return cls

    return decorate


# --- words and numbers ------------------------------------------------------------------------------

def number(x: float, digits: int = 7) -> str:
    """`x` to `digits` significant digits ("744.5589", "7.1e-14" with 2), "inf" and "nan" as such."""
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def seconds(s: float) -> str:
    """A wall time to 3 significant digits in s, ms or us ("1.23 s", "264 us")."""
    if s >= 1.0 or s <= 0.0 or not math.isfinite(s):
        return f"{number(s, 3)} s"
    return f"{number(s * 1e3, 3)} ms" if s >= 1e-3 else f"{number(s * 1e6, 3)} us"


def clip(text: str, limit: int = MAX_TEXT) -> str:
    """`text` on one line, cut to `limit` characters ("..." marks the cut)."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[:limit - 3] + "..."


def shape_text(shape: tuple[int, ...]) -> str:
    """"(101, 4)", "(100,)"."""
    return "(" + ", ".join(map(str, shape)) + ("," if len(shape) == 1 else "") + ")"


def shapes(obj: Any, *names: str) -> Group:
    """The shapes of the arrays `names` of `obj` (those that are None are left out)."""
    arrays = [(n, getattr(obj, n)) for n in names]
    return Group([item(n, shape_text(np.shape(a))) for n, a in arrays if a is not None], "arrays")


def plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def status_item(status: str, iterations: int) -> Item:
    """The status in words with the iteration count: "converged after 16 iterations",
    "max_iterations: stopped after 1000 iterations", "diverged in iteration 2"."""
    if status == "converged":
        text = f"converged after {plural(iterations, 'iteration')}"
    elif status == "max_iterations":
        text = f"max_iterations: stopped after {plural(iterations, 'iteration')}"
    elif status == "diverged":
        text = "diverged before the first iteration" if iterations == 0 else f"diverged in iteration {iterations}"
    else:
        text = f"{status} after {plural(iterations, 'iteration')}"
    return said("status", text)


def cost_item(cost: float, status: str) -> Item:
    """The cost; for a diverged run said to be the last finite iterate's (never a solution's), or
    that there is none."""
    if status != "diverged":
        return item("cost", number(cost))
    if math.isfinite(cost):
        return Item("cost", f"{number(cost)} (last finite iterate)", f"cost {number(cost)} (last finite iterate)")
    return Item("cost", "inf (no finite iterate)", "cost inf (no finite iterate)")


def _violations(control: float, state: float) -> Item:
    return Item("largest violation", f"control {number(control, 2)}, state {number(state, 2)}",
                f"largest violation: control {number(control, 2)}, state {number(state, 2)}")


# --- the summaries ----------------------------------------------------------------------------------

def result_summary(r: Result) -> Summary:
    head = [status_item(r.status, r.iterations), cost_item(r.cost, r.status)]
    if math.isfinite(r.mse):
        head.append(item("MSE", number(r.mse, 2)))
    if r.noise == "fresh" and math.isfinite(r.cost_mean):
        head.append(item("expected cost (SA, last half)", f"{number(r.cost_mean)} +- {number(r.cost_std, 2)}"))
    head.append(Item("elapsed", seconds(r.elapsed_s), f"in {seconds(r.elapsed_s)}"))
    run = [setting("variant", r.variant), setting("step_rule", r.step_rule), setting("estimator", r.estimator),
           setting("noise", r.noise), setting("seed", r.seed)]
    if r.model != "cartpole":
        run.insert(0, setting("model", clip(r.model)))
    groups = [Group(head), Group(run, "run")]
    if r.has_bounds:
        groups.append(Group([item("bounds", clip(r.bounds_text(), 2 * MAX_TEXT)),
                             _violations(r.control_violation, r.state_violation)]))
    groups.append(shapes(r, "x_hat", "u"))
    return Summary(type(r).__name__, groups)


def history_summary(h: History) -> Summary:
    n = len(h.cost)
    if n == 0:
        return Summary(type(h).__name__, [Group([said("iterations", "empty: no completed iteration")])])
    last = Item("last steps", f"dx {number(h.dx[-1], 2)}, du {number(h.du[-1], 2)}, dv {number(h.dv[-1], 2)}",
                f"last dx {number(h.dx[-1], 2)}, du {number(h.du[-1], 2)}, dv {number(h.dv[-1], 2)}")
    head = [said("iterations", f"{plural(n, 'completed iteration')}"),
            item("cost", f"{number(h.cost[0])} -> {number(h.cost[-1])}"),
            item("grad_norm", f"{number(h.grad_norm[0], 2)} -> {number(h.grad_norm[-1], 2)}"), last]
    arrays = Group([said("arrays", f"{len(dataclasses.fields(h))} arrays of shape {shape_text((n,))}")])
    return Summary(type(h).__name__, [Group(head), arrays])


def ilqr_summary(r: IlqrResult) -> Summary:
    head = [status_item(r.status, r.iterations), cost_item(r.cost, r.status),
            Item("elapsed", seconds(r.elapsed_s), f"in {seconds(r.elapsed_s)}")]
    groups = [Group(head)]
    if r.control_violation or r.state_violation:
        groups.append(Group([_violations(r.control_violation, r.state_violation)]))
    groups.append(shapes(r, "x", "u", "K"))
    return Summary(type(r).__name__, groups)


def estimate_summary(e: Estimate) -> Summary:
    if e.status == "converged" and e.iterations == 1 and e.dx.size == 0:
        status = said("status", "converged (one filter pass)")
    else:
        status = status_item(e.status, e.iterations)
    return Summary(type(e).__name__, [Group([status, item("MSE", number(e.mse, 2))]),
                                      shapes(e, "x_hat", "x_bar", "y_hat")])


def monte_carlo_summary(mc: MonteCarloResult) -> Summary:
    head = [said("episodes", plural(mc.episodes, "episode"))]
    if math.isfinite(mc.mean):
        how = "95% CI" if mc.ci95_method == "normal" else f"95% CI, {mc.ci95_method}"
        head.append(item("expected cost", f"{number(mc.mean)} [{how} {number(mc.ci95[0])}, {number(mc.ci95[1])}]"))
        head.append(item("std", number(mc.std, 4)))
    else:
        head.append(item("expected cost", f"inf ({mc.nonfinite_rate:.1%} of the episodes blew up)"))
        if math.isfinite(mc.mean_finite):
            head.append(item("mean of the finite ones", number(mc.mean_finite)))
    head.append(item("fall rate", f"{mc.fall_rate:.3g}"))
    head.append(Item("elapsed", seconds(mc.elapsed_s), f"in {seconds(mc.elapsed_s)}"))
    run = [setting("estimator", mc.estimator), setting("seed", mc.seed), setting("threads", mc.threads)]
    if mc.mpc_solves:
        run.append(item("MPC", f"{mc.mpc_solves} re-solves, {mc.mpc_fallbacks} fallbacks"))
    return Summary(type(mc).__name__, [Group(head), Group(run, "run"), shapes(mc, "cost", "x_mean", "u_mean")])


def simulation_summary(s: Simulation) -> Summary:
    noise_free = not np.any(s.w) and not np.any(s.eta)
    head = [item("N", s.u.shape[0]), setting("seed", s.seed)]
    if noise_free:
        head.append(said("noise", "noise-free"))
    return Summary(type(s).__name__, [Group(head), shapes(s, "x", "y", "w", "eta", "u")])


def lqr_summary(g: Lqr) -> Summary:
    dare = (f"DARE converged in {plural(g.iterations, 'iteration')}" if g.converged
            else f"DARE not converged after {plural(g.iterations, 'iteration')}")
    return Summary(type(g).__name__, [Group([said("status", dare), item("N", len(g.K_t))]),
                                      shapes(g, "K", "P", "K_t", "P_t")])


def policy_summary(p: Policy) -> Summary:
    K = np.asarray(p.K)
    constant = bool(np.all(K == K[:1])) if K.size else True
    head = [said("name", clip(p.name)), item("N", p.N), said("gain", "constant gain" if constant else "time-varying gain")]
    return Summary(type(p).__name__, [Group(head), shapes(p, "u_ff", "K", "x_ref")])


def mpc_summary(m: MpcPolicy) -> Summary:
    run = [setting("horizon", m.horizon), setting("solver", m.solver), setting("warm_start", m.warm_start)]
    run += [setting(n, getattr(m, n)) for n in ("max_iter", "eps") if getattr(m, n) is not None]
    return Summary(type(m).__name__, [Group([said("name", clip(m.name))]), Group(run, "settings")])


def mpc_controller_summary(c: MpcController) -> Summary:
    counts = [item("solves", c.solves), item("iterations", c.iterations), item("fallbacks", c.fallbacks)]
    if c.solves:
        counts.append(setting("last_status", c.last_status))
    return Summary(type(c).__name__, [Group([said("name", clip(c.policy.name))]), Group(counts, "counters")])


def problem_summary(p: Problem) -> Summary:
    from .result import describe_bounds

    plant = p.plant()
    model = f"{plant.name} ({p.integrator})" if p.model is None else clip(plant.name)
    head = [said("model", model), item("tau", f"{p.sampling_time:g} s"), item("N", p.N),
            said("sizes", f"nx {plant.nx}, nu {plant.nu}, ny {plant.ny}")]
    R = item("R", shape_text(p.R.shape)) if isinstance(p.R, np.ndarray) else item("R", number(p.R))
    cost = [R, said("S", "S = P (Riccati)") if p.S is None else item("S", shape_text(p.S.shape))]
    s = p.settings
    run = [setting("variant", s.variant), setting("step_rule", s.step_rule), setting("estimator", s.estimator)]
    groups = [Group(head), Group(cost, "cost"), Group(run, "settings")]
    if p.has_bounds:
        groups.append(Group([item("bounds", clip(describe_bounds(plant.name, *p.bounds.values()), 2 * MAX_TEXT))]))
    return Summary(type(p).__name__, groups)


def comparison_summary(c: Comparison) -> Summary:
    names = clip(", ".join(r.name for r in c.rows), 2 * MAX_TEXT)
    head = [said("methods", f"{plural(len(c.rows), 'method')}: {names}"), item("episodes", c.episodes),
            setting("seed", c.seed)]
    if c.bounds != "none":
        head.append(item("bounds", clip(c.bounds, 2 * MAX_TEXT)))
    return Summary(type(c).__name__, [Group(head), Group([said("table", "table() for the numbers")])])


def method_row_summary(r: MethodRow) -> Summary:
    head = [said("name", clip(r.name)), setting("status", r.status), item("noise-free cost", number(r.noise_free_cost)),
            item("expected cost (SA in loop)", number(r.mc.mean)), item("(EKF in loop)", number(r.mc_ekf.mean))]
    return Summary(type(r).__name__, [Group(head)])


def settings_text(s: Settings) -> str:
    """``Settings(...)`` with the fields that differ from the defaults, as keyword arguments (so the
    text is the call that makes it: ``Settings()`` for the defaults), wrapped at `WIDTH` columns."""
    changed = [Item(f.name, repr(getattr(s, f.name)), f"{f.name}={getattr(s, f.name)!r}")
               for f in dataclasses.fields(s) if getattr(s, f.name) != f.default]
    return Summary(type(s).__name__, [Group(changed)]).text()
