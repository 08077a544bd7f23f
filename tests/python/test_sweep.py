"""sasc.sweep: cells, seeds, the Dataset, Dask against local, the store and resuming, the figure, the CLI."""

import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import importlib

import sasc

sweep_module = importlib.import_module("sasc.sweep")  # the module; sasc.sweep is the function

xr = pytest.importorskip("xarray")
distributed = pytest.importorskip("distributed")

GRID = {"m": [0.2, 0.5], "Q_w_scale": [1.0, 1000.0]}
POLICIES = ["sasc", "lqr", "ilqr"]
EPISODES = 200
# Everything but the wall times, which are the only numbers that differ between runs.
NUMBERS = [v for v in sweep_module.VARIABLES if v not in ("solve_s", "mc_s")]


def same_numbers(a, b):
    """Bit for bit: the same values (inf where inf) and coordinates."""
    assert list(a.dims) == list(b.dims)
    for name in a.coords:
        assert np.array_equal(a[name].values, b[name].values), name
    for var in NUMBERS:
        x, y = a[var].values, b[var].values
        if x.dtype.kind == "f":
            assert np.array_equal(x.view(np.int64), y.view(np.int64)), var
        else:
            assert (x == y).all(), var


@pytest.fixture(scope="module")
def local():
    return sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=3)


@pytest.fixture(scope="module")
def cluster():
    # processes=False: the workers are threads of this process (fast to start); the cells still
    # travel as pickled Dask tasks and come back through the scheduler.
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=":0") as c, distributed.Client(c) as client:
        yield client


def test_a_cell_is_its_problem_policy_and_seed(local):
    problem = sasc.Problem.paper()
    point = {"m": 0.5, "Q_w_scale": 1000.0}
    index = 3  # (m = 0.5, Q_w_scale = 1000): the first key varies slowest
    seed = sweep_module.cell_seed(3, index)
    p = problem.replace(m=0.5, Q_w=1000.0 * problem.Q_w)
    assert sweep_module.cell_problem(problem, point) == p
    mc = sasc.monte_carlo(p, sasc.lqr(p).policy(p.N), EPISODES, seed, progress=False)
    cell = local.sel(m=0.5, Q_w_scale=1000.0, policy="lqr")
    assert float(cell.expected_cost) == mc.mean
    assert float(cell.mean_finite) == mc.mean_finite
    assert float(cell.ci95_finite_low) == mc.ci95_finite[0]
    assert float(cell.fall_rate) == mc.fall_rate
    assert float(cell.nonfinite_rate) == mc.nonfinite_rate
    assert float(cell.est_rmse) == float(np.median(mc.est_rmse[mc.finite]))
    il = sasc.ilqr(p)
    assert str(local.solve_status.sel(m=0.5, Q_w_scale=1000.0, policy="ilqr").item()) == il.status


def test_dataset_layout(local):
    assert dict(local.sizes) == {"m": 2, "Q_w_scale": 2, "policy": 3}
    assert list(local.policy.values) == POLICIES
    assert set(local.data_vars) == set(sweep_module.VARIABLES)
    # The noisy corner blows up: the expected cost is +inf there, the finite mean is a number.
    noisy = local.sel(Q_w_scale=1000.0)
    assert np.isinf(noisy.expected_cost.values).all() and (noisy.nonfinite_rate.values > 0).all()
    assert np.isfinite(local.sel(Q_w_scale=1.0).expected_cost.values).all()
    assert not np.isnan(local.mean_finite.values).any()
    assert (local.sel(Q_w_scale=1.0).fall_rate.values == 0).all()
    frame = sasc.sweep_table(local)
    assert len(frame) == 12 and {"m", "Q_w_scale", "policy", "expected_cost"} <= set(frame.columns)


