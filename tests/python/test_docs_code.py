"""Every code block of README.md and docs/**/*.md runs, so the documentation stays true.

One test per Markdown file. Its fenced blocks are read in order and:

- ```python blocks run, in order, in one namespace per file (a later block uses the names of an
  earlier one), in a temporary working directory, with matplotlib's Agg backend; warnings are
  errors, as in the rest of the suite. A failure names the file and the line of the block.
- ```sh, ```bash, ```shell and ```console blocks: every command that starts with ``sasc `` runs
  (``sasc.cli.main`` in this process, in the same temporary directory, so a python block after it
  can read what it wrote) and must exit with 0; an ``--out`` that points outside the temporary
  directory is pointed into it, and a ``--config`` file that is not there is read from the
  repository. In ```console blocks the commands are the lines after a ``$ `` prompt (the other lines
  are output). ``make ...`` commands are NOT run: they are the set-up and CI themselves (``make
  test`` runs this test, ``make docs`` builds these pages); they are only accepted.
- A block right after the line ``<!-- not run in CI: REASON -->`` is not run (the reason is
  required). Heavy commands must be marked so: ``sasc sweep``, ``sasc reproduce`` with more than 20
  seeds (its default is 100), ``sasc compare`` without ``--episodes`` of at most 1000 (its default is
  10,000). The test fails on any unmarked block it cannot run: another shell command, a heavy sasc
  command, a fence without a language or with one it does not know, and a marker that is not
  followed by a block. So nobody adds an unchecked block silently.

Other languages (```text for output, ```toml, ```cpp) and MyST directives (```{toctree}, ...) are
shown only.
"""

from __future__ import annotations

import contextlib
import io
import re
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])
PAGE_IDS = [str(p.relative_to(ROOT)) for p in PAGES]

