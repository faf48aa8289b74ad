"""Process helpers for the tests that start real fleets."""

from __future__ import annotations

from pathlib import Path


def processes_of(run_id: str) -> list[int]:
    """PIDs of live (not zombie) processes whose command line names this run."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().split(") ")[-1][0]
        except OSError:
            continue
        if run_id.encode() in cmdline and state != "Z":
            pids.append(int(entry.name))
    return pids
