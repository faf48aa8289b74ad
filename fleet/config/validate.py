"""Validation against the schema: types, ranges, words, unknown keys with a did-you-mean.

:class:`Validator` walks parsed YAML and the dataclasses of :mod:`fleet.config.schema` together, building
the frozen config or raising :class:`ConfigError` at the first problem; :func:`parse_config` runs it
over a whole file and adds the checks that span fields (robot ids, team size, fault targets, the force
subset against the particles). No map is loaded here (that is :mod:`fleet.config.mapcheck`).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fleet.config.errors import ConfigError
from fleet.config.schema import FleetConfig, join_path, settings_of, type_hints
from fleet.keys import valid_chunk

# a ROS 2 topic name: tokens of letters, digits and '_' (not starting with a digit) joined by '/'
_ROS_TOPIC = re.compile(r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_TYPE_NAMES = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


def describe(tp: Any) -> str:
    """A type as an error names it: ``an integer``, ``a mapping``, ``a list``."""
    if tp in _TYPE_NAMES:
        return _TYPE_NAMES[tp]
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    origin = typing.get_origin(tp)
    if origin is tuple:
        return "a list"
    return str(tp)


def did_you_mean(key: str, known: typing.Iterable[str]) -> str:
    """The fix for an unknown key: the closest known key, else the list of known keys."""
    names = list(known)
    close = difflib.get_close_matches(key, names, n=1)
    return f"did you mean '{close[0]}'?" if close else f"known keys: {', '.join(names)}"


class Validator:
    """Builds a section from parsed YAML against the schema, failing with a :class:`ConfigError` at the
    first unknown key, missing key, wrong type, unknown word or number out of range."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, path: str, problem: str, fix: str) -> typing.NoReturn:
        raise ConfigError(self.file, path, problem, fix)

    def build(self, cls: type, data: Any, path: str) -> Any:
        if not isinstance(data, Mapping):
            self.fail(
                path or "(top level)",
                f"expected a mapping, got {type(data).__name__}",
                f"write {path or 'the file'} as 'key: value' lines",
            )
        fields = settings_of(cls)
        for key in data:
            if not isinstance(key, str) or key not in fields:
                self.fail(join_path(path, str(key)), "unknown key", did_you_mean(str(key), fields))
        hints = type_hints(cls)
        kwargs: dict[str, Any] = {}
        for name, f in fields.items():
            sub = join_path(path, name)
            if name not in data:
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                    self.fail(
                        sub, "missing", f"add '{name}:' ({f.metadata.get('help') or describe(hints[name])})"
                    )
                continue
            kwargs[name] = self.value(hints[name], data[name], sub, f.metadata)
        return cls(**kwargs)

    def value(self, tp: Any, raw: Any, path: str, meta: Mapping[str, Any]) -> Any:
        origin = typing.get_origin(tp)
        if origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if raw is None:
                return None
            return self.value(args[0], raw, path, meta)
        if dataclasses.is_dataclass(tp):
            return self.build(typing.cast(type, tp), raw, path)
        if origin is tuple:
            items = typing.get_args(tp)
            if not isinstance(raw, list | tuple):
                self.fail(
                    path, f"expected a list, got {type(raw).__name__} {raw!r}", "write it as a YAML list"
                )
            if len(items) == 2 and items[1] is Ellipsis:
                return tuple(self.value(items[0], item, f"{path}[{i}]", {}) for i, item in enumerate(raw))
            if len(raw) != len(items):
                self.fail(
                    path,
                    f"expected {len(items)} items, got {len(raw)}",
                    f"write a list of {len(items)} numbers",
                )
            return tuple(
                self.value(a, item, f"{path}[{i}]", {})
                for i, (a, item) in enumerate(zip(items, raw, strict=True))
            )
        return self.scalar(tp, raw, path, meta)

    def scalar(self, tp: Any, raw: Any, path: str, meta: Mapping[str, Any]) -> Any:
        ok: bool
        if tp is bool:
            ok = isinstance(raw, bool)
        elif tp is int:
            ok = isinstance(raw, int) and not isinstance(raw, bool)
        elif tp is float:
            ok = isinstance(raw, int | float) and not isinstance(raw, bool)
        elif tp is str:
            ok = isinstance(raw, str)
        else:  # pragma: no cover - schema bug
            raise TypeError(f"unsupported config type {tp}")
        if not ok:
            self.fail(
                path,
                f"expected {describe(tp)}, got {type(raw).__name__} {raw!r}",
                f"write {describe(tp)}" + (f" ({meta['help']})" if meta.get("help") else ""),
            )
        value = float(raw) if tp is float else raw
        if tp is float and not math.isfinite(value):
            self.fail(path, f"{raw!r} is not finite", "write a finite number")
        choices = meta.get("choices")
        if choices and value not in choices:
            close = difflib.get_close_matches(str(value), list(choices), n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            self.fail(
                path,
                f"{value!r} is not one of {', '.join(choices)}",
                f"{hint}use one of {', '.join(choices)}",
            )
        lo, hi = meta.get("lo"), meta.get("hi")
        if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
            rel = ">" if meta.get("lo_open") else ">="
            self.fail(
                path,
                f"{value!r} is out of range",
                f"use a value {rel} {lo:g}" + (f" and <= {hi:g}" if hi is not None else ""),
            )
        if hi is not None and value > hi:
            self.fail(path, f"{value!r} is out of range", f"use a value <= {hi:g}")
        return value


def parse_config(data: Any, source: str | Path) -> FleetConfig:
    """Validate already-parsed YAML; structural checks only (no map loading)."""
    v = Validator(str(source))
    cfg: FleetConfig = v.build(FleetConfig, data, "")
    cfg = dataclasses.replace(cfg, source=str(source))
    if not cfg.robots:
        v.fail("robots", "no robots", "list at least one robot, e.g. '- id: r1'")
    seen: set[str] = set()
    for i, robot in enumerate(cfg.robots):
        if not valid_chunk(robot.id):
            v.fail(
                f"robots[{i}].id", f"{robot.id!r} is not a valid id", "use letters, digits, '_', '-' or '.'"
            )
        if robot.id in seen:
            v.fail(f"robots[{i}].id", f"duplicate id {robot.id!r}", "give every robot its own id")
        seen.add(robot.id)
    if cfg.sim.team_size > len(cfg.robots):
        v.fail(
            "sim.team_size",
            f"{cfg.sim.team_size} exceeds the {len(cfg.robots)} robots listed",
            f"use at most {len(cfg.robots)}, or list more robots",
        )
    k = cfg.sim.team_size or len(cfg.robots)
    cfg = dataclasses.replace(cfg, roster=cfg.robots, robots=cfg.robots[:k])
    processes = ["simserver/sim", "recorder/rec", *(f"controller/{r.id}" for r in cfg.robots)]
    for i, fault in enumerate(cfg.faults.processes):
        if fault.process not in processes:
            v.fail(
                f"faults.processes[{i}].process",
                f"{fault.process!r} is no process of this run",
                f"name one of {', '.join(processes)}",
            )
    cfg = _check_targets(cfg, data, v)
    if cfg.controller.force_subset > cfg.controller.particles:
        v.fail(
            "controller.force_subset",
            f"{cfg.controller.force_subset} exceeds particles ({cfg.controller.particles})",
            "use a subset no larger than controller.particles",
        )
    if cfg.sim.world == "ros" and cfg.sim.mode != "realtime":
        v.fail(
            "sim.world",
            "a world served over ROS 2 ticks on the wall clock",
            "set sim.mode: realtime with sim.world: ros",
        )
    topics: dict[str, str] = {}
    for name in ("odom_topic", "scan_topic", "fiducials_topic", "cmd_vel_topic", "target_topic"):
        template = getattr(cfg.ros, name)
        for robot in cfg.robots if name != "target_topic" else cfg.robots[:1]:
            topic = cfg.ros.topic(template, robot.id)
            if not _ROS_TOPIC.match(topic):
                v.fail(
                    f"ros.{name}",
                    f"{template!r} gives {topic!r}, not a ROS 2 topic name",
                    "write /<name>/<name> with letters, digits and '_' (and {id} for the robot's id)",
                )
            if topic in topics:
                v.fail(
                    f"ros.{name}",
                    f"{topic!r} is also {topics[topic]}'s topic",
                    "give every robot and input its own topic (use {id})",
                )
            topics[topic] = name
    alpha = cfg.controller.mcl_odom_alpha
    if not all(0.0 <= a <= 100.0 for a in alpha):
        v.fail(
            "controller.mcl_odom_alpha",
            f"{list(alpha)} has a value out of range",
            "use four numbers >= 0 and <= 100 (Thrun et al.'s alpha1..alpha4)",
        )
    if cfg.sensors.fiducial.range_max_id_m > cfg.sensors.fiducial.range_max_m:
        v.fail(
            "sensors.fiducial.range_max_id_m",
            "exceeds range_max_m",
            "keep the id range within the detection range",
        )
    return cfg


def _check_targets(cfg: FleetConfig, data: Any, v: Validator) -> FleetConfig:
    """``target:`` or ``targets:`` (several intruders, paper 6.7): one of them (the resolved config writes
    both, ``target`` as the first of ``targets``), every target its own id and fiducial id, waypoints
    where the behaviour needs them. With ``targets`` the config's ``target`` is the first of them."""
    if cfg.targets:
        if isinstance(data, Mapping) and "target" in data and cfg.target != cfg.targets[0]:
            v.fail("target", "given beside targets", "list every intruder under targets: and drop target:")
        cfg = dataclasses.replace(cfg, target=cfg.targets[0])
    name = "targets[{}]" if cfg.targets else "target"
    ids: set[str] = set()
    fids: set[int] = set()
    for i, t in enumerate(cfg.target_list):
        where = name.format(i)
        if not valid_chunk(t.id):
            v.fail(f"{where}.id", f"{t.id!r} is not a valid id", "use letters, digits, '_', '-' or '.'")
        if t.id in ids:
            v.fail(f"{where}.id", f"duplicate id {t.id!r}", "give every target its own id")
        if t.fiducial_id in fids:
            v.fail(
                f"{where}.fiducial_id",
                f"duplicate fiducial id {t.fiducial_id}",
                "give every target its own fiducial_id (the searchers tell them apart by it)",
            )
        ids.add(t.id)
        fids.add(t.fiducial_id)
        if t.behaviour == "waypoints" and not t.waypoints:
            v.fail(
                f"{where}.waypoints",
                "behaviour 'waypoints' needs waypoints",
                "add 'waypoints: [[x_m, y_m], ...]'",
            )
        if cfg.multi_target and t.behaviour == "none":
            v.fail(f"{where}.behaviour", "'none' in a list of targets", "leave that target out of targets:")
    return cfg
