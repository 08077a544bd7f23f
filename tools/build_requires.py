"""Print pyproject.toml's build requirements ([build-system].requires), one per line.

`make tools` installs them into .venv, so that `make setup` can build the package there without
pip's build isolation (--no-build-isolation): the build tree then persists between builds (an
isolated build's pybind11 lives in a temporary directory that the next build no longer finds), and
the module, the C++ tests and the benchmark share it. The pins stay in one place, pyproject.toml.
"""

from __future__ import annotations

import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def main() -> int:
    with PYPROJECT.open("rb") as fh:
        requires = tomllib.load(fh)["build-system"]["requires"]
    print("\n".join(requires))
    return 0


if __name__ == "__main__":
    sys.exit(main())
