"""What every fleet process does the same way: command-line plumbing, logging, and exit codes.

A process is started by the launcher as ``python -m <package> --config FILE --run-id ID --connect EP``.
It exits 0 when the run is over, 2 on a bad config (one line on stderr, before touching the network),
and 1 on any other failure. It also exits when its parent (the launcher) goes away, so no process is
ever left behind.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_CONFIG = 2


def base_parser(prog: str, description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=description)
    p.add_argument("--config", required=True, help="fleet config YAML")
    p.add_argument("--run-id", required=True, help="run id: keys live under fleet/<run-id>/")
    p.add_argument("--connect", required=True, help="zenoh router endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--log-level", default=os.environ.get("FLEET_LOG_LEVEL", "INFO"), help="logging level")
    return p


def setup_logging(name: str, level: str) -> logging.Logger:
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format=f"%(asctime)s {name} %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    return logging.getLogger(name)


class StopFlag:
    """Set by SIGTERM/SIGINT, or when the parent process goes away."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.reason = ""
        self._ppid = os.getppid()

    def install(self) -> StopFlag:
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.set(signal.Signals(signum).name)

    def set(self, reason: str) -> None:
        if not self._event.is_set():
            self.reason = reason
            self._event.set()

    def __bool__(self) -> bool:
        if not self._event.is_set() and os.getppid() != self._ppid:
            self.set("parent exited")
        return self._event.is_set()


def run_main(fn: Callable[[], int]) -> None:
    """Run ``fn`` and exit with its code; a KeyboardInterrupt is a clean stop.

    With ``FLEET_PROFILE=DIR`` in the environment the process runs under cProfile and writes
    ``DIR/<prog>-<pid>.prof`` (read it with ``python -m pstats``), for finding where a tick goes.
    """
    profile_dir = os.environ.get("FLEET_PROFILE")
    profiler = None
    if profile_dir:
        import cProfile

        profiler = cProfile.Profile()
        profiler.enable()
    try:
        code = fn()
    except KeyboardInterrupt:
        code = EXIT_OK
    finally:
        if profiler is not None and profile_dir:
            profiler.disable()
            os.makedirs(profile_dir, exist_ok=True)
            name = os.path.basename(sys.argv[0]).replace(".py", "") or "fleet"
            profiler.dump_stats(os.path.join(profile_dir, f"{name}-{os.getpid()}.prof"))
    sys.exit(code)
