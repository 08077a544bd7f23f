"""Robustness maps: the expected cost of each policy over a grid of problem parameters.

One cell of a sweep is (grid point, policy): build the point's problem (`problem.replace(**point)`),
solve for the policy, run its Monte Carlo (`sasc.monte_carlo`, in the C++ core with the GIL
released). With ``client=None`` the cells run here, one after another, each Monte Carlo on all
cores; with a `dask.distributed.Client` (or ``scheduler=`` an address) each cell is one Dask task.
Locally, one cell at a time on all threads rather than a pool of one-thread cells: the Monte Carlo
already runs 1.8 times as fast on two cores, and only the main thread sees Ctrl-C (a computation in
another thread runs to its end), so the sequential loop stops within 0.1 s and a pool would not.
The progress bar is tqdm in both cases: Dask's text progress bar blocks its caller until every
future is done, and the loop here must write each cell to the store as it arrives.

A cell's numbers depend only on (rng, cell index, policy): its seed is drawn from
``numpy.random.SeedSequence(rng, spawn_key=(cell index,))``, the same for every policy of the cell
(common random numbers, as in `sasc compare`: the policies of a cell meet the same noise draws, so
their differences are the policies', not the noise's), and the Monte Carlo
is identical for any thread count, so the worker, the order of completion and the number of
workers change nothing (tests compare a 2-worker LocalCluster with the local run bit for bit).

With ``store=`` a folder, each finished cell is written as it completes (``cell-<index>-<policy>.json``,
atomically) beside ``sweep.json`` (what the sweep is); a rerun skips the cells already there, after
checking that the folder belongs to the same sweep.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import itertools
import json
import math
import numbers
import os
import sys
import time
import zlib
from typing import Any, Callable, Iterator

import numpy as np

from ._rng import seed_from
from .monte_carlo import _DEFAULTS as _MC_DEFAULTS
from .monte_carlo import _core_settings, monte_carlo
from .policy import Policy, lqr
from .problem import ARRAY_FIELDS, Problem, Settings, _check_bool, _check_choice, _check_real
from .solvers import ilqr, solve

#: The policies named by a string: how each is solved from a cell's problem.
POLICIES = ("sasc", "lqr", "ilqr")
#: Grid keys that scale one of the base problem's covariance matrices instead of naming a field.
SCALES = {"Q_w_scale": "Q_w", "R_eta_scale": "R_eta", "M0_scale": "M0"}
#: The variables of a sweep's Dataset, one value per (grid point, policy).
VARIABLES = ("expected_cost", "std", "mean_finite", "std_finite", "ci95_finite_low", "ci95_finite_high",
             "fall_rate", "nonfinite_rate", "est_rmse", "solve_status", "solve_s", "mc_s")
_FORMAT = 1
_EXTRA = "pip install 'sasc[distributed]'"


def _xarray() -> Any:
    try:
        import xarray
    except ImportError as exc:
        raise ImportError(f"sasc.sweep returns an xarray.Dataset and needs xarray: {_EXTRA}") from exc
    return xarray


# --- the grid ---------------------------------------------------------------------------------

def _check_key(key: Any) -> str:
    if not isinstance(key, str):
        raise TypeError(f"grid: field names must be strings, got {type(key).__name__}")
    own = {f.name for f in dataclasses.fields(Problem)} - {"settings", "model"}
    settings = {f.name for f in dataclasses.fields(Settings)}
    if key in ARRAY_FIELDS:
        raise ValueError(f"grid: {key!r} is a matrix or vector; sweep a scalar field or one of "
                         f"{', '.join(sorted(SCALES))} (which scale the base problem's matrix)")
    if key not in own | settings | set(SCALES):
        raise ValueError(f"grid: unknown field {key!r} (a Problem or Settings field, or one of "
                         f"{', '.join(sorted(SCALES))})")
    return key


def _check_value(key: str, value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, str):
        return value
    raise TypeError(f"grid: values of {key!r} must be numbers or strings, got {type(value).__name__}")


def _points(grid: Any) -> tuple[list[str], list[dict[str, Any]], dict[str, list[Any]] | None]:
    """(field names, points in cell order, the axes of a Cartesian grid or None for explicit points)."""
    names: list[str] | None  # for mypy: None in the points branch until its first point
    if isinstance(grid, dict):
        if not grid:
            raise ValueError("grid must name at least one field")
        axes: dict[str, list[Any]] = {}
        for key, values in grid.items():
            key = _check_key(key)
            if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
                raise TypeError(f"grid: {key!r} must map to a list of values, got {type(values).__name__}")
            values = [_check_value(key, v) for v in values]
            if not values:
                raise ValueError(f"grid: {key!r} has no values")
            if len(set(map(repr, values))) != len(values):
                raise ValueError(f"grid: {key!r} has repeated values")
            axes[key] = values
        names = list(axes)
        points = [dict(zip(names, combo)) for combo in itertools.product(*axes.values())]
        return names, points, axes
    if isinstance(grid, (list, tuple)):
        if not grid:
            raise ValueError("grid must hold at least one point")
        names = None
        points = []
        for i, point in enumerate(grid):
            if not isinstance(point, dict):
                raise TypeError(f"grid: point {i} must be a dict of field values, got {type(point).__name__}")
            keys = [_check_key(k) for k in point]
            if names is None:
                names = keys
            elif set(keys) != set(names):
                raise ValueError(f"grid: point {i} names {sorted(keys)}, point 0 names {sorted(names)}")
            points.append({k: _check_value(k, point[k]) for k in names})
        if not names:
            raise ValueError("grid: points must name at least one field")
        return names, points, None
    raise TypeError(f"grid must be a dict of value lists or a list of points (dicts), got {type(grid).__name__}")


def cell_problem(problem: Problem, point: dict[str, Any]) -> Problem:
    """The problem of one grid point: `problem.replace(**point)`, with the *_scale keys multiplying
    the base problem's matrix (``Q_w_scale=10`` is ``Q_w = 10 * problem.Q_w``)."""
    changes = dict(point)
    for key, name in SCALES.items():
        if key in changes:
            scale = _check_real(key, changes.pop(key), positive=True)
            changes[name] = scale * getattr(problem, name)
    return problem.replace(**changes)


