"""A reusable fleet's server: ``python -m fleet.tools.run.pool_server --log-dir DIR``.

It keeps one :class:`~fleet.tools.run.pool.ProcessPool` and reads one trial per JSON line on stdin,
runs it on the pool's processes as ``fleet run CONFIG --set ... --run-id ID`` would, and answers with one
JSON line on stdout (the protocol is in :mod:`fleet.tools.run.pool`). EOF on stdin closes the pool;
SIGINT stops the running trial's fleet, answers for it and closes the pool.
"""

from __future__ import annotations

import argparse
import io
import json
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

from fleet.config import ConfigError, load_config, write_resolved
from fleet.proc import EXIT_CONFIG, EXIT_FAILED
from fleet.tools.run.launcher import Launcher
from fleet.tools.run.options import RunOptions
from fleet.tools.run.pool import ProcessPool


def run_pooled(request: dict[str, Any], pool: ProcessPool) -> tuple[int, str]:
    """One trial on the pool's processes, as ``fleet run CONFIG --set ... --run-id ID`` would run it:
    its exit code and, for a failed one, why (one line)."""
    try:
        config = str(request["config"])
        sets = [str(s) for s in request.get("sets", [])]
        run_id = str(request["run_id"])
    except (KeyError, TypeError) as exc:
        return EXIT_CONFIG, f"a malformed trial request: {exc}"
    try:
        cfg = load_config(config, sets)
    except ConfigError as exc:
        return EXIT_CONFIG, str(exc)
    err = io.StringIO()
    with tempfile.TemporaryDirectory(prefix="fleet-pool-") as folder:
        path = write_resolved(cfg, folder)
        options = RunOptions(cfg=cfg, config_path=path, run_id=run_id)
        launcher = Launcher(options, pool=pool, err=err)
        try:
            result = launcher.run()
        except Exception as exc:  # the router or the bus would not start: this trial fails, the pool goes on
            return EXIT_FAILED, f"{type(exc).__name__}: {exc}"
    sys.stderr.write(err.getvalue())
    return result.code, "; ".join(result.failures)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m fleet.tools.run.pool_server", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--log-dir", required=True, help="where the pooled processes' own logs go")
    args = p.parse_args(argv)
    pool = ProcessPool(Path(args.log_dir))
    interrupted = False

    def on_sigint(_signum: int, _frame: object) -> None:
        nonlocal interrupted
        interrupted = True

    try:
        for line in sys.stdin:
            if not line.strip():
                continue
            try:
                request = json.loads(line)
                if not isinstance(request, dict):
                    raise ValueError("not an object")
            except ValueError as exc:
                print(
                    json.dumps({"run_id": None, "code": EXIT_CONFIG, "why": f"malformed: {exc}"}), flush=True
                )
                continue
            code, why = run_pooled(request, pool)
            print(json.dumps({"run_id": request.get("run_id"), "code": code, "why": why}), flush=True)
            if code == 130:  # the trial was interrupted: the pool ends with it
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        signal.signal(signal.SIGINT, on_sigint)  # a second Ctrl-C must not cut the close short
        pool.close()
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
