"""The ``fleet`` command's entry point: the CLI, with a Ctrl-C at any moment (even while the CLI's own
imports load, which takes seconds on a loaded machine) ending it with exit 130 and one line, never a
traceback. The command exits as every fleet process does (:func:`fleet.proc.exit_process`): its own
ending done, without the interpreter's teardown of the modules it loaded."""

from __future__ import annotations

import sys


def main() -> int:
    try:
        from fleet.tools.cli import main as cli

        code = cli()
    except KeyboardInterrupt:
        print("fleet: interrupted", file=sys.stderr, flush=True)
        code = 130
    try:
        from fleet.proc import exit_process
    except KeyboardInterrupt:
        return code
    exit_process(code)
