"""Files: atomic writes that respect what the path names (symlink, FIFO, device, permissions),
`Result.load` that checks what it reads, and configuration files nested too deeply."""

import dataclasses
import json
import math
import os
import select
import stat
import struct
import threading
import time

import numpy as np
import pytest

import sasc
from sasc._io import atomic_write, atomic_write_text


def temporaries(*folders):
    return [p for folder in folders for p in os.listdir(folder) if p.startswith(".tmp-")]


# --- atomic_write: what the path names ------------------------------------------------------------


def test_a_symlink_stays_a_link_and_its_target_is_replaced(tmp_path):
    real, links = tmp_path / "real", tmp_path / "links"
    real.mkdir()
    links.mkdir()
    (real / "p.toml").write_text("old")
    link = links / "p.toml"
    link.symlink_to(os.path.join("..", "real", "p.toml"))
    sasc.Problem.paper().to_toml(link)
    assert link.is_symlink() and os.readlink(link) == os.path.join("..", "real", "p.toml")
    assert sasc.Problem.from_toml(real / "p.toml") == sasc.Problem.paper()
    result = sasc.solve(sasc.Problem.paper(), max_iter=2, rng=0)
    (links / "r.npz").symlink_to(real / "r.npz")  # dangling: the target is created, the link kept
    result.save(links / "r.npz")
    assert (links / "r.npz").is_symlink() and (real / "r.npz").is_file()
    np.testing.assert_array_equal(sasc.Result.load(real / "r.npz").u, result.u)
    assert temporaries(real, links) == []


def test_a_symlink_to_a_symlink_is_followed_to_the_end(tmp_path):
    (tmp_path / "target.txt").write_text("old")
    (tmp_path / "b").symlink_to("target.txt")
    (tmp_path / "a").symlink_to("b")
    atomic_write_text(tmp_path / "a", "new")
    assert (tmp_path / "a").is_symlink() and (tmp_path / "b").is_symlink()
    assert (tmp_path / "target.txt").read_text() == "new"
    assert temporaries(tmp_path) == []