# --- policies ---------------------------------------------------------------------------------

def _policies(policies: Any) -> list[tuple[str, Any]]:
    if isinstance(policies, (str, bytes)) or callable(policies):
        policies = [policies]
    if isinstance(policies, dict):
        items = list(policies.items())
    elif isinstance(policies, (list, tuple)):
        items = [(p if isinstance(p, str) else getattr(p, "__name__", None), p) for p in policies]
    else:
        raise TypeError(f"policies must be a list of names ({', '.join(POLICIES)}) or callables, or a dict of them, "
                        f"got {type(policies).__name__}")
    if not items:
        raise ValueError("policies must name at least one policy")
    out = []
    for name, how in items:
        if isinstance(how, str):
            _check_choice("policies", how, POLICIES)
        elif not callable(how):
            raise TypeError(f"policies: each must be one of {', '.join(POLICIES)} or a callable that builds a Policy "
                            f"from a problem, got {type(how).__name__}")
        if not isinstance(name, str) or not name:
            raise TypeError("policies: a callable without a __name__ needs a name: pass a dict {name: callable}")
        out.append((name, how))
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise ValueError(f"policies: repeated name(s) {sorted({n for n in names if names.count(n) > 1})}")
    return out


def _build(how: Any, problem: Problem, seed: int) -> tuple[Policy, str]:
    """(policy, solve status) of one cell."""
    if how == "sasc":
        result = solve(problem, rng=seed)
        return result.policy(), result.status
    if how == "lqr":
        gains = lqr(problem)
        return gains.policy(problem.N), "converged" if gains.converged else "max_iterations"
    if how == "ilqr":
        nominal = ilqr(problem)
        return nominal.policy(), nominal.status
    made = how(problem)
    status = str(getattr(made, "status", "converged"))
    if not isinstance(made, Policy):
        make = getattr(made, "policy", None)
        made = make() if callable(make) else made
    if not isinstance(made, Policy):
        raise TypeError(f"a policy callable must return a sasc.Policy or something with .policy(), got "
                        f"{type(made).__name__}")
    return made, status


