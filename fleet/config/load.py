"""Loading a config file, and writing the resolved config back out.

:func:`load_config` is the package's front door: read the file (:mod:`fleet.config.yamlio`), apply the
``--set`` overrides (:mod:`fleet.config.overrides`), validate (:mod:`fleet.config.validate`) and check
against the map (:mod:`fleet.config.mapcheck`). :func:`write_resolved` writes the result as a standalone
file for the processes of a run; :func:`to_dict` and :func:`dump_resolved` give it as plain data and
as the canonical YAML stored in every log.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from fleet.config.errors import ConfigError
from fleet.config.mapcheck import check_against_map
from fleet.config.overrides import apply_overrides
from fleet.config.schema import FleetConfig, plain
from fleet.config.validate import parse_config
from fleet.config.yamlio import read_yaml


def load_config(path: str | Path, overrides: Sequence[str] = (), *, check_map: bool = True) -> FleetConfig:
    """Read, validate and (by default) check a fleet config against its map. Raises ConfigError.

    ``overrides`` are ``PATH=VALUE`` strings (``fleet run --set``), applied to the file's mapping before
    validation (:func:`apply_overrides`); the returned config records them in ``overrides``.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(p, "", "no such file", "check the path of the config file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(p, "", f"cannot read it ({exc})", "make it a readable UTF-8 YAML file") from None
    try:
        data = read_yaml(text, p)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "somewhere"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(p, "", f"YAML syntax error at {where}: {problem}", "fix the YAML syntax") from None
    data = apply_overrides(data, overrides, p)
    cfg = parse_config(data if data is not None else {}, p)
    cfg = dataclasses.replace(cfg, overrides=tuple(overrides))
    if check_map:
        check_against_map(cfg)
    return cfg


#: libyaml's emitter where PyYAML has it: the same text as PyYAML's own (tests/test_config_yaml.py
#: holds them to it for every shipped config), in a fifth of the time
SafeDumper: type[yaml.SafeDumper] = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def dump_yaml(data: dict[str, Any]) -> str:
    """``data`` as canonical YAML: sorted keys, block style (what ``yaml.safe_dump`` writes)."""
    return yaml.dump(data, Dumper=SafeDumper, sort_keys=True, default_flow_style=False)


def write_resolved(cfg: FleetConfig, folder: str | Path) -> Path:
    """Write the resolved config as a standalone file ``folder/<config stem>.yaml`` and return its path.

    This is how a run with ``--set`` overrides reaches its processes, which each read a config file: the
    file holds every value (defaults filled in, overrides applied) and the map as an absolute path, so it
    loads from any folder to the same config. A comment header names the source file and the overrides.
    """
    data = to_dict(cfg)
    data["map"]["path"] = str(cfg.map_path)
    header = [f"# resolved from {cfg.source}"] + [f"#   --set {o}" for o in cfg.overrides]
    out = Path(folder) / f"{Path(cfg.source).stem or 'fleet'}.yaml"
    out.write_text("\n".join(header) + "\n" + dump_yaml(data), encoding="utf-8")
    return out


def to_dict(cfg: FleetConfig) -> dict[str, Any]:
    """The resolved config as plain data (defaults filled in), e.g. for MCAP metadata."""
    out = dataclasses.asdict(cfg)
    out.pop("source", None)
    out.pop("overrides", None)
    out["robots"] = out.pop("roster") or out["robots"]  # every robot listed; sim.team_size picks the first k
    if not out["targets"]:
        del out["targets"]  # one target: the config as it always was
    return typing.cast(dict[str, Any], plain(out))


def dump_resolved(cfg: FleetConfig) -> str:
    """The resolved config as canonical YAML (sorted keys), the form stored in every log."""
    return dump_yaml(to_dict(cfg))