PYTHON = {"python", "py"}
SHELL = {"sh", "bash", "shell", "console"}
SHOWN = {"text", "toml", "cpp", "c++", "cmake", "json", "csv"}
MARKER = re.compile(r"^\s*<!--\s*not run in CI:\s*(?P<reason>.*?)\s*-->\s*$")
FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>`{3,}|~{3,})(?P<info>.*)$")
MAX_SEEDS = 20
MAX_EPISODES = 1000


@dataclass
class Block:
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    skip: str | None  # the marker's reason


def read_blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a Markdown file, with the not-run marker before each."""
    lines = path.read_text(encoding="utf-8").splitlines()
    rel = path.relative_to(ROOT)
    blocks, marker, i = [], None, 0
    while i < len(lines):
        text = lines[i]
        m = FENCE.match(text)
        if m is None:
            found = MARKER.match(text)
            if found:
                if not found["reason"]:
                    raise AssertionError(f"{rel}:{i + 1}: a not-run marker needs a reason")
                marker = (i + 1, found["reason"])
            elif text.strip() and marker is not None:
                raise AssertionError(f"{rel}:{marker[0]}: the not-run marker is not right before a code block")
            i += 1
            continue
        fence, indent, info = m["fence"], len(m["indent"]), m["info"].strip()
        close = re.compile(rf"^\s*{re.escape(fence[0])}{{{len(fence)},}}\s*$")
        body, j = [], i + 1
        while j < len(lines) and not close.match(lines[j]):
            body.append(lines[j][indent:] if lines[j][:indent].strip() == "" else lines[j].lstrip())
            j += 1
        if j == len(lines):
            raise AssertionError(f"{rel}:{i + 1}: the code block is never closed")
        lang = info.split()[0] if info else ""
        blocks.append(Block(i + 1, lang, "\n".join(body) + "\n", marker[1] if marker else None))
        marker, i = None, j + 1
    if marker is not None:
        raise AssertionError(f"{rel}:{marker[0]}: the not-run marker is not right before a code block")
    return blocks


def shell_commands(block: Block) -> list[tuple[int, str]]:
    """(line, command) of a shell block: continuation lines joined; in console blocks only the
    lines after a `$ ` prompt."""
    commands, pending, start = [], "", 0
    for offset, text in enumerate(block.code.splitlines(), start=block.line + 1):
        if block.lang == "console" and not pending:
            if not text.startswith("$ "):
                continue  # output
            text = text[2:]
        if not pending:
            start = offset
            if not text.strip() or text.lstrip().startswith("#"):
                continue
        if text.endswith("\\"):
            pending += text[:-1] + " "
            continue
        commands.append((start, pending + text))
        pending = ""
    return commands


def _option(argv: list[str], name: str) -> str | None:
    for k, arg in enumerate(argv):
        if arg == name and k + 1 < len(argv):
            return argv[k + 1]
        if arg.startswith(name + "="):
            return arg.split("=", 1)[1]
    return None


def heavy(argv: list[str]) -> str | None:
    """Why a sasc command is too heavy for this test (None: it is not)."""
    command = argv[1] if len(argv) > 1 else ""
    if command == "sweep":
        return "a sweep"
    if command == "reproduce":
        seeds = _option(argv, "--seeds")
        if seeds is None or int(seeds) > MAX_SEEDS:
            return f"sasc reproduce with more than {MAX_SEEDS} seeds (the default is 100)"
    if command == "compare":
        episodes = _option(argv, "--episodes")
        if episodes is None or int(episodes) > MAX_EPISODES:
            return f"sasc compare with more than {MAX_EPISODES} episodes per method (the default is 10,000)"
    return None


def run_sasc(argv: list[str], where: str, tmp: Path) -> None:
    from sasc.cli import main

    args = argv[1:]
    for k, arg in enumerate(args):
        previous = args[k - 1] if k else ""
        if previous == "--out":
            out = Path(arg)
            if out.is_absolute() or ".." in out.parts:
                args[k] = str(tmp / "out-pointed-here")
        if previous == "--config" and not Path(arg).exists() and (ROOT / arg).exists():
            args[k] = str(ROOT / arg)
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            status = main(args)
        except SystemExit as exc:  # --help, --version
            status = exc.code or 0
    if status != 0:
        raise AssertionError(f"{where}: `{shlex.join(argv)}` exited with {status}\n"
                             f"stdout:\n{stdout.getvalue()}\nstderr:\n{stderr.getvalue()}")


def run_python(block: Block, namespace: dict, where: str, rel: str) -> None:
    # Padding puts the block's lines at their line numbers in the file, so a traceback points there.
    code = compile("\n" * block.line + block.code, rel, "exec")
    try:
        exec(code, namespace)
    except Exception as exc:
        raise AssertionError(f"{where}: the python block failed: {type(exc).__name__}: {exc}") from exc


def check_page(path: Path, tmp: Path) -> None:
    rel = str(path.relative_to(ROOT))
    namespace: dict = {"__name__": "__docs__"}
    for block in read_blocks(path):
        where = f"{rel}:{block.line}"
        if not block.lang:
            raise AssertionError(f"{where}: a code block needs a language (```text for output)")
        if block.lang.startswith("{") or block.lang in SHOWN:
            continue
        if block.lang not in PYTHON | SHELL:
            raise AssertionError(f"{where}: unknown code block language {block.lang!r}: the test runs "
                                 f"{sorted(PYTHON | SHELL)} and shows {sorted(SHOWN)}")
        if block.skip is not None:
            continue
        if block.lang in PYTHON:
            run_python(block, namespace, where, rel)
            continue
        for line, command in shell_commands(block):
            here = f"{rel}:{line}"
            argv = shlex.split(command, comments=True)
            if not argv or argv[0] == "make":
                continue
            if argv[0] != "sasc" or any(tok in ("|", "&&", ";", ">", "<") for tok in argv):
                raise AssertionError(f"{here}: cannot run `{command.strip()}`: only sasc commands run here; "
                                     f"mark the block with <!-- not run in CI: reason --> if it is not to run")
            why = heavy(argv)
            if why:
                raise AssertionError(f"{here}: `{command.strip()}` is heavy ({why}): pass smaller counts or mark "
                                     f"the block with <!-- not run in CI: reason -->")
            run_sasc(argv, here, tmp)


@pytest.fixture
def agg():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    yield
    plt.close("all")


@pytest.mark.parametrize("path", PAGES, ids=PAGE_IDS)
def test_code_blocks_run(path, tmp_path, monkeypatch, agg):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setattr(sys, "argv", ["sasc"])
    check_page(path, tmp_path)


# The checker itself: what it runs, what it refuses.

def _page(tmp_path, text):
    page = tmp_path / "page.md"
    page.write_text(text)
    return page


