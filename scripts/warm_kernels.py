"""Fill numba's cache with the kernels a config's simulator and searchers call, before a test suite.

``make test`` runs this before the suite's workers start fleets side by side, which on a fresh clone
would otherwise each compile the same kernels. The simulator's warm-up and a searcher's
(``simserver.build.warm_for``, ``controller.warmup.warm_for``: what each process runs before its tick
0, a searcher's with its teammates' paths too) run side by side, one process each, so the two compile
on two cores. Where the cache has them already, it loads them in a fraction of a second.

    python scripts/warm_kernels.py configs/demo.yaml
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from fleet.tools.run.standing import WARM_UPS as WARM_UP_OF

if TYPE_CHECKING:
    from fleet.config import FleetConfig

ROOT = Path(__file__).resolve().parents[1]
WARM_UPS = tuple(WARM_UP_OF.values())  # the modules whose warm_for a standing fork server runs


def load(config: str) -> FleetConfig | None:
    """The config, or None once its error (one line) is said."""
    from fleet.config import ConfigError, load_config

    try:
        return load_config(config)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", help="the config whose processes' kernels to compile")
    parser.add_argument("--only", choices=WARM_UPS, help="one warm-up, in this process")
    args = parser.parse_args()
    cfg = load(args.config)  # checked here too: a bad config is one line, not one from each warm-up
    if cfg is None:
        return 2
    if args.only:
        importlib.import_module(args.only).warm_for(cfg)
        return 0
    procs = [
        subprocess.Popen([sys.executable, __file__, args.config, "--only", module], cwd=ROOT)
        for module in WARM_UPS
    ]
    return max(proc.wait() for proc in procs)


if __name__ == "__main__":
    sys.exit(main())
