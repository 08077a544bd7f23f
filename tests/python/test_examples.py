"""The examples run: each script in examples/ (a subprocess of this interpreter, writing into a
temporary directory) and the tutorial notebook (executed by nbclient in a kernel of this
interpreter). A failing cell or a script's non-zero exit fails the test."""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
FIGURES = ["fig2_output.png", "fig3_states.png", "fig4_control.png", "fig5_stationary.png"]


def run(script, *args, cwd, env=None):
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, f"{script} exited with {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def test_paper_example(tmp_path):
    out = run("paper_example.py", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert re.search(r"SASC, paper \(Table 3\)\s+700\.6111", out)  # the quoted row
    assert re.search(r"SASC, sasc .*\s7\d\d\.\d{4}\s.*converged", out)  # ours
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(FIGURES + ["problem.toml", "result.npz"])
    for name in FIGURES:
        assert (tmp_path / "out" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_example_default_out_is_a_new_temporary_directory(tmp_path):
    (tmp_path / "tmp").mkdir()
    (tmp_path / "cwd").mkdir()
    out = run("paper_example.py", "--noise", "none", cwd=tmp_path / "cwd", env={**os.environ, "TMPDIR": str(tmp_path / "tmp")})
    assert "736.9098" in out  # the noise-free optimum (iLQR's)
    assert list((tmp_path / "cwd").iterdir()) == []
    (made,) = (tmp_path / "tmp").iterdir()
    assert made.name.startswith("sasc-paper-") and (made / "fig2_output.png").is_file()


def test_compare_controllers(tmp_path):
    out = run("compare_controllers.py", "--out", str(tmp_path), "--episodes", "200", cwd=tmp_path)
    assert "200 episodes per method and estimator, seed 0" in out
    with open(tmp_path / "compare.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["method"], r["estimator"]) for r in rows] == [(m, e) for m in ("SASC", "LQR", "iLQR") for e in ("sa", "ekf")]
    for r in rows:  # from x0_bar no policy falls, and every expected cost is about 745
        assert float(r["fall_rate"]) == 0.0
        assert 700.0 < float(r["mean_cost"]) < 800.0
        assert float(r["ci95_low"]) <= float(r["mean_cost"]) <= float(r["ci95_high"])


def test_own_plant(tmp_path):
    out = run("own_plant.py", "--out", str(tmp_path), cwd=tmp_path)
    assert "SASC: converged" in out
    sasc_cost, ilqr_cost = map(float, re.search(r"noise-free: SASC (\S+), iLQR (\S+) \(converged\)", out).groups())
    assert sasc_cost == pytest.approx(ilqr_cost, rel=1e-9)
    assert sorted(p.name for p in tmp_path.iterdir()) == FIGURES


@pytest.fixture
def python3_kernel(tmp_path, monkeypatch):
    """The kernel "python3" is this interpreter, whatever kernelspecs the machine has: a kernelspec
    of that name whose argv is sys.executable, in a directory on JUPYTER_PATH (searched before the
    user's, the environment's and the system's kernelspecs). The kernel inherits this process's
    environment, so it imports the same sasc as the tests (PYTHONPATH included)."""
    from jupyter_client.kernelspec import KernelSpecManager

    spec = tmp_path / "jupyter" / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (sasc tests)", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    assert KernelSpecManager().get_kernel_spec("python3").argv[0] == sys.executable
    return "python3"


def test_tutorial_notebook_is_committed_without_outputs():
    import nbformat

    nb = nbformat.read(EXAMPLES / "tutorial.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.outputs == [] and c.execution_count is None for c in code)


def test_tutorial_notebook_executes(tmp_path, python3_kernel):
    import nbclient
    import nbformat

    nb = nbformat.read(EXAMPLES / "tutorial.ipynb", as_version=4)
    (tmp_path / "cwd").mkdir()
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name=python3_kernel,
                                     resources={"metadata": {"path": str(tmp_path / "cwd")}})
    client.execute()  # raises CellExecutionError on the first cell that fails; shuts the kernel down
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "SASC, paper (Table 3)" in text and "iLQR" in text
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 8  # Figures 2-5, the convergence figure, the comparison's two, one more
    assert sum("image/gif" in o.get("data", {}) for o in outputs) == 1  # the animation
    assert list((tmp_path / "cwd").iterdir()) == []  # the notebook writes no files