def test_checker_refuses_unmarked_blocks_it_cannot_run(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.chdir(tmp_path)
    cases = {
        "```\nplain\n```\n": "needs a language",
        "```rust\nfn main() {}\n```\n": "unknown code block language",
        "```sh\npython bench/compare.py\n```\n": "cannot run",
        "```sh\nsasc run | head -1\n```\n": "cannot run",
        "```sh\nsasc sweep --config examples/sweep.toml\n```\n": "heavy",
        "```console\n$ sasc compare --out out\n```\n": "heavy",
        "```sh\nsasc reproduce --out out\n```\n": "heavy",
        "<!-- not run in CI: -->\n```sh\nsasc sweep\n```\n": "needs a reason",
        "<!-- not run in CI: why -->\n\ntext\n```sh\nsasc sweep\n```\n": "not right before",
        "```python\nx = 1\n\nraise RuntimeError('boom')\n```\n": "page.md:1: the python block failed",
        "```sh\nsasc run --no-such-option\n```\n": "exited with 2",
    }
    for text, message in cases.items():
        with pytest.raises(AssertionError, match=message):
            check_page(_page(tmp_path, text), tmp_path)


def test_checker_runs_what_it_should_and_skips_what_is_marked(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    monkeypatch.chdir(tmp_path)
    page = _page(tmp_path, "\n".join([
        "```python", "import pathlib", "seen = []", "```",
        "```sh", "make demo   # not run", "# a comment", "sasc --version", "```",
        "```console", "$ sasc run --no-figures \\", "    --out /elsewhere/out", "output line", "```",
        "<!-- not run in CI: a sweep -->", "```sh", "sasc sweep --config x.toml", "```",
        "```python", "assert pathlib.Path('out-pointed-here/result.npz').exists()", "seen.append(1)", "```",
        "```text", "$ not a command", "```", ""]))
    check_page(page, tmp_path)
    assert not (Path("/elsewhere") / "out").exists()


def test_shell_commands_join_continuations_and_read_prompts():
    block = Block(1, "console", "$ sasc run \\\n    --out x\nprinted\n$ make test\n", None)
    split = lambda commands: [(line, shlex.split(c, comments=True)) for line, c in commands]  # noqa: E731
    assert split(shell_commands(block)) == [(2, ["sasc", "run", "--out", "x"]), (5, ["make", "test"])]
    block = Block(10, "sh", "# comment\nsasc run --out a  # note\n\nmake docs\n", None)
    assert split(shell_commands(block)) == [(12, ["sasc", "run", "--out", "a"]), (14, ["make", "docs"])]


# Docstrings are docs too (the API reference renders them): their examples run the same way.

def _docstrings():
    """(where, docstring) of every sasc module and of every class, function and method defined in one."""
    import importlib
    import inspect
    import pkgutil

    import sasc

    for info in pkgutil.iter_modules(sasc.__path__):
        module = importlib.import_module(f"sasc.{info.name}")
        yield f"sasc.{info.name}", inspect.getdoc(module) or ""
        for name, obj in vars(module).items():
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or getattr(obj, "__module__", "") != module.__name__:
                continue
            yield f"sasc.{info.name}.{name}", inspect.getdoc(obj) or ""
            if inspect.isclass(obj):
                for member, value in vars(obj).items():
                    if inspect.isfunction(value) or isinstance(value, (classmethod, staticmethod, property)):
                        target = value.fget if isinstance(value, property) else getattr(value, "__func__", value)
                        yield f"sasc.{info.name}.{name}.{member}", inspect.getdoc(target) or ""
    yield "sasc", inspect.getdoc(sasc) or ""


def docstring_examples(doc: str) -> list[str]:
    """The literal blocks of a docstring: the indented lines after a paragraph that ends in ``::``
    (reStructuredText), dedented; doctest (``>>>``) and ``.. code-block::`` are refused by the test."""
    import textwrap

    lines, blocks, i = doc.splitlines(), [], 0
    while i < len(lines):
        if lines[i].rstrip().endswith("::") and not lines[i].lstrip().startswith(".."):
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            start = j
            while j < len(lines) and (not lines[j].strip() or lines[j].startswith((" ", "\t"))):
                j += 1
            blocks.append(textwrap.dedent("\n".join(lines[start:j])).strip("\n"))
            i = j
        else:
            i += 1
    return [b for b in blocks if b]


def test_docstring_examples_run(tmp_path, monkeypatch, agg):
    monkeypatch.chdir(tmp_path)
    ran = 0
    for where, doc in _docstrings():
        assert ">>>" not in doc and ".. code-block::" not in doc, (
            f"{where}: write docstring examples as a `::` literal block (the docs-code test runs those)")
        for code in docstring_examples(doc):
            try:
                exec(compile(code, f"<docstring of {where}>", "exec"), {"__name__": "__docs__"})
            except Exception as exc:
                raise AssertionError(f"{where}: the docstring's example failed: {type(exc).__name__}: {exc}\n{code}") from exc
            ran += 1
    assert ran >= 1  # sasc's own docstring has one


def test_docstring_examples_are_the_indented_blocks_after_double_colons():
    doc = "Intro::\n\n    a = 1\n    b = a + 1\n\nText after.\n\nMore::\n\n    c = 3\n"
    assert docstring_examples(doc) == ["a = 1\nb = a + 1", "c = 3"]
    assert docstring_examples("No example: just prose.") == []
