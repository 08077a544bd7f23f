import os
import shlex
import subprocess
import sys

import numpy as np
import pytest

import sasc
from sasc.cli import main


def test_run_writes_table_figures_and_result(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "--out", str(out), "--seed", "3"]) == 0
    printed = capsys.readouterr().out
    assert "Optimal cost" in printed and "700.6111" in printed
    names = sorted(os.listdir(out))
    assert names == ["fig2_output.png", "fig3_states.png", "fig4_control.png", "fig5_stationary.png", "problem.toml",
                     "result.npz"]
    for name in names:
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = sasc.Result.load(out / "result.npz")
    again = sasc.solve(sasc.Problem.from_toml(out / "problem.toml"), rng=3)
    np.testing.assert_array_equal(saved.u, again.u)
    assert f"{saved.cost:.4f}" in printed


def test_run_with_config_and_variant(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    sasc.Problem.paper().replace(N=40).to_toml(cfg)
    code = main(["run", "--config", str(cfg), "--variant", "open_loop", "--out", str(tmp_path), "--no-figures"])
    assert code == 3  # diverged: said in the table and by the exit code
    assert "diverged" in capsys.readouterr().out


def test_run_bad_config_is_a_clear_error(tmp_path, capsys):
    cfg = tmp_path / "p.toml"
    cfg.write_text("taus = 1\n")
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path)]) == 2
    assert "unknown key(s): taus" in capsys.readouterr().err


def test_unknown_option_exits_with_usage():
    with pytest.raises(SystemExit) as info:
        main(["run", "--bogus"])
    assert info.value.code == 2


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out == f"sasc {sasc.__version__}\n"


def test_a_config_nested_too_deeply_is_a_clear_error(tmp_path, capsys):
    cfg = tmp_path / "deep.toml"
    cfg.write_text("Q = " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "out"), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert str(cfg) in err and "nested too deeply" in err


CLI = [sys.executable, "-c", "import sys; from sasc.cli import main; sys.exit(main(sys.argv[1:]))"]


def run_with_stdout_closed(args, cwd):
    """Run the command line with its stdout a pipe whose read end is closed before it prints."""
    with subprocess.Popen(CLI + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd) as proc:
        proc.stdout.close()
        try:
            err = proc.stderr.read()
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    return proc.returncode, err.decode()


@pytest.mark.parametrize("args, code, files", [
    (["run", "--no-figures"], 0, ["problem.toml", "result.npz"]),
    (["run", "--no-figures", "--variant", "open_loop"], 3, ["problem.toml", "result.npz"]),
    (["compare", "--episodes", "10"], 0, ["compare.txt", "compare_costs.png", "compare_trajectories.png"]),
])
def test_a_closed_stdout_loses_no_file_and_is_no_error(tmp_path, args, code, files):
    returncode, err = run_with_stdout_closed(args + ["--out", "out"], tmp_path)
    assert (returncode, err) == (code, "")
    assert sorted(os.listdir(tmp_path / "out")) == files
    if "run" in args:
        assert sasc.Result.load(tmp_path / "out" / "result.npz").status in ("converged", "diverged")


def test_head_through_a_shell(tmp_path):
    script = f"set -o pipefail; {shlex.join(CLI)} run --no-figures --out out | head -c 1"
    done = subprocess.run(["bash", "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (0, "")
    assert len(done.stdout) == 1
    assert sorted(os.listdir(tmp_path / "out")) == ["problem.toml", "result.npz"]