def test_explicit_points():
    points = [{"m": 0.2, "R": 0.1}, {"m": 0.4, "R": 0.5}]
    ds = sasc.sweep(sasc.Problem.paper(), points, ["lqr"], episodes=50, rng=0)
    assert dict(ds.sizes) == {"point": 2, "policy": 1}
    assert list(ds.m.values) == [0.2, 0.4] and list(ds.R.values) == [0.1, 0.5]
    p = sasc.Problem.paper().replace(m=0.4, R=0.5)
    mc = sasc.monte_carlo(p, sasc.lqr(p).policy(p.N), 50, sweep_module.cell_seed(0, 1), progress=False)
    assert float(ds.expected_cost.isel(point=1, policy=0)) == mc.mean


def test_same_seed_same_numbers_other_seed_other_numbers(local):
    again = sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=3, threads=1)
    same_numbers(local, again)  # and the thread count changes nothing
    other = sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=4)
    assert not np.array_equal(local.mean_finite.values, other.mean_finite.values)
    # Seeds differ per cell, and depend on nothing else.
    seeds = {sweep_module.cell_seed(3, i) for i in range(4)}
    assert len(seeds) == 4 and sweep_module.cell_seed(3, 1) == sweep_module.cell_seed(3, 1)


def test_the_policies_of_a_cell_meet_the_same_noise():
    # Common random numbers: the same policy under two names gives the same numbers in every cell.
    same = sasc.sweep(sasc.Problem.paper(), GRID, {"a": "lqr", "b": lambda p: sasc.lqr(p).policy(p.N)},
                      episodes=EPISODES, rng=3)
    np.testing.assert_array_equal(same.mean_finite.sel(policy="a").values, same.mean_finite.sel(policy="b").values)


def test_callable_policy():
    def half_lqr(problem):
        return sasc.Policy.feedback("half", np.zeros(problem.N), 0.5 * sasc.lqr(problem).K)

    ds = sasc.sweep(sasc.Problem.paper(), {"m": [0.3]}, {"lqr": "lqr", "half": half_lqr}, episodes=50, rng=0)
    assert list(ds.policy.values) == ["lqr", "half"]
    assert float(ds.expected_cost.sel(m=0.3, policy="half")) != float(ds.expected_cost.sel(m=0.3, policy="lqr"))
    assert ds.solve_status.sel(m=0.3, policy="half").item() == "converged"


def test_dask_cluster_gives_the_local_numbers(local, cluster):
    on_cluster = sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=3, client=cluster)
    same_numbers(local, on_cluster)


def test_netcdf_round_trip(local, tmp_path):
    path = sasc.save_sweep(local, tmp_path / "sweep.nc")
    back = sasc.load_sweep(path)
    same_numbers(local, back)
    assert back.attrs["episodes"] == EPISODES and back.attrs["rng"] == "3"
    assert sasc.Problem.from_dict(__import__("tomllib").loads(back.attrs["problem"])) == sasc.Problem.paper()
    assert [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")] == []


def test_store_writes_cells_and_a_rerun_reads_them(local, tmp_path, monkeypatch):
    store = tmp_path / "cells"
    first = sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=3, store=store)
    same_numbers(local, first)
    cells = sorted(f for f in os.listdir(store) if f.startswith("cell-"))
    assert len(cells) == 12

    def no_cell(*args, **kwargs):
        raise AssertionError("a stored cell was run again")

    monkeypatch.setattr(sweep_module, "run_cell", no_cell)
    again = sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=3, store=store)
    same_numbers(local, again)
    assert np.array_equal(first.solve_s.values, again.solve_s.values)  # read back, not rerun


def test_rng_none_draws_a_fresh_root_but_resumes_a_store_with_its_own(tmp_path, monkeypatch):
    args = dict(problem=sasc.Problem.paper(), grid={"m": [0.2, 0.4]}, policies=["lqr"], episodes=20)
    a, b = sasc.sweep(**args), sasc.sweep(**args)   # rng=None, no store: two fresh roots
    assert a.attrs["rng"] != b.attrs["rng"] and not np.array_equal(a.expected_cost, b.expected_cost)
    first = sasc.sweep(**args, store=tmp_path / "cells")
    monkeypatch.setattr(sweep_module, "run_cell", lambda *a, **k: pytest.fail("a stored cell was run again"))
    again = sasc.sweep(**args, store=tmp_path / "cells")   # rng=None again: the store's root, read back
    assert again.attrs["rng"] == first.attrs["rng"]
    assert np.array_equal(again.expected_cost, first.expected_cost)
    with pytest.raises(ValueError, match=r"differs in: rng\).*pass rng="):   # an explicit other root is refused
        sasc.sweep(**args, rng=int(first.attrs["rng"]) + 1, store=tmp_path / "cells")


