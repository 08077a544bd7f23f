"""The build: one Release tree for the module and the C++ tests, and one unit per (plant x piece).

`make setup` builds the module with pip in the Release tree (the Makefile's BUILD), `make cpp-test`
adds the GoogleTest suite, the C++ example and the benchmark to the same tree, and `make py-test`
passes that tree to these tests as SASC_BUILD_DIR. They fail when the set-up stops sharing the tree
(the core compiled a second time, the installed module from another build) or when a piece's unit
stops being the only one that compiles its solver.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import sasc._core

ROOT = Path(__file__).resolve().parents[2]
BUILD_DIR = os.environ.get("SASC_BUILD_DIR")
pytestmark = pytest.mark.skipif(BUILD_DIR is None, reason="make py-test passes the Release tree as SASC_BUILD_DIR")


def _cmake_list(name: str) -> list[str]:
    """A `set(NAME a b c)` of cmake/sasc_instances.cmake, the one place the plants and pieces are listed."""
    text = (ROOT / "cmake" / "sasc_instances.cmake").read_text()
    match = re.search(rf"^set\({name} ([^)]*)\)", text, re.MULTILINE)
    assert match, f"cmake/sasc_instances.cmake sets no {name}"
    return match.group(1).split()


PLANTS = _cmake_list("SASC_PLANTS")
PIECES = _cmake_list("SASC_PIECES")


@pytest.fixture(scope="module")
def tree() -> Path:
    assert BUILD_DIR is not None
    path = (ROOT / BUILD_DIR).resolve()
    assert (path / "CMakeCache.txt").is_file(), f"{path} is not a configured build tree: run make test"
    return path


@pytest.fixture(scope="module")
def module(tree: Path) -> Path:
    built = sorted(tree.glob("_core*.so"))
    assert len(built) == 1, f"expected one sasc._core in {tree}, found {built}"
    return built[0]


def _ninja(tree: Path, *args: str) -> str:
    ninja = shutil.which("ninja", path=str(Path(sys.executable).parent)) or shutil.which("ninja")
    assert ninja, "ninja is not installed (make tools installs it into the venv)"
    run = subprocess.run([ninja, "-C", str(tree), *args], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    return run.stdout


def _link_inputs(tree: Path, output_pattern: str) -> list[str]:
    """The explicit inputs of the link edge of build.ninja whose output matches the pattern."""
    for line in (tree / "build.ninja").read_text().splitlines():
        if line.startswith("build ") and "_LINKER__" in line:
            outputs, rule_and_inputs = line[len("build "):].split(": ", 1)
            if re.fullmatch(output_pattern, outputs.split()[0]):
                return rule_and_inputs.split("||")[0].split()[1:]
    raise AssertionError(f"no link edge for {output_pattern} in {tree}/build.ninja")


def test_the_installed_module_is_the_one_built_in_the_release_tree(module: Path) -> None:
    installed = Path(sasc._core.__file__)
    assert installed.read_bytes() == module.read_bytes(), f"{installed} is not {module}"


def test_the_cpp_tests_link_the_core_library_the_module_links(tree: Path) -> None:
    core = "libsasc_core.a"
    for target in [r"_core[^/]*\.so", "sasc_tests", "sasc_no_alloc_tests", "sasc_bench", "example_cpp_model"]:
        assert core in _link_inputs(tree, target), f"{target} does not link this tree's {core}"
    # The allocation tests count malloc in their own binary: no second core is built for them (the
    # only static libraries the tree builds are the core's).
    libraries = {o for line in (tree / "build.ninja").read_text().splitlines()
                 if line.startswith("build ") and "STATIC_LIBRARY_LINKER" in line
                 for o in line[len("build "):].split(": ", 1)[0].split()}
    assert libraries == {core}, libraries


def test_the_release_core_was_compiled_once_before_the_module_was_linked(tree: Path, module: Path) -> None:
    # make cpp-test reconfigured the tree and built the tests in it after pip had built and linked the
    # module: had the reconfigure changed the core's flags, its objects would be newer than the module.
    objects = sorted((tree / "CMakeFiles" / "sasc_core.dir").rglob("*.o"))
    assert len(objects) >= len(PLANTS) * len(PIECES)
    newer = [o.name for o in objects if o.stat().st_mtime > module.stat().st_mtime]
    assert newer == [], f"compiled again after the module was linked: {newer}"
    tests = tree / "sasc_tests"
    assert tests.stat().st_mtime >= module.stat().st_mtime  # built after the module, in the same tree
    assert "ninja: no work to do." in _ninja(tree, "-n")  # and nothing is left to build


def test_each_piece_of_each_plant_is_one_unit_that_includes_only_its_own_definitions(tree: Path) -> None:
    objects = {o.name: o for o in (tree / "CMakeFiles" / "sasc_core.dir").rglob("*.cpp.o")}
    for plant in PLANTS:
        for piece in PIECES:
            name = f"{plant}_{piece}.cpp.o"
            assert name in objects, f"no unit compiles the {piece} piece for {plant}"
            deps = _ninja(tree, "-t", "deps", str(objects[name].relative_to(tree)))
            impl = {Path(d.strip()).name for d in deps.splitlines() if "/sasc/impl/" in d}
            # Touching ilqr_impl.hpp recompiles the ilqr units only: no SASC, estimator or Monte Carlo unit.
            assert impl == {f"{piece}_impl.hpp"}, f"{name} includes {sorted(impl)}"


def test_no_other_unit_of_the_tree_includes_a_definitions_header(tree: Path) -> None:
    # The bindings, the tests, the benchmark and the core's other sources see declarations only (and
    # the plants' extern template declarations), so none of them compiles a solver again.
    deps = _ninja(tree, "-t", "deps")
    offenders = []
    for block in deps.split("\n\n"):
        lines = block.strip().splitlines()
        if not lines:
            continue
        target = lines[0].split(":")[0]
        if "/instances/" in target:
            continue
        offenders += [f"{target}: {Path(d.strip()).name}" for d in lines[1:] if "/sasc/impl/" in d]
    assert offenders == []


def test_a_unity_tree_compiles_each_plant_as_one_unit_of_its_own_pieces(tmp_path: Path) -> None:
    # The sanitizer tree's switch (SASC_UNITY_INSTANCES, on with SASC_SANITIZE): configured here with
    # the Release tree's compiler, without the tests, and read from the generated unity sources.
    cmake = shutil.which("cmake", path=str(Path(sys.executable).parent)) or shutil.which("cmake")
    assert cmake, "cmake is not installed (make tools installs it into the venv)"
    run = subprocess.run([cmake, "-S", str(ROOT), "-B", str(tmp_path), "-G", "Ninja", "-DCMAKE_BUILD_TYPE=Release",
                          "-DSASC_BUILD_PYTHON=OFF", "-DSASC_BUILD_TESTS=OFF", "-DSASC_BUILD_BENCH=OFF",
                          "-DSASC_UNITY_INSTANCES=ON"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    units = sorted((tmp_path / "CMakeFiles" / "sasc_core.dir" / "Unity").glob("unity_*.cxx"))
    assert [u.name for u in units] == sorted(f"unity_{plant}_cxx.cxx" for plant in PLANTS)
    for plant in PLANTS:
        text = (tmp_path / "CMakeFiles" / "sasc_core.dir" / "Unity" / f"unity_{plant}_cxx.cxx").read_text()
        included = re.findall(r'#include "([^"]+)"', text)
        assert sorted(Path(i).name for i in included) == sorted(f"{plant}_{piece}.cpp" for piece in PIECES)
    # and the build holds no separate unit of a piece
    objects = re.findall(r"^build (CMakeFiles/sasc_core\.dir/\S+\.o):", (tmp_path / "build.ninja").read_text(), re.M)
    assert not [o for o in objects if "/instances/" in o], objects
