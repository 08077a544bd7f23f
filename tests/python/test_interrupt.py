"""Ctrl-C during a long solve: KeyboardInterrupt within a fraction of a second (the C++ iteration
polls Python's signal handlers), no hung process, and no partial output file."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import sasc
from conftest import signal_when_ready
from sasc._io import atomic_write, atomic_write_text

# Each call below would run for minutes (a tiny step, eps that cannot be met, max_iter = 1e6).
LONG = 'sasc.Problem.paper().replace(N=2000, step_rule="gradient", a2=1e-9, eps=1e-300, max_iter=1000000)'
SCRIPT = f"""
import sys, numpy as np, sasc
p = {LONG}
print("ready", flush=True)
try:
    {{call}}
except KeyboardInterrupt:
    print("KeyboardInterrupt", flush=True)
    sys.exit(0)
print("finished", flush=True)
"""


def interrupt(args, delay=0.5):
    """Start `args`, wait for "ready", send SIGINT after `delay` (conftest.signal_when_ready)."""
    return signal_when_ready(args, delay)


@pytest.mark.parametrize("call", ["sasc.solve(p, rng=0)", "sasc.estimate(p.replace(estimator_step='gradient', a1=1e-9), "
                                  "np.zeros((p.N + 1, 2)), np.zeros(p.N))"])
def test_ctrl_c_interrupts_a_long_solve(call):
    code, seconds, out, err = interrupt([sys.executable, "-c", SCRIPT.format(call=call)])
    assert code == 0, err
    assert out.strip() == "KeyboardInterrupt"
    assert seconds < 2.0


# Issue 22, item 11: one inner solve of a long horizon ran to its end before Ctrl-C was seen
# (monte_carlo at horizon 20000: 34 s; one call of a controller at horizon 3e5: 31 s). The inner
# solves below would each run for minutes (eps that cannot be met, max_iter = 1e6).
MPC_SCRIPT = """
import sys, numpy as np, sasc
p = sasc.Problem.paper()
policy = sasc.mpc(p, horizon=20000, solver="{solver}", max_iter=1000000, eps=1e-300)
{setup}
print("ready", flush=True)
try:
    {call}
except KeyboardInterrupt:
    print("KeyboardInterrupt", flush=True)
    sys.exit(0)
print("finished", flush=True)
"""


@pytest.mark.parametrize("solver", ["sasc", "ddp"])
@pytest.mark.parametrize("setup, call", [
    ("", "sasc.monte_carlo(p, policy, episodes=2, rng=0, threads=1)"),
    ("controller = policy.controller(p)", "controller(p.x0)"),
], ids=["monte_carlo", "controller_call"])
def test_ctrl_c_stops_a_long_inner_solve_of_a_receding_horizon_controller(solver, setup, call):
    code, seconds, out, err = interrupt([sys.executable, "-c", MPC_SCRIPT.format(solver=solver, setup=setup, call=call)],
                                        delay=1.0)
    assert code == 0, err
    assert out.strip() == "KeyboardInterrupt"
    assert seconds < 2.0


def test_cli_ctrl_c_exits_130_and_leaves_files_alone(tmp_path):
    config = tmp_path / "long.toml"
    eval(LONG, {"sasc": sasc}).to_toml(config)
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.npz").write_bytes(b"an earlier result")
    script = "print('ready', flush=True); import sys; from sasc.cli import main; sys.exit(main(sys.argv[1:]))"
    code, seconds, _, err = interrupt([sys.executable, "-c", script, "run", "--config", str(config), "--out", str(out)],
                                      delay=1.0)
    assert code == 130, err
    assert "sasc: interrupted" in err
    assert seconds < 2.0
    assert sorted(p.name for p in out.iterdir()) == ["result.npz"]  # nothing new, no temporary left
    assert (out / "result.npz").read_bytes() == b"an earlier result"


def test_interrupted_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "result.npz"
    path.write_bytes(b"old")

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(b"half of a new fi")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(path, write)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["result.npz"]
    atomic_write_text(path, "new")
    assert path.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["result.npz"]
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~_umask()


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_results_are_saved_atomically(tmp_path, paper):
    result = sasc.solve(paper, max_iter=3, rng=0)
    path = tmp_path / "r.npz"
    result.save(path)
    np.testing.assert_array_equal(sasc.Result.load(path).u, result.u)
    assert [p.name for p in tmp_path.iterdir()] == ["r.npz"]


# `sasc run` under SIGTERM. The script slows one write down (inside atomic_write's callback, so
# the temporary exists and is complete) or announces the solve, and says so on stdout; the test
# sends SIGTERM at that moment.
TERM_SCRIPT = """
import os, sys, time
import sasc._io, sasc.cli, sasc.plot, sasc.result
moment = sys.argv[1]
original = sasc._io.atomic_write

def atomic_write(path, write):
    def slow(tmp):
        write(tmp)
        if os.path.basename(path) == moment:
            print("at " + moment, flush=True)
            time.sleep(60)
    original(path, slow)

for module in (sasc._io, sasc.result, sasc.plot):
    module.atomic_write = atomic_write
solve = sasc.cli.solve

def announced(*args, **kwargs):
    if moment == "solve":
        print("at solve", flush=True)
    return solve(*args, **kwargs)

sasc.cli.solve = announced
sys.exit(sasc.cli.main(sys.argv[2:]))
"""


@pytest.mark.parametrize("moment", ["solve", "problem.toml", "result.npz", "fig2_output.png", "fig5_stationary.png"])
def test_cli_sigterm_exits_143_and_leaves_no_temporary(tmp_path, moment):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.npz").write_bytes(b"an earlier result")
    args = [sys.executable, "-c", TERM_SCRIPT, moment, "run", "--out", str(out)]
    if moment == "solve":
        config = tmp_path / "long.toml"
        eval(LONG, {"sasc": sasc}).to_toml(config)
        args += ["--config", str(config)]
    with subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        try:
            for line in proc.stdout:
                if line.strip() == "at " + moment:
                    break
            else:
                pytest.fail(f"the run ended before {moment}: {proc.stderr.read()}")
            if moment == "solve":
                time.sleep(0.3)  # inside the C++ iteration
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
        _, err = proc.communicate()
    assert proc.returncode == 143, err
    assert err.strip() == "sasc: terminated"
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.startswith(".tmp-")], names
    if moment in ("solve", "problem.toml", "result.npz"):
        assert (out / "result.npz").read_bytes() == b"an earlier result"
