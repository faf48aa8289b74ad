"""The example configs, maps and experiment files, shipped inside the package.

``configs/`` (the demo, the paper's B1 office and B2 building, their maps under ``configs/maps/``) and
``experiments/`` (the paper's experiments, each naming its base config as ``../configs/<name>.yaml``)
are package data, so an installed fleet has them wherever it runs; the repository's top-level
``configs`` and ``experiments`` are links to these two folders, so ``configs/demo.yaml`` works in a
checkout as before. ``fleet examples DIR`` copies them out (:func:`write_examples`), keeping the layout
the experiments' relative paths need, and the benchmarks take their default map and config from here
(:data:`MAPS`, :data:`CONFIGS`) rather than from a checkout.
"""

from __future__ import annotations

import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parent
CONFIGS = ROOT / "configs"
MAPS = CONFIGS / "maps"
EXPERIMENTS = ROOT / "experiments"

# What ships, relative to ROOT; pyproject.toml's package-data lists the same globs under fleet/examples/.
PATTERNS = (
    "configs/*.yaml",
    "configs/maps/*.yaml",
    "configs/maps/*.png",
    "configs/maps/*.pgm",  # none today; a ROS map as map_server saves it would ship too
    "experiments/*.yaml",
)


class ExamplesExistError(Exception):
    """A file ``write_examples`` would overwrite is already there (and ``force`` is off). One line."""


def files() -> list[Path]:
    """Every example file, relative to :data:`ROOT` (``configs/demo.yaml``, ``configs/maps/...``, ...)."""
    return sorted({p.relative_to(ROOT) for pattern in PATTERNS for p in ROOT.glob(pattern) if p.is_file()})


def write_examples(dest: str | Path, *, force: bool = False) -> list[Path]:
    """Copy every example file under ``dest`` (made if missing) and return the paths written.

    Nothing is written when any of them exists already, unless ``force``: then they are overwritten.
    """
    out = Path(dest)
    todo = [(ROOT / rel, out / rel) for rel in files()]
    there = [target for _src, target in todo if target.exists()]
    if there and not force:
        more = f" (and {len(there) - 1} more)" if len(there) > 1 else ""
        raise ExamplesExistError(
            f"fleet examples {dest}: {there[0]} exists{more}; give a new folder, or --force to overwrite"
        )
    for src, target in todo:
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
    return [target for _src, target in todo]
