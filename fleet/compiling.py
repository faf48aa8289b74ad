"""Saying so when a process compiles its numba kernels, so that nobody waits on a compile in silence.

Every kernel is ``cache=True``: a process loads it from numba's cache on disk, in milliseconds, unless
the cache does not have it (the first run after an install, or after a kernel's source changed), and
then numba compiles it, a second or more each. The controllers and the simulator warm up before tick
0 (``docs/architecture.md``, "Processes"), so on a cold cache tick 0 waits for their compiles: tens
of seconds on a loaded machine. :func:`watch_compiles` counts numba's compilations during a warm-up
through numba's own event API (its ``numba:compile`` event fires for a compilation and never for a load
from the cache, so a warm cache says nothing) and says so on the process's log, at the first, then at
most once a second, and when the warm-up is done::

    compiling kernels (first run only): 0 compiled
    compiling kernels (first run only): 12 compiled
    compiled 25 kernels in 21.3 s

The launcher reads those lines from its children's logs until tick 0 (:func:`parse`) and shows the
count beside its progress bar (:mod:`fleet.tools.run.warmup`).
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

COMPILING = "compiling kernels (first run only)"
EVERY_S = 1.0  # at most one progress line a second

_PROGRESS = re.compile(re.escape(COMPILING) + r": (\d+) compiled")
_DONE = re.compile(r"compiled (\d+) kernels in ([0-9.]+) s")


@dataclass
class CompileCount:
    """What a warm-up compiled so far: ``compiled`` kernels, ``done`` once the warm-up is over."""

    compiled: int = 0
    started: bool = False
    done: bool = False
    seconds: float = 0.0


def parse(line: str) -> CompileCount | None:
    """The count a log line of :func:`watch_compiles` gives, or None for any other line."""
    if m := _DONE.search(line):
        return CompileCount(int(m.group(1)), True, True, float(m.group(2)))
    if m := _PROGRESS.search(line):
        return CompileCount(int(m.group(1)), True)
    return None


@contextmanager
def watch_compiles(say: Callable[[str], None]) -> Iterator[CompileCount]:
    """Count numba's compilations inside the ``with``; ``say`` the lines of the module docstring
    (nothing at all when every kernel came from the cache)."""
    from numba.core import event

    count = CompileCount()
    t0 = time.monotonic()
    last_said = [0.0]

    class Listener(event.Listener):  # type: ignore[misc]
        def on_start(self, event: Any) -> None:
            if not count.started:
                count.started = True
                say(f"{COMPILING}: {count.compiled} compiled")
                last_said[0] = time.monotonic()

        def on_end(self, event: Any) -> None:
            count.compiled += 1
            now = time.monotonic()
            if now - last_said[0] >= EVERY_S:
                say(f"{COMPILING}: {count.compiled} compiled")
                last_said[0] = now

    with event.install_listener("numba:compile", Listener()):
        yield count
    count.done = True
    count.seconds = time.monotonic() - t0
    if count.started:
        say(f"compiled {count.compiled} kernels in {count.seconds:.1f} s")
