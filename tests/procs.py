"""Process helpers for the tests that start real fleets."""

from __future__ import annotations

from pathlib import Path


def processes_of(run_id: str, config: Path) -> list[int]:
    """PIDs of live (not zombie) processes whose command line names this run and this config file.

    Both, so that another test session on the same machine running a fleet with the same run id is
    never mistaken for a process this test left behind.
    """
    marker = str(config.resolve()).encode()
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            state = (entry / "stat").read_text().split(") ")[-1][0]
        except OSError:
            continue
        if run_id.encode() in cmdline and marker in cmdline and state != "Z":
            pids.append(int(entry.name))
    return pids