def cell_seed(rng: int, index: int) -> int:
    """The 64-bit seed of cell `index`, from (rng, index) only; every policy of the cell uses it
    (common random numbers across policies)."""
    seq = np.random.SeedSequence(rng, spawn_key=(index,))
    return int(seq.generate_state(1, dtype=np.uint64)[0])


def run_cell(problem: Problem, point: dict[str, Any], how: Any, episodes: int, seed: int,
             options: dict[str, Any]) -> dict[str, Any]:
    """One cell, as one task: solve for the policy on the point's problem, then its Monte Carlo.

    Returns plain Python numbers and strings (JSON-ready; +inf stays +inf).
    """
    p = cell_problem(problem, point)
    t = time.perf_counter()
    policy, status = _build(how, p, seed)
    solve_s = time.perf_counter() - t
    mc = monte_carlo(p, policy, episodes, seed, progress=False, **options)
    ok = mc.est_rmse[mc.finite]
    return {"expected_cost": mc.mean, "std": mc.std, "mean_finite": mc.mean_finite, "std_finite": mc.std_finite,
            "ci95_finite_low": mc.ci95_finite[0], "ci95_finite_high": mc.ci95_finite[1],
            "fall_rate": mc.fall_rate, "nonfinite_rate": mc.nonfinite_rate,
            "est_rmse": float(np.median(ok)) if ok.size else math.inf, "solve_status": status,
            "solve_s": solve_s, "mc_s": mc.elapsed_s}


# --- the store --------------------------------------------------------------------------------

def _code_digest(code: Any, h: Any) -> None:
    """Feed a code object into the hash: its bytecode, names and constants (nested code too)."""
    h.update(code.co_code)
    h.update(repr((code.co_names, code.co_varnames, code.co_freevars, code.co_argcount)).encode())
    for c in code.co_consts:
        if hasattr(c, "co_code"):
            _code_digest(c, h)
        elif isinstance(c, frozenset):  # `x in {"a", "b"}`: its order varies with the hash seed
            h.update(repr(sorted(map(repr, c))).encode())
        else:
            h.update(repr(c).encode())


def _label(how: Any) -> str:
    """A callable's module.qualname."""
    return f"{getattr(how, '__module__', '?')}.{getattr(how, '__qualname__', '?')}"


def _callable_identity(name: str, how: Any) -> str:
    """What a store knows a callable policy by: its name and a digest of its code, defaults and
    closure values (pickled). A callable whose code or closure cannot be read that way cannot be
    identified, and a store cannot tell it from another of the same name: ValueError."""
    import pickle

    label = _label(how)
    func = getattr(how, "__func__", how)  # a bound method: its function (the instance is not identified)
    code = getattr(func, "__code__", None)
    if code is None or hasattr(how, "__self__"):
        raise ValueError(f"store: the policy {name!r} ({label}) is a callable a store cannot identify (only plain "
                         f"functions and lambdas are, by their code and closure values); run the sweep without a "
                         f"store, or pass a function")
    h = hashlib.sha256()
    _code_digest(code, h)
    try:
        h.update(pickle.dumps((func.__defaults__, func.__kwdefaults__,
                               [c.cell_contents for c in (func.__closure__ or ())]), protocol=4))
    except Exception as exc:  # noqa: BLE001 - pickle raises many types for what it cannot pickle
        raise ValueError(f"store: the policy {name!r} ({label}) cannot be identified: its defaults or closure "
                         f"values cannot be pickled ({type(exc).__name__}: {exc}); run the sweep without a store, "
                         f"or give the function those values another way") from None
    return f"{label} code+closure sha256 {h.hexdigest()[:16]}"


