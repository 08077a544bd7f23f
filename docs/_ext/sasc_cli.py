"""A Sphinx directive that writes the command line's help, taken from the parser at build time.

``.. sasc-cli::`` (in MyST: a ```{sasc-cli} fence) with an optional argument, the subcommand
(``run``, ``compare``, ...; none: ``sasc --help``), becomes a literal block holding exactly what
``sasc [command] --help`` prints, at a fixed width of 100 columns. The page therefore says what the
installed ``sasc`` accepts, and a new option appears in the docs without anyone editing them.
"""

from __future__ import annotations

import contextlib
import io
import os

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

WIDTH = 100


def help_text(command: str | None = None) -> str:
    """What ``sasc [command] --help`` prints, at WIDTH columns."""
    from sasc.cli import main

    argv = ([command] if command else []) + ["--help"]
    out = io.StringIO()
    columns = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(WIDTH + 2)  # argparse wraps at the terminal width less 2
    try:
        with contextlib.redirect_stdout(out):
            try:
                main(argv)
            except SystemExit as exc:
                if exc.code not in (0, None):
                    raise RuntimeError(f"sasc {' '.join(argv)} exited with {exc.code}") from None
    finally:
        if columns is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = columns
    return out.getvalue().rstrip() + "\n"


class SascCliDirective(SphinxDirective):
    optional_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        command = self.arguments[0] if self.arguments else None
        text = help_text(command)
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return [block]


def setup(app):  # noqa: ANN001, ANN201 (Sphinx's extension entry point)
    app.add_directive("sasc-cli", SascCliDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
