"""The package's typing: the committed stub of the C++ core matches the built module, the package
ships py.typed and the stub, and mypy reads the public API's annotations through them.

`make typecheck` runs mypy on the package itself (pyproject's [tool.mypy]); these tests check what a
user of the installed package sees.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

import sasc

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = Path(sasc.__file__).resolve().parent  # the installed package (or the one PYTHONPATH names)


def test_core_stub_matches_the_built_module() -> None:
    # tools/stubs.py --check regenerates the stub from the sasc._core imported here and compares.
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "stubs.py"), "--check"], cwd=ROOT,
                         env=dict(os.environ, PYTHONPATH=str(PACKAGE.parent)), capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    assert "python/sasc/_core.pyi is up to date" in run.stdout


def test_package_ships_py_typed_and_the_core_stub() -> None:
    assert (PACKAGE / "py.typed").is_file()
    assert (PACKAGE / "_core.pyi").is_file()


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is in the test extra")
def test_mypy_reads_the_public_api(tmp_path: Path) -> None:
    # As a user's code: a file outside the package, strict mode, the package found on sys.path (so
    # only through py.typed). No project config: cwd is tmp_path.
    (tmp_path / "use.py").write_text(
        "import sasc\n"
        "r = sasc.solve(sasc.Problem.paper(), rng=0)\n"
        "reveal_type(r)\n"
        "reveal_type(r.cost)\n"
        "reveal_type(sasc.CartPole().step([0.1, 0, 0, 0], 0.0))\n"
        "r.cost.upper()\n")
    run = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-error-summary", "--cache-dir",
                          str(tmp_path / "cache"), "use.py"], cwd=tmp_path,
                         env=dict(os.environ, PYTHONPATH=str(PACKAGE.parent)), capture_output=True, text=True,
                         timeout=300)
    lines = run.stdout.splitlines()
    assert 'use.py:3: note: Revealed type is "sasc.result.Result"' in lines, run.stdout + run.stderr
    assert {'use.py:4: note: Revealed type is "float"',  # mypy >= 2; "builtins.float" before
            'use.py:4: note: Revealed type is "builtins.float"'} & set(lines), run.stdout + run.stderr
    assert any(line.startswith("use.py:5: note: Revealed type is \"numpy.ndarray[") and "float64" in line
               for line in lines), run.stdout + run.stderr
    # The one error: a float has no upper (an untyped package would make r Any and say nothing).
    errors = [line for line in lines if ": error:" in line]
    assert errors == ['use.py:6: error: "float" has no attribute "upper"  [attr-defined]'], run.stdout + run.stderr