@pytest.mark.parametrize("change, word", [
    (dict(episodes=21), "episodes"),
    (dict(rng=4), "rng"),
    (dict(grid={"m": [0.3]}), "points"),
    (dict(grid={"R": [0.2]}), "fields"),
    (dict(policies=["ilqr"]), "policies"),
    (dict(problem=sasc.Problem.paper().replace(M=0.7)), "problem"),
    (dict(estimator="ekf"), "options"),
])
def test_store_of_another_sweep_is_refused(tmp_path, change, word):
    args = dict(problem=sasc.Problem.paper(), grid={"m": [0.2]}, policies=["lqr"], episodes=20, rng=3, store=tmp_path)
    sasc.sweep(**args)
    with pytest.raises(ValueError, match=f"another sweep .*differs in: {word}"):
        sasc.sweep(**{**args, **change})


def _gain_policy(scale):
    def scaled(problem):   # the same name whatever the scale: the closure value tells them apart
        return sasc.Policy.feedback("scaled", np.zeros(problem.N), scale * sasc.lqr(problem).K)
    return scaled


def test_a_store_tells_callables_of_the_same_name_apart_by_code_and_closure(tmp_path):
    # Issue 22: rerunning with another closure of the same name returned the first one's numbers.
    args = dict(problem=sasc.Problem.paper(), grid={"m": [0.2]}, episodes=20, rng=3, store=tmp_path / "cells")
    first = sasc.sweep(**args, policies={"p": _gain_policy(1.0)})
    again = sasc.sweep(**args, policies={"p": _gain_policy(1.0)})   # an equal closure: resumed
    np.testing.assert_array_equal(first.expected_cost.values, again.expected_cost.values)
    with pytest.raises(ValueError, match="another sweep .*differs in: policies"):
        sasc.sweep(**args, policies={"p": _gain_policy(0.5)})
    other_code = lambda problem: sasc.Policy.feedback("x", np.zeros(problem.N), 2.0 * sasc.lqr(problem).K)  # noqa: E731
    with pytest.raises(ValueError, match="another sweep .*differs in: policies"):
        sasc.sweep(**args, policies={"p": other_code})
    # The true numbers of the other closure differ: what the store would have returned was wrong.
    fresh = sasc.sweep(**{**args, "store": None}, policies={"p": _gain_policy(0.5)})
    assert float(fresh.expected_cost.values.ravel()[0]) != float(first.expected_cost.values.ravel()[0])


def test_a_callable_a_store_cannot_identify_is_refused_with_a_store_only(tmp_path):
    class Builder:
        def __call__(self, problem):
            return sasc.lqr(problem).policy(problem.N)

    args = dict(problem=sasc.Problem.paper(), grid={"m": [0.2]}, episodes=20, rng=3, policies={"b": Builder()})
    sasc.sweep(**args)   # without a store it runs
    with pytest.raises(ValueError, match="'b' .* is a callable a store cannot identify"):
        sasc.sweep(**args, store=tmp_path / "cells")
    lock = __import__("threading").Lock()
    unpicklable = {"u": lambda problem, _lock=lock: sasc.lqr(problem).policy(problem.N)}
    with pytest.raises(ValueError, match="'u' .* cannot be identified: its defaults or closure values cannot be "
                                         "pickled"):
        sasc.sweep(**{**args, "policies": unpicklable}, store=tmp_path / "cells")


