"""The ``fleet`` command's entry point: the CLI, with a Ctrl-C at any moment (even while the CLI's own
imports load, which takes seconds on a loaded machine) ending it with exit 130 and one line, never a
traceback."""

from __future__ import annotations

import sys


def main() -> int:
    try:
        from fleet.tools.cli import main as cli

        return cli()
    except KeyboardInterrupt:
        print("fleet: interrupted", file=sys.stderr, flush=True)
        return 130