def read_fifo_while(path, write):
    """Run `write()` in a thread while this thread reads the FIFO at `path`; returns the bytes read."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # a reader is there before the writer opens
    errors = []

    def writer():
        try:
            write()
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            errors.append(exc)

    thread = threading.Thread(target=writer)
    thread.start()
    chunks, deadline = [], time.monotonic() + 20
    try:
        while time.monotonic() < deadline:
            select.select([fd], [], [], 0.05)
            try:
                chunk = os.read(fd, 1 << 16)
            except BlockingIOError:
                continue
            if chunk:
                chunks.append(chunk)
            elif not thread.is_alive():
                break  # end of file after the writer finished
            else:
                time.sleep(0.01)  # no writer yet (or between writes)
    finally:
        os.close(fd)
        thread.join(timeout=20)
    assert not thread.is_alive()
    if errors:
        raise errors[0]
    return b"".join(chunks)


def test_a_fifo_is_written_through_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "out.txt"
    os.mkfifo(fifo)
    assert read_fifo_while(fifo, lambda: atomic_write_text(fifo, "through the pipe\n")) == b"through the pipe\n"
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    # An npz goes through too (zipfile writes a non-seekable stream), and reads back as the result.
    result = sasc.solve(sasc.Problem.paper().replace(N=10), max_iter=2, rng=0)
    data = read_fifo_while(fifo, lambda: result.save(fifo))
    (tmp_path / "copy.npz").write_bytes(data)
    np.testing.assert_array_equal(sasc.Result.load(tmp_path / "copy.npz").x_hat, result.x_hat)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert temporaries(tmp_path) == []


def char_device(tmp_path, name, minor):
    """/dev/null (minor 3) or /dev/full (minor 7). As root, a fresh node of the same device in
    tmp_path, so that a regression replaces the test's node and not the machine's; otherwise the
    one in /dev (which the user cannot replace)."""
    if os.geteuid() == 0:
        node = tmp_path / name
        try:
            os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, minor))
            with open(node, "rb"):
                return node
        except PermissionError:  # no CAP_MKNOD, or a nodev mount: fall back to the real one
            if node.exists():
                node.unlink()
    return f"/dev/{name}"


def test_a_device_is_written_through_and_stays_a_device(tmp_path):
    result = sasc.solve(sasc.Problem.paper(), max_iter=2, rng=0)
    null = char_device(tmp_path, "null", 3)
    result.save(null)
    sasc.Problem.paper().to_toml(null)
    assert stat.S_ISCHR(os.lstat(null).st_mode)
    full = char_device(tmp_path, "full", 7)
    with pytest.raises(OSError) as info:  # ENOSPC surfaces, it is not swallowed
        result.save(full)
    assert info.value.errno == 28
    with pytest.raises(OSError):
        atomic_write_text(full, "x")
    assert stat.S_ISCHR(os.lstat(full).st_mode)
    assert temporaries(tmp_path, os.path.dirname(full)) == []


def test_a_directory_is_refused(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(IsADirectoryError):
        atomic_write_text(tmp_path / "d", "x")
    assert (tmp_path / "d").is_dir() and temporaries(tmp_path) == []


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o444])
def test_an_existing_file_keeps_its_permission_bits(tmp_path, mode):
    path = tmp_path / "secret.toml"
    path.write_text("old")
    os.chmod(path, mode)
    sasc.Problem.paper().to_toml(path)
    assert stat.S_IMODE(os.stat(path).st_mode) == mode
    assert sasc.Problem.from_toml(path) == sasc.Problem.paper()
    assert temporaries(tmp_path) == []


def test_a_new_file_gets_what_open_would_give(tmp_path):
    old = os.umask(0o027)
    try:
        atomic_write_text(tmp_path / "new.txt", "x")
        with open(tmp_path / "by_open.txt", "w"):
            pass
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "new.txt").st_mode) == 0o640
    assert stat.S_IMODE(os.stat(tmp_path / "by_open.txt").st_mode) == 0o640


def test_a_failed_write_through_a_symlink_leaves_the_target_and_no_temporary(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "real" / "r.npz").write_bytes(b"old")
    (tmp_path / "link.npz").symlink_to(tmp_path / "real" / "r.npz")

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(tmp_path / "link.npz", write)
    assert (tmp_path / "real" / "r.npz").read_bytes() == b"old"
    assert temporaries(tmp_path, tmp_path / "real") == []


# --- Result.load: checks what it reads ------------------------------------------------------------


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    path = tmp_path_factory.mktemp("saved") / "r.npz"
    result = sasc.solve(sasc.Problem.paper(), max_iter=3, rng=0)
    result.save(path)
    return result, path


def same_bits(a, b):
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    if isinstance(a, float):
        return type(b) is float and struct.pack("<d", a) == struct.pack("<d", b)
    return type(a) is type(b) and a == b


def assert_round_trip(result, path):
    result.save(path)
    back = sasc.Result.load(path)
    for f in dataclasses.fields(result):
        a, b = getattr(result, f.name), getattr(back, f.name)
        if f.name == "history":
            for g in dataclasses.fields(a):
                assert same_bits(getattr(a, g.name), getattr(b, g.name)), g.name
        else:
            assert same_bits(a, b), f.name


def test_save_and_load_round_trip_bit_for_bit(tmp_path, saved):
    result, _ = saved
    assert_round_trip(result, tmp_path / "r.npz")
    assert_round_trip(sasc.solve(sasc.Problem.paper().replace(N=7), 5, noise="fresh", max_iter=4), tmp_path / "f.npz")
    # A run that diverged at its first iteration has an empty history; a diverged cost may be +inf.
    first = sasc.solve(sasc.Problem.paper(), variant="open_loop", a2=1e6, rng=0)
    assert first.status == "diverged" and first.iterations == 1 and len(first.history.cost) == 0
    assert first.cost == first.mse == first.cost_mean == math.inf  # no finite iterate
    assert_round_trip(first, tmp_path / "d.npz")
    later = sasc.solve(sasc.Problem.paper(), variant="open_loop", rng=0)  # diverges at iteration 2
    assert later.status == "diverged" and len(later.history.cost) == later.iterations - 1 > 0
    assert_round_trip(later, tmp_path / "later.npz")


def rewrite(source, target, *, summary=None, drop_summary=False, **arrays):
    """Copy the npz at `source` to `target` with some arrays replaced (None: removed) and some
    summary entries replaced (value None: removed)."""
    with np.load(source) as data:
        content = {k: data[k] for k in data.files}
    fields = json.loads(str(content["summary"]))
    for k, v in (summary or {}).items():
        if v is None:
            del fields[k]
        else:
            fields[k] = v
    content["summary"] = np.array(json.dumps(fields))
    if drop_summary:
        del content["summary"]
    for k, v in arrays.items():
        if v is None:
            del content[k]
        else:
            content[k] = v
    np.savez(target, **content)
    return target


def bad(values, i, value):
    out = np.array(values, copy=True)
    out.flat[i] = value
    return out


CORRUPTIONS = [
    ({"summary": {"cost": math.nan}}, "cost must be finite or \\+inf .*got nan"),
    ({"summary": {"cost": -math.inf}}, "cost must be finite or \\+inf .*got -inf"),
    ({"summary": {"cost": math.inf}}, "cost is \\+inf but the status is 'max_iterations'"),
    ({"summary": {"mse": math.inf}}, "mse is \\+inf but the status is 'max_iterations'"),
    ({"summary": {"mse": math.nan}}, "mse must be finite or \\+inf"),
    ({"summary": {"mse_true": -1.0}}, "mse_true must be >= 0"),
    ({"summary": {"tau": 0.0}}, "tau must be > 0"),
    ({"summary": {"elapsed_s": "fast"}}, "elapsed_s must be a real number, got str"),
    ({"summary": {"iterations": 3.0}}, "iterations must be an integer, got float"),
    ({"summary": {"iterations": True}}, "iterations must be an integer, got bool"),
    ({"summary": {"iterations": 4}}, "history_a1 must have shape \\(4,\\) \\(iterations = 4, status max_iterations\\), got \\(3,\\)"),
    ({"summary": {"seed": -1}}, "seed must be in \\[0, 2\\*\\*64\\)"),
    ({"summary": {"status": "finished"}}, "status must be one of 'converged', 'max_iterations', 'diverged'"),
    ({"summary": {"variant": 1}}, "variant must be one of"),
    ({"summary": {"noise": "loud"}}, "noise must be one of"),
    ({"summary": {"message": None}}, "missing: message"),
    ({"summary": {"status": None}}, "missing: status"),
    ({"summary": {"extra": 1}}, "unexpected: extra"),
    ({"u": None}, "missing: u"),
    ({"history_cost": None}, "missing: history_cost"),
    ({"drop_summary": True}, "missing: summary"),
    ({"spare": np.zeros(3)}, "unexpected: spare"),
    ({"u": np.zeros(99)}, "u must have shape \\(100,\\) \\(N = 100 from x_hat\\), got \\(99,\\)"),
    ({"u": np.zeros((100, 1))}, "u must have shape \\(100,\\) .*got \\(100, 1\\)"),
    ({"x_hat": np.zeros((101, 3))}, "x_hat must have shape \\(N\\+1, 4\\), got \\(101, 3\\)"),
    ({"x_hat": np.zeros((1, 4))}, "x_hat must have shape \\(N\\+1, 4\\) with N >= 1"),
    ({"y": np.zeros((100, 2))}, "y must have shape \\(101, 2\\) .*got \\(100, 2\\)"),
    ({"K": np.zeros(3)}, "K must have shape \\(4,\\)"),
    ({"costate": np.zeros((101, 4), dtype=np.float32)}, "costate must be an array of float64, got float32"),
    ({"u": np.zeros(100, dtype=int)}, "u must be an array of float64, got int64"),
    ({"u": np.zeros(100, dtype=complex)}, "u must be an array of float64, got complex128"),
    ({"history_mixing": np.zeros(3)}, "history_mixing must be an array of integers, got float64"),
    ({"history_mixing": np.array([0, -1, 2], dtype=np.int32)}, "history_mixing must be >= 0"),
]


@pytest.mark.parametrize("change, pattern", CORRUPTIONS, ids=[p for _, p in CORRUPTIONS])
def test_load_refuses_a_corrupt_field(tmp_path, saved, change, pattern):
    path = rewrite(saved[1], tmp_path / "bad.npz", **change)
    with pytest.raises(ValueError, match=pattern) as info:
        sasc.Result.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("name", ["x_true", "x_hat", "x_bar", "y", "y_hat", "u", "v", "dH_du", "costate", "K",
                                  "history_cost", "history_grad_norm", "history_dx", "history_dv", "history_a1",
                                  "history_a2", "history_mse"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_load_refuses_non_finite_arrays(tmp_path, saved, name, value):
    with np.load(saved[1]) as data:
        array = data[name]
    path = rewrite(saved[1], tmp_path / "bad.npz", **{name: bad(array, array.size - 1, value)})
    with pytest.raises(ValueError, match=f"{name} must be finite") as info:
        sasc.Result.load(path)
    assert str(path) in str(info.value)


def test_history_du_is_inf_at_the_first_iteration_only(tmp_path, saved):
    with np.load(saved[1]) as data:
        du = data["history_du"]
    assert du[0] == math.inf
    for i, value, pattern in [(0, math.nan, "history_du\\[0\\] must be \\+inf"),
                              (0, -math.inf, "history_du\\[0\\] must be \\+inf"),
                              (0, 1.0, "history_du\\[0\\] must be \\+inf"),
                              (1, math.inf, "history_du must be finite after the first iteration")]:
        path = rewrite(saved[1], tmp_path / "bad.npz", history_du=bad(du, i, value))
        with pytest.raises(ValueError, match=pattern):
            sasc.Result.load(path)


@pytest.mark.parametrize("summary, pattern", [
    (np.array("{not json"), "summary is not JSON"),
    (np.array("[1, 2]"), "summary must be a JSON object"),
    (np.array(["{}", "{}"]), "summary must be one string"),
    (np.array(3.0), "summary must be one string"),
    (np.array("[" * 100000 + "]" * 100000), "summary is not JSON"),
])
def test_load_refuses_a_bad_summary(tmp_path, saved, summary, pattern):
    with np.load(saved[1]) as data:
        content = {k: data[k] for k in data.files}
    content["summary"] = summary
    path = tmp_path / "bad.npz"
    np.savez(path, **content)
    with pytest.raises(ValueError, match=pattern) as info:
        sasc.Result.load(path)
    assert str(path) in str(info.value)


def test_load_refuses_pickled_arrays(tmp_path, saved):
    path = rewrite(saved[1], tmp_path / "bad.npz", u=np.array([None] * 100, dtype=object))
    with pytest.raises(ValueError, match="not a result file") as info:
        sasc.Result.load(path)
    assert str(path) in str(info.value)


def test_load_refuses_truncated_and_foreign_files(tmp_path, saved):
    whole = saved[1].read_bytes()
    cases = {"empty.npz": b"", "text.npz": b"hello\n", "half.npz": whole[: len(whole) // 2],
             "all_but_one.npz": whole[:-1], "zip_header_only.npz": whole[:30]}
    for name, content in cases.items():
        (tmp_path / name).write_bytes(content)
    np.save(tmp_path / "array.npy", np.zeros(3))
    flipped = bytearray(whole)
    flipped[len(whole) // 3] ^= 0xFF  # inside an array: the CRC catches it
    (tmp_path / "flipped.npz").write_bytes(bytes(flipped))
    for name in list(cases) + ["array.npy", "flipped.npz"]:
        with pytest.raises(ValueError, match="not a result file written by Result.save") as info:
            sasc.Result.load(tmp_path / name)
        assert str(tmp_path / name) in str(info.value), name
    with pytest.raises(FileNotFoundError):
        sasc.Result.load(tmp_path / "absent.npz")


def test_files_saved_before_mixing_existed_still_load(tmp_path, saved):
    path = rewrite(saved[1], tmp_path / "old.npz", history_mixing=None)
    back = sasc.Result.load(path)
    assert back.history.mixing.shape == (3,) and np.all(back.history.mixing == 0)


# --- Problem.from_toml: nesting --------------------------------------------------------------------


@pytest.mark.parametrize("depth", [500, 5000])
@pytest.mark.parametrize("text", ["Q = {open}{close}\n", "[settings]\nstep_rule = {open}{close}\n",
                                  "x0 = {tables}\n"])
def test_configuration_nested_too_deeply(tmp_path, depth, text):
    path = tmp_path / "deep.toml"
    path.write_text(text.format(open="[" * depth, close="]" * depth,
                                tables="{a = " * depth + "1" + "}" * depth))
    with pytest.raises(ValueError, match="nested too deeply") as info:
        sasc.Problem.from_toml(path)
    assert str(path) in str(info.value)


def test_from_dict_nested_too_deeply():
    value = []
    for _ in range(5000):
        value = [value]
    with pytest.raises(ValueError, match="configuration: .*nested too deeply"):
        sasc.Problem.from_dict({"settings": {"step_rule": value}})
    with pytest.raises(ValueError, match="configuration: .*nested too deeply"):
        sasc.Problem.from_dict({"tau": 0.05, "integrator": value})


def test_saving_to_a_path_that_ends_with_a_separator_is_refused(tmp_path):
    # Issue 22: Result.save('newdir/') wrote a file named newdir.
    r = sasc.solve(sasc.Problem.paper().replace(N=10), rng=0)
    target = str(tmp_path / "newdir") + os.sep
    with pytest.raises(ValueError, match="ends with '/': it names a folder"):
        r.save(target)
    assert not (tmp_path / "newdir").exists()
    with pytest.raises(ValueError, match="names a folder"):
        sasc.Problem.paper().to_toml(str(tmp_path / "other") + "/")
    assert os.listdir(tmp_path) == []


def _npz_with(tmp_path, name, member, payload, compress):
    import zipfile

    good = tmp_path / "good.npz"
    sasc.solve(sasc.Problem.paper().replace(N=10), rng=0).save(good)
    bad = tmp_path / name
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            data = payload if info.filename == member else src.read(info)
            dst.writestr(info.filename, data, compress_type=zipfile.ZIP_DEFLATED if compress and
                         info.filename == member else zipfile.ZIP_STORED)
    return bad


def test_a_compressed_member_is_refused_before_it_is_unpacked(tmp_path):
    # Issue 22: a 336 kB file made Result.load peak at 669 MB. Here 200 MB of zeros, deflated.
    import tracemalloc

    huge = io_bytes_of(np.zeros(25_000_000))
    bad = _npz_with(tmp_path, "bomb.npz", "x_hat.npy", huge, compress=True)
    assert bad.stat().st_size < 1_000_000
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="'x_hat.npy' is compressed"):
            sasc.Result.load(bad)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20_000_000


def test_a_header_claiming_a_huge_array_is_a_value_error_not_a_memory_error(tmp_path):
    # Issue 22: a 29 kB file whose u.npy header claims 80 TB gave MemoryError.
    import io as _io

    fake = np.lib.format.header_data_from_array_1_0(np.zeros(2))
    fake["shape"] = (10**13,)
    buf = _io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, fake)
    bad = _npz_with(tmp_path, "claims.npz", "u.npy", buf.getvalue() + b"\0" * 16, compress=False)
    assert bad.stat().st_size < 100_000
    with pytest.raises(ValueError, match=r"'u.npy' declares an array of shape \(10000000000000,\)"):
        sasc.Result.load(bad)


def io_bytes_of(a):
    import io as _io

    buf = _io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


@pytest.mark.parametrize("key", ["x_hat", "x_true", "est_rmse"])
def test_a_huge_entry_is_refused_without_a_runtime_warning(tmp_path, saved, key):
    # Issue 22, item 20: an entry of 1e300 (a flipped exponent bit) made Result.load's est_rmse check
    # overflow and emit a RuntimeWarning (an error under this suite's filterwarnings).
    _, path = saved
    arrays = dict(np.load(path, allow_pickle=False))
    arrays[key] = arrays[key].copy()
    arrays[key].flat[3] = 1e300
    bad = tmp_path / "huge.npz"
    np.savez(bad, **arrays)
    with pytest.raises(ValueError, match="est_rmse"):
        sasc.Result.load(bad)