def test_a_store_in_use_by_a_running_sweep_is_refused(tmp_path):
    # Issue 22: two different sweeps started together on one store both "succeeded"; neither could
    # resume, and every stored cell was lost. The store is locked while a sweep runs.
    from sasc._io import lock_folder

    store = tmp_path / "cells"
    store.mkdir()
    held = lock_folder(str(store))   # as a sweep running in another process holds it
    assert held is not None
    try:
        with pytest.raises(ValueError, match="is in use by another sweep running now"):
            sasc.sweep(sasc.Problem.paper(), {"m": [0.2]}, ["lqr"], episodes=20, rng=3, store=store)
        assert os.listdir(store) == []
    finally:
        os.close(held)
    sasc.sweep(sasc.Problem.paper(), {"m": [0.2]}, ["lqr"], episodes=20, rng=3, store=store)   # free again


@pytest.mark.parametrize("key, value, message", [
    ("expected_cost", None, "expected_cost must be a number, got None"),
    ("expected_cost", float("nan"), "expected_cost = nan is not a value a sweep writes"),
    ("mean_finite", -5.0, "mean_finite = -5.0 is not a value a sweep writes (>= 0 or inf)"),
    ("fall_rate", 1.5, "fall_rate = 1.5 is not a value a sweep writes (in [0, 1])"),
    ("mc_s", float("inf"), "mc_s = inf is not a value a sweep writes (finite and >= 0)"),
])
def test_a_stored_number_no_sweep_writes_is_refused(tmp_path, key, value, message):
    # Issue 22: null became NaN, and NaN or a negative cost was taken as is.
    args = dict(grid={"m": [0.2]}, policies=["lqr"], episodes=20, rng=0, store=tmp_path)
    sasc.sweep(sasc.Problem.paper(), **args)
    (cell,) = [f for f in os.listdir(tmp_path) if f.startswith("cell-")]
    data = json.loads((tmp_path / cell).read_text())
    data["result"][key] = value
    (tmp_path / cell).write_text(json.dumps(data))
    with pytest.raises(ValueError, match=re.escape(message)):
        sasc.sweep(sasc.Problem.paper(), **args)


def test_a_cell_file_copied_under_another_cells_name_is_refused(tmp_path):
    args = dict(grid={"m": [0.2, 0.4]}, policies=["lqr"], episodes=20, rng=0, store=tmp_path)
    sasc.sweep(sasc.Problem.paper(), **args)
    first, second = sorted(f for f in os.listdir(tmp_path) if f.startswith("cell-"))
    (tmp_path / second).write_text((tmp_path / first).read_text())
    with pytest.raises(ValueError, match="holds cell 0 of policy 'lqr', not cell 1 of 'lqr'"):
        sasc.sweep(sasc.Problem.paper(), **args)


@pytest.mark.parametrize("content", ["[" * 100000, '{"fingerprint": "x", "spec": 3}'])
def test_a_corrupt_store_description_is_a_value_error(tmp_path, content):
    # Issue 22: RecursionError or AttributeError instead of ValueError.
    (tmp_path / "sweep.json").write_text(content)
    with pytest.raises(ValueError, match="is not a sweep's description"):
        sasc.sweep(sasc.Problem.paper(), {"m": [0.2]}, ["lqr"], episodes=20, rng=0, store=tmp_path)


def test_foreign_cell_file_is_refused(tmp_path):
    args = dict(grid={"m": [0.2]}, policies=["lqr"], episodes=20, rng=0, store=tmp_path)
    sasc.sweep(sasc.Problem.paper(), **args)
    (cell,) = [f for f in os.listdir(tmp_path) if f.startswith("cell-")]
    data = json.loads((tmp_path / cell).read_text())
    data["fingerprint"] = "0" * 64
    (tmp_path / cell).write_text(json.dumps(data))
    with pytest.raises(ValueError, match="another sweep"):
        sasc.sweep(sasc.Problem.paper(), **args)


KILLED = textwrap.dedent("""
    import sys, sasc
    sasc.sweep(sasc.Problem.paper(), {"m": [0.1, 0.2, 0.3, 0.5, 0.8, 1.2], "R": [0.05, 0.1]}, ["sasc", "lqr"],
               episodes=20000, rng=7, store=sys.argv[1], threads=1)
""")