def _spec(problem: Problem, names: list[str], points: list[dict[str, Any]], policies: list[tuple[str, Any]],
          episodes: int, seed: int, options: dict[str, Any], identify: bool = False) -> dict[str, Any]:
    def describe(name: str, how: Any) -> str:
        if isinstance(how, str):
            return how
        return _callable_identity(name, how) if identify else _label(how)

    return {"format": _FORMAT, "problem": problem.to_dict(), "fields": names, "points": points,
            "policies": [[n, describe(n, h)] for n, h in policies], "episodes": episodes, "rng": str(seed),
            "options": {k: v for k, v in options.items() if k != "threads"}}


def _fingerprint(spec: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode("utf-8")).hexdigest()


def _cell_name(index: int, policy: str) -> str:
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in policy)
    return f"cell-{index:06d}-{safe}-{zlib.crc32(policy.encode('utf-8')):08x}.json"


@contextlib.contextmanager
def _locked_store(folder: str | None) -> Iterator[None]:
    """The store folder, created if need be and locked while the sweep runs (nothing without a
    store): two sweeps started together on one store each wrote their own description and cells
    into it, and then neither could resume."""
    if folder is None:
        yield
        return
    from ._io import lock_folder

    if os.path.exists(folder) and not os.path.isdir(folder):
        raise ValueError(f"store: {folder} exists and is not a folder")
    os.makedirs(folder, exist_ok=True)
    lock = lock_folder(folder)
    if lock is None:
        raise ValueError(f"store: {folder} is in use by another sweep running now; wait for it to end or use "
                         f"another folder")
    try:
        yield
    finally:
        os.close(lock)


def _open_store(store: str, spec: dict[str, Any], fingerprint: str) -> None:
    """Check the description of the sweep the (created, locked) store holds, or write it."""
    from ._io import atomic_write_text

    head = os.path.join(store, "sweep.json")
    if os.path.exists(head):
        try:
            with open(head, encoding="utf-8") as fh:
                old = json.load(fh)
        except (OSError, ValueError, RecursionError) as exc:
            raise ValueError(f"store: {head} is not a sweep's description ({type(exc).__name__}: {exc})") from None
        if not isinstance(old, dict) or not isinstance(old.get("spec", {}), dict):
            raise ValueError(f"store: {head} is not a sweep's description (not a JSON object with a 'spec' object)")
        if old.get("fingerprint") != fingerprint:
            differs = [k for k in spec if old.get("spec", {}).get(k) != spec[k]]
            resume = ""
            if differs == ["rng"]:  # e.g. a Generator on the rerun
                resume = f"; to resume it pass rng={old.get('spec', {}).get('rng')}, its root seed"
            raise ValueError(f"store: {store} holds another sweep (it differs in: {', '.join(differs) or 'format'}); "
                             f"use another folder or remove it{resume}")
    else:
        atomic_write_text(head, json.dumps({"fingerprint": fingerprint, "spec": spec}, indent=1) + "\n")


def _stored_seed(store: str) -> int | None:
    """The root seed of the sweep `store` holds, or None when it holds none (yet) or cannot be read
    (then `_open_store` says what is wrong with it)."""
    try:
        with open(os.path.join(store, "sweep.json"), encoding="utf-8") as fh:
            seed = json.load(fh)["spec"]["rng"]
        return int(seed)
    except (OSError, ValueError, KeyError, TypeError, RecursionError):
        return None


