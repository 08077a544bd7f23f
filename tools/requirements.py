"""Print requirements from pyproject.toml, one per line: the single place they are written.

    python tools/requirements.py build           # [build-system].requires
    python tools/requirements.py run test docs   # [project].dependencies and those extras

`make tools` installs the build requirements into .venv, so that `make setup` builds the package
there without pip's build isolation (--no-build-isolation): the build tree then persists between
builds (an isolated build's pybind11 lives in a temporary directory that the next build no longer
finds), and the module, the C++ tests and the benchmark share it. `make setup` installs the run
requirements while the core compiles (the downloads and the compiler overlap), then installs the
package with everything it asks for.
"""

from __future__ import annotations

import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def requirements(kind: str, extras: list[str]) -> list[str]:
    """The build requirements (kind "build"), or the dependencies with the given extras ("run")."""
    with PYPROJECT.open("rb") as fh:
        data = tomllib.load(fh)
    if kind == "build":
        if extras:
            raise ValueError("build requirements take no extras")
        return list(data["build-system"]["requires"])
    if kind != "run":
        raise ValueError(f"kind must be 'build' or 'run', got {kind!r}")
    known = data["project"].get("optional-dependencies", {})
    out = list(data["project"]["dependencies"])
    for extra in extras:
        if extra not in known:
            raise ValueError(f"pyproject.toml has no extra {extra!r} (it has {sorted(known)})")
        out += [r for r in known[extra] if r not in out]
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        print("\n".join(requirements(argv[0], argv[1:])))
    except ValueError as exc:
        print(f"requirements.py: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