def test_a_killed_sweep_resumes_on_a_cluster_to_the_uninterrupted_numbers(tmp_path, cluster):
    store = tmp_path / "cells"
    with subprocess.Popen([sys.executable, "-c", KILLED, str(store)]) as proc:
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                if store.is_dir() and len([f for f in os.listdir(store) if f.startswith("cell-")]) >= 3:
                    break
                time.sleep(0.01)
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == -signal.SIGKILL
    done = [f for f in os.listdir(store) if f.startswith("cell-")]
    assert 3 <= len(done) < 24  # killed mid-run
    grid = {"m": [0.1, 0.2, 0.3, 0.5, 0.8, 1.2], "R": [0.05, 0.1]}
    resumed = sasc.sweep(sasc.Problem.paper(), grid, ["sasc", "lqr"], episodes=20000, rng=7, store=store,
                         client=cluster)
    assert len([f for f in os.listdir(store) if f.startswith("cell-")]) == 24
    whole = sasc.sweep(sasc.Problem.paper(), grid, ["sasc", "lqr"], episodes=20000, rng=7)
    same_numbers(whole, resumed)


def test_a_killed_worker_changes_no_number(tmp_path):
    # Worker processes under nannies: one is killed once the first cell is in; Dask reruns its
    # cells elsewhere (retries) and the numbers are those of the local run.
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=50) as c, distributed.Client(c) as client:
        store = tmp_path / "cells"
        killed = []

        def kill_one():
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and not killed:
                done = [f for f in os.listdir(store) if f.startswith("cell-")] if store.is_dir() else []
                if done:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(len(done))
                time.sleep(0.005)

        pids = list(client.run(os.getpid).values())
        killer = threading.Thread(target=kill_one)
        killer.start()
        try:
            grid = {"m": [0.2, 0.5], "Q_w_scale": [1.0, 1000.0]}
            ds = sasc.sweep(sasc.Problem.paper(), grid, POLICIES, episodes=20000, rng=3, client=client, store=store)
        finally:
            killer.join()
        # The nanny restarts the killed worker; closing while it is starting would wait for timeouts.
        client.wait_for_workers(2, timeout=30)
    assert killed and killed[0] < 12  # mid-run
    assert len([f for f in os.listdir(store) if f.startswith("cell-")]) == 12
    same_numbers(sasc.sweep(sasc.Problem.paper(), grid, POLICIES, episodes=20000, rng=3), ds)


