"""What the fleet's processes say of their warm-up, read from their logs until tick 0.

A controller or the simulator that compiles numba kernels (a cold cache: the first run after an
install or after a kernel changed) says so on its log as it goes (:mod:`fleet.compiling`), and tick 0
waits for it. :class:`WarmupWatch` reads the new whole lines of each such child's log, a few times a
second until tick 0, and keeps each one's newest count, so the launcher can show
``compiling kernels (first run only): 23 compiled`` beside its progress bar, or say it in a line
without one, instead of sitting at 0 % in silence. A warm cache writes no such line, and nothing is
said.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from fleet.compiling import COMPILING, CompileCount, parse
from fleet.tools.run.children import Child, person

LOOK_S = 0.5  # how often the launcher reads the logs before tick 0
ROLES = ("controller", "simserver")  # the processes that warm up before tick 0


class WarmupWatch:
    """The compile counts the children's logs give (:meth:`poll` reads what is new)."""

    def __init__(self, children: Sequence[Child]) -> None:
        self.children = [c for c in children if c.role in ROLES]
        self.offsets: dict[str, int] = {}
        self.counts: dict[str, CompileCount] = {}
        self.next_look = 0.0
        self.said = False  # without a bar: the one line said
        self.over = False  # tick 0 came and the summary (if any) is said

    def show(self, bar: Any, say: Callable[[str], None], tick0: bool) -> None:
        """Until tick 0, every :data:`LOOK_S`: the fleet's count beside ``bar`` (redrawn, so its clock
        moves) or, with no bar, one line saying that tick 0 waits for compiles; once ``tick0`` has come,
        the summary line (if anything compiled) and nothing more. ``say`` adds the speaker's name."""
        now = time.monotonic()
        if self.over or (not tick0 and now < self.next_look):
            return
        self.next_look = now + LOOK_S
        changed = self.poll()
        if tick0:
            self.over = True
            if self.started:
                if bar is not None:
                    bar.set_postfix_str("")
                say(self.summary())
        elif bar is not None and self.started:
            if changed:
                bar.set_postfix_str(self.status())
            else:
                bar.refresh()
        elif self.started and not self.said:
            self.said = True
            say(f"{COMPILING}; tick 0 waits for them")

    def poll(self) -> bool:
        """Read each log's new whole lines; True when a count changed."""
        changed = False
        for c in self.children:
            start = self.offsets.get(c.process, 0)
            try:
                with open(c.log_path, "rb") as f:
                    f.seek(start)
                    data = f.read()
            except OSError:
                continue
            whole = data[: data.rfind(b"\n") + 1]
            self.offsets[c.process] = start + len(whole)
            for line in whole.decode(errors="replace").splitlines():
                count = parse(line)
                if count is not None:
                    self.counts[c.process] = count
                    changed = True
        return changed

    @property
    def started(self) -> bool:
        """Whether any process compiled (its cache was cold)."""
        return bool(self.counts)

    @property
    def compiled(self) -> int:
        return sum(c.compiled for c in self.counts.values())

    @property
    def compiling(self) -> list[str]:
        """The processes still compiling, as a person names them."""
        return [person(p) for p, c in sorted(self.counts.items()) if not c.done]

    def status(self) -> str:
        """``compiling kernels (first run only): 23 compiled``, the whole fleet's count so far."""
        return f"{COMPILING}: {self.compiled} compiled"

    def summary(self) -> str:
        """The line for the end of the wait: how many, and how long the longest warm-up took."""
        seconds = max((c.seconds for c in self.counts.values()), default=0.0)
        return (
            f"compiled {self.compiled} kernels in {len(self.counts)} processes (first run only: numba "
            f"caches them){f', the longest in {seconds:.0f} s' if seconds else ''}"
        )
