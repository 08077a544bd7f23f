"""The Makefile's set-up on a machine that has nothing: every install step must really ask apt-get.

The Makefile once lost its `apt_install` definition in a merge; every `$(call apt_install, ...)` then
expanded to nothing and `make deps` did nothing, silently, on every machine that already had the
packages (CI's among them). These tests run the real recipes with stand-ins for dpkg, apt-get and
clang++ on PATH, so they fail whenever an install step stops asking for a package.
"""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python < 3.11
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
MAKE = shutil.which("make") or "make"  # `make test` runs this file, so make is there
# What a minimal Debian 12 lacks for `make demo` / `make test` (compiler, Debian python's headers and
# venv, Eigen, GoogleTest; ccache, the compiler launcher when present) and for `make fuzz` (clang
# and the libFuzzer runtime of its version).
DEPS = ["g++", "python3-dev", "python3-venv", "libeigen3-dev", "libgtest-dev", "ccache"]
FUZZ_DEPS = ["clang", "libclang-rt-14-dev"]
TARGETS = ["demo", "test", "deps", "clang-deps", "tools", "setup", "cpp-test", "py-test", "typecheck", "stubs",
           "stubs-check", "docs", "docs-html", "sanitize", "fuzz", "bench", "figures", "clean"]


def _stub(folder: Path, name: str, body: str) -> None:
    path = folder / name
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)


def _run_make(tmp_path: Path, targets: list[str], *, installed: bool) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    """Run `make targets` with a dpkg that reports every package missing (or installed), an apt-get
    that records its arguments, and clang++ 14; returns the run and the recorded apt-get calls."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    log = tmp_path / "apt.log"
    _stub(bin_dir, "dpkg", "exit 0" if installed else "exit 1")
    _stub(bin_dir, "apt-get", f'echo "$*" >> "{log}"')
    _stub(bin_dir, "clang++", 'echo 14.0.6')
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    env.pop("MAKEFLAGS", None)
    env.pop("MFLAGS", None)
    run = subprocess.run([MAKE, "-C", str(ROOT), "--no-print-directory", "SUDO=", *targets], env=env,
                         capture_output=True, text=True, timeout=60)
    calls = log.read_text().splitlines() if log.exists() else []
    return run, calls


def test_deps_ask_apt_get_for_every_package_when_dpkg_has_none(tmp_path: Path) -> None:
    run, calls = _run_make(tmp_path, ["deps", "clang-deps"], installed=False)
    assert run.returncode == 0, run.stderr
    installs = [c.split() for c in calls if c.split()[:1] == ["install"]]
    asked = {p for c in installs for p in c if not p.startswith("-") and p != "install"}
    for package in DEPS + FUZZ_DEPS:
        assert package in asked, f"make deps clang-deps never asked apt-get for {package}: {calls}"
    assert all("-y" in c for c in installs)  # non-interactive, as CI runs it
    assert "installing Debian packages: " + " ".join(DEPS) in run.stdout  # it says what it installs


def test_deps_retry_after_apt_get_update_when_the_install_fails(tmp_path: Path) -> None:
    # A fresh image has no package lists: the first install fails, then update + install.
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    log = tmp_path / "apt.log"
    _stub(bin_dir, "dpkg", "exit 1")
    _stub(bin_dir, "apt-get", f'echo "$*" >> "{log}"\n[ "$1" = update ] && touch "{tmp_path}/updated"\n'
                              f'[ "$1" = install ] && [ ! -e "{tmp_path}/updated" ] && exit 100\nexit 0')
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    env.pop("MAKEFLAGS", None)
    run = subprocess.run([MAKE, "-C", str(ROOT), "--no-print-directory", "SUDO=", "deps"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    verbs = [c.split()[0] for c in log.read_text().splitlines()]
    assert verbs == ["install", "update", "install"]


def test_deps_install_nothing_when_everything_is_installed(tmp_path: Path) -> None:
    run, calls = _run_make(tmp_path, ["deps", "clang-deps"], installed=True)
    assert run.returncode == 0, run.stderr
    assert calls == []
    assert "installing" not in run.stdout


def test_makefile_uses_no_undefined_variable_or_function() -> None:
    # An undefined `define` used through $(call ...) expands to nothing: that is how the install step
    # vanished. make reports it only with --warn-undefined-variables, so any such warning fails here.
    env = dict(os.environ)
    env.pop("MAKEFLAGS", None)
    run = subprocess.run([MAKE, "-C", str(ROOT), "--no-print-directory", "--warn-undefined-variables", "-n",
                          *TARGETS], env=env, capture_output=True, text=True, timeout=60)
    warnings = [line for line in (run.stdout + run.stderr).splitlines() if "undefined variable" in line]
    assert warnings == []


def _requirements(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(ROOT / "tools" / "requirements.py"), *args], capture_output=True,
                          text=True, timeout=60)


def test_requirements_are_read_from_pyproject() -> None:
    # make tools installs the build requirements and make setup the run requirements from this script's
    # output: an empty list would make both install nothing, silently.
    with (ROOT / "pyproject.toml").open("rb") as fh:
        pyproject = tomllib.load(fh)
    build = _requirements("build")
    assert build.returncode == 0, build.stderr
    assert build.stdout.splitlines() == pyproject["build-system"]["requires"]
    assert any(r.startswith("pybind11==") for r in build.stdout.splitlines())  # the pin the stub depends on
    run = _requirements("run", "test", "docs")
    assert run.returncode == 0, run.stderr
    extras = pyproject["project"]["optional-dependencies"]
    assert set(run.stdout.splitlines()) == set(pyproject["project"]["dependencies"] + extras["test"] + extras["docs"])


def test_requirements_refuse_an_unknown_kind_or_extra() -> None:
    for args, needle in [(["run", "tset"], "no extra 'tset'"), (["wheel"], "kind must be"), (["build", "test"], "no extras")]:
        run = _requirements(*args)
        assert run.returncode == 2 and needle in run.stderr, (args, run.stderr)