def test_figure_sweep_draws_inf_in_its_own_colour(local):
    from matplotlib.colors import LogNorm

    from sasc.plot import figure_sweep

    fig = figure_sweep(local, x="m", y="Q_w_scale")
    cost_axes = [ax for ax in fig.axes if ax.get_title().endswith("expected cost")]
    assert len(cost_axes) == 3
    for ax in cost_axes:
        finite_mesh, inf_mesh = ax.collections[:2]
        assert isinstance(finite_mesh.norm, LogNorm)
        # y = Q_w_scale rows: the 1000 row blew up, the 1 row did not
        assert np.ma.getmaskarray(inf_mesh.get_array()).reshape(2, 2).tolist() == [[True, True], [False, False]]
        assert np.ma.getmaskarray(finite_mesh.get_array()).reshape(2, 2).tolist() == [[False, False], [True, True]]
        assert ax.get_legend() is not None
    with pytest.raises(ValueError, match="x: 'M' is not a grid dimension"):
        figure_sweep(local, x="M", y="m")
    with pytest.raises(ValueError, match="select: dimension 'Q_w_scale'"):
        figure_sweep(local.expand_dims(R=[0.1]).transpose("R", ...), x="m", y="R")


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(grid={"x0": [1.0]}), ValueError, "'x0' is a matrix or vector"),
    (dict(grid={"mass": [1.0]}), ValueError, "unknown field 'mass'"),
    (dict(grid={"m": []}), ValueError, "'m' has no values"),
    (dict(grid={"m": [0.1, 0.1]}), ValueError, "'m' has repeated values"),
    (dict(grid={"m": 0.1}), TypeError, "'m' must map to a list"),
    (dict(grid={"m": [[0.1]]}), TypeError, "values of 'm' must be numbers"),
    (dict(grid={"m": [-1.0]}), ValueError, "grid point 0 .*m must be > 0"),
    (dict(grid=[{"m": 0.1}, {"R": 0.1}]), ValueError, "point 1 names"),
    (dict(grid="m"), TypeError, "grid must be"),
    (dict(policies=["pid"]), ValueError, "policies must be one of"),
    (dict(policies=[3]), TypeError, "policies: each must be"),
    (dict(policies=[]), ValueError, "at least one policy"),
    (dict(episodes=0), ValueError, "episodes must be >= 1"),
    (dict(episodes=1.5), TypeError, "episodes must be an integer"),
    (dict(episodes=10**9), ValueError, "episodes must be <= "),
    (dict(threads=10**4), ValueError, "threads must be <= "),
    (dict(rng="0"), TypeError, "rng must be"),
    (dict(estimator="kf"), ValueError, "estimator must be one of"),
    (dict(threads=0), ValueError, "threads must be >= 1"),
    (dict(client=object()), TypeError, "client must be a dask.distributed.Client"),
    (dict(scheduler=5), TypeError, "scheduler must be an address"),
])
def test_bad_input(kwargs, error, match):
    args = dict(problem=sasc.Problem.paper(), grid={"m": [0.3]}, policies=["lqr"], episodes=5)
    with pytest.raises(error, match=match):
        sasc.sweep(**{**args, **kwargs})


def test_without_xarray_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match=r"sasc\[distributed\]"):
        sasc.sweep(sasc.Problem.paper(), {"m": [0.3]}, ["lqr"], episodes=5, rng=0)


def test_sweep_command(tmp_path):
    config = tmp_path / "sweep.toml"
    config.write_text(textwrap.dedent("""
        episodes = 50
        seed = 2
        policies = ["lqr", "ilqr"]
        x = "m"
        y = "Q_w_scale"
        [grid]
        m = [0.2, 0.4]
        Q_w_scale = [1.0, 1000.0]
        [problem]
        R = 0.2
    """))
    out = tmp_path / "out"
    code = subprocess.run([sys.executable, "-m", "sasc.cli", "sweep", "--config", str(config), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert code.returncode == 0, code.stderr
    assert {"sweep.nc", "sweep.csv", "sweep.png", "cells"} <= set(os.listdir(out))
    ds = sasc.load_sweep(out / "sweep.nc")
    direct = sasc.sweep(sasc.Problem.paper().replace(R=0.2), {"m": [0.2, 0.4], "Q_w_scale": [1.0, 1000.0]},
                        ["lqr", "ilqr"], episodes=50, rng=2)
    same_numbers(direct, ds)
    bad = tmp_path / "bad.toml"
    bad.write_text("episode = 5\n[grid]\nm = [0.2]\n")
    code = subprocess.run([sys.executable, "-m", "sasc.cli", "sweep", "--config", str(bad), "--out", str(out)],
                          capture_output=True, text=True, timeout=60)
    assert code.returncode == 2 and "unknown key(s): episode" in code.stderr and str(bad) in code.stderr


def test_example_sweep_file_reads():
    here = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "sweep.toml")
    config = sweep_module.read_config(here)
    assert config["x"] == "m" and config["y"] == "Q_w_scale" and config["problem"] == sasc.Problem.paper()
    assert math.prod(len(v) for v in config["grid"].values()) * len(config["policies"]) <= 100


def test_the_same_sweep_twice_on_one_client(local, cluster):
    # Regression: a scattered problem (keyed by its hash) released by the first sweep while the
    # second used it cancelled the second's tasks ("lost dependencies").
    for _ in range(3):
        same_numbers(local, sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=3,
                                       client=cluster))