#: What each stored number may be (run_cell's values): costs and their spread are >= 0 or +inf (an
#: episode blew up), the interval's ends real or +inf, rates in [0, 1], times finite and >= 0.
_CELL_RANGES = {"expected_cost": "cost", "std": "cost", "mean_finite": "cost", "std_finite": "cost",
                "ci95_finite_low": "end", "ci95_finite_high": "end", "fall_rate": "rate", "nonfinite_rate": "rate",
                "est_rmse": "cost", "solve_s": "time", "mc_s": "time"}


def _check_cell_result(path: str, result: dict[str, Any]) -> None:
    for key, kind in _CELL_RANGES.items():
        v = result[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"store: {path}: {key} must be a number, got {v!r}; the cell file is damaged")
        ok = {"cost": v >= 0.0, "end": v == v and v != -math.inf, "rate": 0.0 <= v <= 1.0,
              "time": 0.0 <= v < math.inf}[kind]
        if not ok:
            expected = {"cost": ">= 0 or inf", "end": "real or inf", "rate": "in [0, 1]", "time": "finite and >= 0"}
            raise ValueError(f"store: {path}: {key} = {v!r} is not a value a sweep writes ({expected[kind]}); "
                             f"the cell file is damaged")
    if not isinstance(result["solve_status"], str):
        raise ValueError(f"store: {path}: solve_status must be a string, got {result['solve_status']!r}")


