"""``fleet experiment --cluster ADDRESS``: the trials as tasks on a dask.distributed cluster.

Each task carries everything its fleet reads from a file (:class:`ShippedConfig`): the trial's resolved
config (its overrides applied and every default filled in, as the launcher would write it for its
processes) and the map it names, the map's YAML and its image as bytes. The worker writes them to a
temporary folder of its own and runs the trial there (:func:`run_shipped`): the same trial function
as a local run (:func:`fleet.tools.experiments.runner.run_trial`), so the same rows, and no path of the
submitter's (its checkout, its working directory, its config files) needs to exist on the worker. A
worker needs this package installed at the submitter's version and the tools extra; docs/cluster.md
says the rest. The scheduler's dashboard link is printed as the cluster is reached (the dashboard needs
bokeh where the scheduler runs, which the tools extra installs).
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import yaml

from fleet.config import FleetConfig, load_config, to_dict

MAPS = "maps"  # the shipped map's folder, beside the shipped config


@dataclass(frozen=True)
class ShippedConfig:
    """A trial's config and its map, as data: ``name`` is the config's file name, ``text`` its YAML
    (``map.path`` relative to it, under :data:`MAPS`), ``files`` the map's files by relative path."""

    name: str
    text: str
    files: tuple[tuple[str, bytes], ...]

    def write(self, folder: Path) -> Path:
        """Write the config and its map under ``folder``; returns the config's path."""
        for rel, data in self.files:
            target = folder / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        path = folder / self.name
        path.write_text(self.text, encoding="utf-8")
        return path


def map_files(map_yaml: Path) -> tuple[tuple[str, bytes], ...]:
    """The map's YAML and image under :data:`MAPS`: verbatim when the YAML names its image by a path
    below itself, else with ``image`` set to the image's file name beside it."""
    from fleet.maps import load_map

    image = load_map(map_yaml).image_path  # checks the pair as a run would
    named = PurePosixPath(str(yaml.safe_load(map_yaml.read_text(encoding="utf-8"))["image"]))
    text = map_yaml.read_bytes()
    if named.is_absolute() or ".." in named.parts:
        data = yaml.safe_load(text)
        named = PurePosixPath(image.name)
        data["image"] = str(named)
        text = yaml.safe_dump(data, sort_keys=False).encode()
    return ((f"{MAPS}/{map_yaml.name}", text), (f"{MAPS}/{named}", image.read_bytes()))


def ship(cfg: FleetConfig, maps: dict[Path, tuple[tuple[str, bytes], ...]] | None = None) -> ShippedConfig:
    """``cfg`` (loaded with its trial's overrides) as a :class:`ShippedConfig`; ``maps`` caches the map
    files by path across the trials of an experiment."""
    maps = maps if maps is not None else {}
    map_yaml = cfg.map_path.resolve()
    if map_yaml not in maps:
        maps[map_yaml] = map_files(map_yaml)
    data = to_dict(cfg)
    data["map"]["path"] = f"{MAPS}/{map_yaml.name}"
    header = [f"# resolved from {cfg.source}"] + [f"#   --set {o}" for o in cfg.overrides]
    body = yaml.safe_dump(data, sort_keys=True, default_flow_style=False)
    return ShippedConfig(
        f"{Path(cfg.source).stem or 'fleet'}.yaml", "\n".join(header) + "\n" + body, maps[map_yaml]
    )


RunTrial = Callable[[Any, str, "str | None"], list[dict[str, Any]]]
"""How a trial runs (:func:`fleet.tools.experiments.runner.run_trial`, handed in by the runner, which
stands above this module): (trial, config path, log folder or None) -> its rows."""


def run_shipped(
    trial: Any, shipped: ShippedConfig, log_dir: str | None, run: RunTrial
) -> list[dict[str, Any]]:
    """A task: write ``shipped`` to a temporary folder on this machine and run ``trial`` (a
    :class:`fleet.tools.experiments.runner.Trial`; its overrides are in the config already) with ``run``."""
    with tempfile.TemporaryDirectory(prefix="fleet-task-") as tmp:
        config = shipped.write(Path(tmp))
        return run(dataclasses.replace(trial, overrides=()), str(config), log_dir)


def dashboard(client: Any) -> str:
    """The scheduler's dashboard link, or why there is none."""
    try:
        link = client.dashboard_link
    except (KeyError, AttributeError):
        link = None
    return link or "none (the scheduler serves one only where bokeh is installed: pip install bokeh)"


def run_on_cluster(
    trials: Sequence[Any],
    base: str,
    logs: str | None,
    address: str,
    say: Callable[[str], None],
    run: RunTrial,
    logs_of: Callable[[str | None, Any], str | None],
) -> Iterator[list[dict[str, Any]]]:
    """Every trial as a task on the scheduler at ``address``, run there by ``run``; their rows as they
    finish. ``logs_of(logs, trial)`` names a trial's log folder; ``say`` hears the cluster's workers and
    its dashboard link once it is reached."""
    from distributed import Client, as_completed

    with Client(address) as client:
        workers = len(client.scheduler_info(n_workers=-1).get("workers", {}))
        say(
            f"cluster {address}: {workers} worker{'' if workers == 1 else 's'}; dashboard {dashboard(client)}"
        )
        maps: dict[Path, tuple[tuple[str, bytes], ...]] = {}
        futures = [
            client.submit(
                run_shipped, t, ship(load_config(base, t.overrides), maps), logs_of(logs, t), run, pure=False
            )
            for t in trials
        ]
        try:
            for f in as_completed(futures):
                yield f.result()
        except BaseException:
            client.cancel(futures)
            raise