def test_a_scheduler_address_opens_and_closes_its_own_client(local, cluster):
    def clients(dask_scheduler):
        return len(dask_scheduler.clients)

    before = cluster.run_on_scheduler(clients)
    ds = sasc.sweep(sasc.Problem.paper(), GRID, POLICIES, episodes=EPISODES, rng=3,
                    scheduler=cluster.scheduler.address)
    same_numbers(local, ds)
    assert cluster.run_on_scheduler(clients) == before  # the sweep's client is gone
    assert cluster.submit(int, 7).result() == 7  # and the fixture's still works


def test_interrupting_a_cluster_sweep_cancels_its_futures(tmp_path, cluster, monkeypatch):
    written = []
    real = sweep_module._write_cell

    def write_then_interrupt(*args):
        real(*args)
        written.append(args[2])
        if len(written) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(sweep_module, "_write_cell", write_then_interrupt)
    grid = {"m": [0.1, 0.2, 0.3, 0.5, 0.8, 1.2], "R": [0.05, 0.1]}
    with pytest.raises(KeyboardInterrupt):
        sasc.sweep(sasc.Problem.paper(), grid, ["lqr"], episodes=20000, rng=0, client=cluster, store=tmp_path)
    assert not [k for k in cluster.futures if str(k).startswith("sasc-sweep-")]
    assert len([f for f in os.listdir(tmp_path) if f.startswith("cell-")]) == 2
    assert [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")] == []


INTERRUPTED = textwrap.dedent("""
    import os, sys, sasc
    print("ready", flush=True)
    try:
        sasc.sweep(sasc.Problem.paper(), {"m": [0.1, 0.2, 0.3, 0.5, 0.8, 1.2], "R": [0.05, 0.1, 0.2]}, ["lqr"],
                   episodes=100000, rng=0, store=sys.argv[1], threads=1)
    except KeyboardInterrupt:
        print("interrupted", len([f for f in os.listdir(sys.argv[1]) if f.startswith("cell-")]))
""")


def test_ctrl_c_stops_a_local_sweep_and_keeps_the_finished_cells(tmp_path):
    from conftest import signal_when_ready

    # Ctrl-C once the first cell is on disk (each takes about a second): some done, most not.
    def some_cell_written():
        return any(f.startswith("cell-") for f in os.listdir(tmp_path))

    code, seconds, out, err = signal_when_ready([sys.executable, "-c", INTERRUPTED, str(tmp_path)],
                                                until=some_cell_written, timeout=60)
    assert code == 0, err
    word, count = out.split()
    assert word == "interrupted" and 0 < int(count) < 18
    assert len([f for f in os.listdir(tmp_path) if f.startswith("cell-")]) == int(count)
    assert [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")] == []


def test_without_dask_a_sweep_runs_here_and_a_cluster_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.setitem(sys.modules, "dask", None)
    ds = sasc.sweep(sasc.Problem.paper(), {"m": [0.3]}, ["lqr"], episodes=20, rng=0)
    assert np.isfinite(ds.expected_cost.values).all()
    with pytest.raises(ImportError, match=r"dask.distributed: pip install 'sasc\[distributed\]'"):
        sasc.sweep(sasc.Problem.paper(), {"m": [0.3]}, ["lqr"], episodes=20, rng=0, scheduler="tcp://127.0.0.1:1")


def test_import_sasc_needs_neither_dask_nor_xarray():
    code = ("import sys\nfor m in ('xarray', 'dask', 'distributed', 'pandas'): sys.modules[m] = None\n"
            "import sasc, sasc.plot, sasc.cli\nprint(sasc.solve(sasc.Problem.paper(), rng=0).status)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "converged", out.stderr


def test_zarr_without_zarr_names_the_package(local, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "zarr", None)
    with pytest.raises(ImportError, match="needs the zarr package"):
        sasc.save_sweep(local, tmp_path / "sweep.zarr")
    assert not (tmp_path / "sweep.zarr").exists()