def _read_cell(path: str, fingerprint: str, index: int, policy: str) -> dict[str, Any] | None:
    """The stored result of cell (index, policy), None when it is not stored yet. A file that is
    not a cell of this sweep, or of another cell (copied under this one's name), or whose numbers a
    sweep cannot have written (null, NaN, a negative cost), is a ValueError naming it."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        return None
    except (OSError, ValueError, RecursionError) as exc:
        raise ValueError(f"store: {path} is not a sweep cell ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict) or data.get("fingerprint") != fingerprint or not isinstance(
            data.get("result"), dict) or set(data["result"]) != set(VARIABLES):
        raise ValueError(f"store: {path} belongs to another sweep or is not a sweep cell")
    if data.get("index") != index or data.get("policy") != policy:
        raise ValueError(f"store: {path} holds cell {data.get('index')!r} of policy {data.get('policy')!r}, not cell "
                         f"{index} of {policy!r}: a cell file under another cell's name")
    _check_cell_result(path, data["result"])
    return data["result"]


def _write_cell(path: str, fingerprint: str, index: int, policy: str, result: dict[str, Any]) -> None:
    from ._io import atomic_write_text

    atomic_write_text(path, json.dumps({"fingerprint": fingerprint, "index": index, "policy": policy,
                                        "result": result}) + "\n")


# --- the sweep --------------------------------------------------------------------------------

def _bar(total: int, initial: int, enabled: bool | None) -> Any:
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="cell", leave=False)


def sweep(problem: Problem, grid: Any, policies: Any = POLICIES, *, episodes: int = 1000,
          rng: int | np.random.Generator | None = None, client: Any = None, scheduler: str | None = None,
          store: str | os.PathLike[str] | None = None, threads: int | None = None,
          estimator: str = _MC_DEFAULTS.estimator, random_x0: bool = _MC_DEFAULTS.random_x0,
          fall_limit: float = _MC_DEFAULTS.fall_limit, progress: bool | None = None) -> Any:
    """Evaluate `policies` by Monte Carlo at every point of `grid`; returns an `xarray.Dataset`.

    Parameters
    ----------
    problem : Problem
        The base problem; each point changes the fields it names.
    grid : dict of lists, or list of dicts
        ``{"m": [0.2, 0.3], "Q_w_scale": [1, 10]}``: the Cartesian product (the first key varies
        slowest), dimensions named by the keys. Or explicit points ``[{"m": 0.2, "R": 0.1}, ...]``:
        dimension ``point``, the fields as coordinates along it. Keys are Problem or Settings
        fields with scalar values, or ``Q_w_scale``, ``R_eta_scale``, ``M0_scale`` (factors on
        the base problem's matrix).
    policies : names or callables, or a dict {name: name or callable}
        "sasc" (`solve` with the cell's seed, then `.policy()`), "lqr", "ilqr", or a callable taking
        the cell's problem and returning a Policy (or anything with `.policy()`, and optionally a
        `status`). Callables must be picklable to run on a cluster.
    episodes : int
        Monte Carlo episodes per cell.
    rng : int, numpy.random.Generator or None
        Root seed. None: fresh entropy from the OS (SPEC 7); an int: that seed; a Generator: one
        draw from it. Every policy of cell i uses `cell_seed(seed, i)` for the solve and the
        episodes, and the Dataset's ``rng`` attribute is the root seed used. None with a `store`
        that already holds a sweep takes that sweep's root seed, so a rerun resumes it; otherwise
        None and a Generator give a new root each call.
    client : dask.distributed.Client, optional
        Run each cell as a Dask task on this client's cluster. ``scheduler=`` an address instead
        opens (and closes) a client for the sweep. Default: here, cells one after another.
    store : folder, optional
        Write each cell as it finishes; a rerun with the same arguments reads those and runs the
        rest. A folder of another sweep is a ValueError.
    threads : int, optional
        Monte Carlo threads per cell (default: all cores locally, 1 per task on a cluster, where
        the worker's threads run cells side by side). The numbers do not depend on it.
    estimator, random_x0, fall_limit :
        As in `monte_carlo`.
    progress : bool, optional
        A progress bar over cells (default: when stderr is a terminal).

    Returns
    -------
    xarray.Dataset
        Variables `VARIABLES` over the grid's dimensions and ``policy``: expected_cost (eq. 25,
        `MonteCarloResult.mean`, +inf once an episode blew up), std, mean_finite, std_finite and
        ci95_finite_low/high (over finite episodes), fall_rate, nonfinite_rate, est_rmse (median
        over finite episodes), solve_status (str), solve_s and mc_s (wall time of the solve and of
        the Monte Carlo, seconds: the only numbers that differ between runs). Attributes: the
        problem as TOML, episodes, rng, estimator, random_x0, fall_limit.

    Raises
    ------
    ImportError
        xarray is not installed (or dask, for `scheduler=`): ``pip install 'sasc[distributed]'``.
    ValueError, TypeError
        Bad input, naming the parameter; a store of another sweep.
    KeyboardInterrupt
        Ctrl-C: the running cell stops (locally) or the futures are cancelled (cluster); cells
        already written to `store` stay.
    """
    xr = _xarray()
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a sasc.Problem, got {type(problem).__name__}")
    names, points, axes = _points(grid)
    pols = _policies(policies)
    # The Monte Carlo arguments are checked here, before any cell runs, by the check each cell's run makes.
    checked = _core_settings(episodes, threads=1 if threads is None else threads, estimator=estimator,
                             random_x0=random_x0, noise=True, fall_limit=fall_limit)
    episodes = checked.episodes
    folder = None if store is None else os.fspath(store)
    stored = None if rng is not None or folder is None else _stored_seed(folder)
    seed = seed_from(rng) if stored is None else stored  # None resumes a store with the store's own root seed
    options = {"estimator": checked.estimator, "random_x0": checked.random_x0, "fall_limit": checked.fall_limit}
    if threads is not None:
        options["threads"] = checked.threads
    if progress is not None:
        progress = _check_bool("progress", progress)
    if client is not None and scheduler is not None:
        raise ValueError("pass client or scheduler, not both")
    if scheduler is not None and not isinstance(scheduler, str):
        raise TypeError(f"scheduler must be an address string, got {type(scheduler).__name__}")
    for i, point in enumerate(points):  # every point's problem is valid before any cell runs
        try:
            cell_problem(problem, point)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"grid point {i} {point}: {exc}") from None

    spec = _spec(problem, names, points, pols, episodes, seed, options, identify=folder is not None)
    fingerprint = _fingerprint(spec)
    cells = [(i, name, how) for i in range(len(points)) for name, how in pols]
    results: dict[tuple[int, str], dict[str, Any]] = {}
    with _locked_store(folder):
        if folder is not None:
            _open_store(folder, spec, fingerprint)
            for i, name, _ in cells:
                done = _read_cell(os.path.join(folder, _cell_name(i, name)), fingerprint, i, name)
                if done is not None:
                    results[(i, name)] = done
        todo = [c for c in cells if (c[0], c[1]) not in results]

        def finished(i: int, name: str, result: dict[str, Any]) -> None:
            results[(i, name)] = result
            if folder is not None:
                _write_cell(os.path.join(folder, _cell_name(i, name)), fingerprint, i, name, result)

        bar = _bar(len(cells), len(cells) - len(todo), progress)
        try:
            if client is None and scheduler is None:
                for i, name, how in todo:
                    finished(i, name, run_cell(problem, points[i], how, episodes, cell_seed(seed, i), options))
                    if bar is not None:
                        bar.update(1)
            else:
                _run_dask(client, scheduler, problem, points, todo, episodes, seed, options, fingerprint, finished, bar)
        finally:
            if bar is not None:
                bar.close()
        return _dataset(xr, problem, names, points, axes, [n for n, _ in pols], results, episodes, seed, options)


def _run_dask(client: Any, scheduler: str | None, problem: Problem, points: list[dict[str, Any]],
              todo: list[tuple[int, str, Any]], episodes: int, seed: int, options: dict[str, Any], fingerprint: str,
              finished: Callable[[int, str, dict[str, Any]], None], bar: Any) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise ImportError(f"running a sweep on a cluster needs dask.distributed: {_EXTRA}") from exc
    own = None
    if client is None:
        own = client = Client(scheduler)
    elif not isinstance(client, Client):
        raise TypeError(f"client must be a dask.distributed.Client, got {type(client).__name__}")
    task_options = dict(options)
    task_options.setdefault("threads", 1)  # each worker thread runs one cell
    futures = []
    try:
        # The problem travels with each task (a few hundred bytes). Not scattered: scatter keys are
        # hashes of the data, so a second sweep of the same problem on this client could find its
        # scattered copy released by the first ("lost dependencies").
        where = {}
        for i, name, how in todo:
            f = client.submit(run_cell, problem, points[i], how, episodes, cell_seed(seed, i), task_options,
                              key=f"sasc-sweep-{fingerprint[:12]}-{i}-{zlib.crc32(name.encode('utf-8')):08x}",
                              pure=False, retries=2)
            where[f.key] = (i, name)
            futures.append(f)
        for f in as_completed(futures):
            i, name = where[f.key]
            finished(i, name, f.result())
            f.release()
            if bar is not None:
                bar.update(1)
    except BaseException:
        if futures:
            client.cancel(futures)
        raise
    finally:
        if own is not None:
            own.close()


def _dataset(xr: Any, problem: Problem, names: list[str], points: list[dict[str, Any]],
             axes: dict[str, list[Any]] | None, policy_names: list[str],
             results: dict[tuple[int, str], dict[str, Any]], episodes: int, seed: int, options: dict[str, Any]) -> Any:
    from .problem import _dump_toml

    if axes is not None:
        dims = tuple(names) + ("policy",)
        shape = tuple(len(v) for v in axes.values()) + (len(policy_names),)
        coords: dict[str, Any] = {k: v for k, v in axes.items()}
    else:
        dims = ("point", "policy")
        shape = (len(points), len(policy_names))
        coords = {"point": np.arange(len(points))}
        coords.update({k: ("point", [p[k] for p in points]) for k in names})
    coords["policy"] = policy_names
    data = {}
    for var in VARIABLES:
        text = var == "solve_status"
        arr = np.empty(shape, dtype=object if text else float)
        for i in range(len(points)):
            where = np.unravel_index(i, shape[:-1])
            for j, name in enumerate(policy_names):
                arr[where + (j,)] = results[(i, name)][var]
        data[var] = (dims, arr.astype(str) if text else arr)
    attrs = {"problem": _dump_toml(problem.to_dict()), "episodes": episodes, "rng": str(seed),
             "estimator": options["estimator"], "random_x0": int(options["random_x0"]),
             "fall_limit": options["fall_limit"], "sasc_sweep_format": _FORMAT}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def save(ds: Any, path: str | os.PathLike[str]) -> str:
    """Write a sweep's Dataset: ``*.zarr`` as Zarr (needs zarr), anything else as NetCDF 3 with
    xarray's scipy engine (no C library), atomically. Returns the path."""
    from ._io import atomic_write

    path = os.fspath(path)
    if path.endswith(".zarr"):
        try:
            import zarr  # noqa: F401
        except ImportError as exc:
            raise ImportError(f"{path}: writing Zarr needs the zarr package (pip install zarr); any other name is "
                              "written as NetCDF") from exc
        ds.to_zarr(path, mode="w")  # a folder of chunks: not atomic as a whole
        return path
    atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="scipy"))
    return path


