"""A full disk gives its reason: the recorder's ``no space left on device`` reaches the launcher's output
(its own log is on the same full disk, so the reason travels as its exit code), the run exits 1, and
the log is readable up to its last complete chunk.

The disk is a 1 MiB tmpfs mounted by the test itself (root only, as CI runs); the demo's 60 s log is
about 3 MiB.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.tools.formats.mcaplog import LogReport, iter_log

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(os.geteuid() != 0, reason="mounting a small tmpfs needs root"),
]


SETS = ("--set", "sim.duration_s=60", "--set")


def test_a_full_disk_is_named_and_the_log_reads_to_its_last_chunk(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(disk)], check=True)
    try:
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "fleet",
                "run",
                str(DEMO),
                "--run-id",
                "full",
                "--no-progress",
                *SETS,
                f"logging.dir={disk}",
            ],
            capture_output=True,
            text=True,
            timeout=300,
            cwd=ROOT,
        )
        mcap = disk / "full.mcap"
        assert proc.returncode == 1, proc.stderr
        assert f"{mcap}: no space left on device" in proc.stderr, proc.stderr
        report = LogReport()
        read = sum(1 for _ in iter_log(mcap, report))
        assert read > 1000 and report.truncated  # ticks up to the last complete chunk
    finally:
        subprocess.run(["umount", str(disk)], check=True)
