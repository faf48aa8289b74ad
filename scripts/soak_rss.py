"""Soak: a long lockstep demo run, with the resident memory of every process at 20 % and 100 % of it.

    .venv/bin/python scripts/soak_rss.py                    # 15,000 ticks (sim.duration_s=1500)
    .venv/bin/python scripts/soak_rss.py --duration-s 300   # shorter

Starts ``fleet run configs/demo.yaml`` through ``--connect`` to a zenoh router this script owns, follows
the run's ``clock`` from its own client, and reads ``VmRSS`` from ``/proc/<pid>/status`` of the launcher
and every process whose command line names the run id when the clock passes 20 % and (just before the
end) 100 % of the run's ticks. Prints one line per process and the growth, and the run's summary; exits
1 if the run failed or any process grew by more than ``--max-growth-mb``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet import wire  # noqa: E402
from fleet.bus import EmbeddedRouter, Inbox, Message, ZenohBus  # noqa: E402
from fleet.keys import Keys  # noqa: E402
from fleet.proto import fleet_pb2 as pb  # noqa: E402


def rss_of_run(run_id: str, launcher_pid: int) -> dict[str, int]:
    """kB of VmRSS per process of the run, named by the tail of its command line."""
    out: dict[str, int] = {}
    me = {os.getpid(), os.getppid()}  # this script and whatever started it name the run id too
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) in me:
            continue
        try:
            argv = [a.decode() for a in (entry / "cmdline").read_bytes().split(b"\0") if a]
            status = (entry / "status").read_text()
        except OSError:
            continue
        if int(entry.name) != launcher_pid and run_id not in argv:
            continue
        if int(entry.name) == launcher_pid:
            name = "launcher"
        elif "--robot" in argv:
            name = f"controller {argv[argv.index('--robot') + 1]}"
        else:
            name = next((a.split(".")[-1] for a in argv[1:3] if not a.startswith("-")), argv[0])
        rss = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS:")), 0)
        out[name] = rss
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "demo.yaml"))
    ap.add_argument("--duration-s", type=float, default=1500.0, help="sim seconds (dt 0.1 s: 10 ticks each)")
    ap.add_argument("--max-growth-mb", type=float, default=50.0)
    ap.add_argument("--run-id", default=f"soak-{int(time.time())}")
    args = ap.parse_args()
    ticks = round(args.duration_s * 10)
    marks = {"20 %": int(0.2 * ticks), "100 %": ticks - 2}
    samples: dict[str, dict[str, int]] = {}
    t0 = time.monotonic()
    with EmbeddedRouter() as router, ZenohBus(router.endpoint) as bus:
        clock = Inbox()
        bus.subscribe(Keys(args.run_id).clock, clock)
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "fleet.tools",
                "run",
                args.config,
                "--run-id",
                args.run_id,
                "--no-progress",
                "--connect",
                router.endpoint,
                "--set",
                f"sim.duration_s={args.duration_s}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=ROOT,
        )
        pending = sorted(marks.items(), key=lambda kv: kv[1])
        while pending and proc.poll() is None:
            item = clock.get(0.5)
            if not isinstance(item, Message):
                continue
            tick = wire.decode(pb.Clock, item.payload).tick
            while pending and tick >= pending[0][1]:
                label, _ = pending.pop(0)
                samples[label] = rss_of_run(args.run_id, proc.pid)
                print(
                    f"{label} (tick {tick}, {time.monotonic() - t0:.0f} s wall): {samples[label]}", flush=True
                )
        out, _ = proc.communicate()
    print(out)
    code = proc.returncode
    if len(samples) == 2:
        print(f"{'process':<16} {'RSS at 20 %':>12} {'RSS at 100 %':>13} {'growth':>9}")
        for name in sorted(samples["100 %"]):
            a, b = samples["20 %"].get(name, 0), samples["100 %"][name]
            print(f"{name:<16} {a / 1024:>9.1f} MB {b / 1024:>10.1f} MB {(b - a) / 1024:>+6.1f} MB")
            if (b - a) / 1024 > args.max_growth_mb:
                code = code or 1
    else:
        code = code or 1
    return code


if __name__ == "__main__":
    sys.exit(main())