def load(path: str | os.PathLike[str]) -> Any:
    """Read a Dataset written by `save` (into memory; the file is closed)."""
    xr = _xarray()
    path = os.fspath(path)
    if path.endswith(".zarr"):
        return xr.open_zarr(path).load()
    with xr.open_dataset(path, engine="scipy") as ds:
        return ds.load()


def table(ds: Any) -> Any:
    """A pandas DataFrame with one row per (grid point, policy) and one column per variable."""
    return ds.to_dataframe().reset_index()


#: The keys of a sweep file (`sasc sweep --config`), with [grid] and [problem] as tables.
CONFIG_KEYS = ("episodes", "seed", "policies", "x", "y", "estimator", "random_x0", "fall_limit", "preset", "grid",
               "problem")


def read_config(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a sweep file (see examples/sweep.toml) into `sweep`'s keyword arguments plus the
    figure's ``x`` and ``y`` (None when absent). Unknown keys, wrong types and bad values are a
    ValueError naming the key and the file."""
    from .problem import PRESETS, read_toml

    path = os.fspath(path)
    data = read_toml(path)
    unknown = set(data) - set(CONFIG_KEYS)
    if unknown:
        raise ValueError(f"{path}: unknown key(s): {', '.join(sorted(unknown))}")
    if "grid" not in data:
        raise ValueError(f"{path}: no [grid] table")
    preset = data.get("preset", "paper")
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ValueError(f"{path}: preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    base = PRESETS[preset]().to_dict()
    table_ = data.get("problem", {})
    if not isinstance(table_, dict):
        raise ValueError(f"{path}: key 'problem' must be a table")
    base.update({k: v for k, v in table_.items() if k != "settings"})
    if "settings" in table_:
        if not isinstance(table_["settings"], dict):
            raise ValueError(f"{path}: key 'problem.settings' must be a table")
        base["settings"] = {**base["settings"], **table_["settings"]}
    if "S" not in table_ and preset == "paper":
        base.pop("S", None)
    out: dict[str, Any] = {"problem": Problem.from_dict(base, source=f"{path} [problem]")}
    for key in ("x", "y"):
        value = data.get(key)
        if value is not None and (not isinstance(value, str) or value not in data["grid"]):
            raise ValueError(f"{path}: {key} must name a field of [grid], got {value!r}")
        out[key] = value
    out["grid"] = data["grid"]
    if "policies" in data:
        out["policies"] = data["policies"]
    out["rng"] = data.get("seed", 0)  # a file without a seed means seed 0, as `sasc run --seed` does
    for key in ("episodes", "estimator", "random_x0", "fall_limit"):
        if key in data:
            out[key] = data[key]
    try:  # the same checks as sweep's, now, with the file's name
        _points(out["grid"])
        _policies(out.get("policies", POLICIES))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    return out
