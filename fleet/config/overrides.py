"""``--set PATH=VALUE``: overrides applied to a config file's mapping before it is validated.

:func:`apply_overrides` walks each path (``sim.seed``, ``robots[0].start.x_m``) through the schema, so
that a typo is an unknown key with a did-you-mean, and sets the value read as YAML; the result goes
through the same validator as the file, so an override is checked exactly as the value written there.
"""

from __future__ import annotations

import copy
import dataclasses
import re
import types
import typing
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from fleet.config.errors import ConfigError
from fleet.config.schema import FleetConfig, join_path, plain, settings_of, type_hints
from fleet.config.validate import describe, did_you_mean
from fleet.config.yamlio import read_yaml

_PATH_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[[0-9]+\])*)")
_SET_EXAMPLE = "e.g. --set sim.seed=3 or --set robots[0].start.x_m=2"


def _parse_override_path(text: str) -> list[str | int] | None:
    """``a.b[0].c`` as steps ``['a', 'b', 0, 'c']``; None if it is not of that form."""
    steps: list[str | int] = []
    for part in text.split("."):
        m = _PATH_STEP.fullmatch(part)
        if m is None:
            return None
        steps.append(m.group(1))
        steps.extend(int(i) for i in re.findall(r"\[([0-9]+)\]", m.group(2)))
    return steps


def _field_types(cls: type) -> dict[str, Any]:
    hints = type_hints(cls)
    return {name: hints[name] for name in settings_of(cls)}


def _blank(cls: type, name: str) -> Any:
    """What an override into field ``name`` of ``cls`` starts from when the file does not give it: the
    default list (so ``sim.body.odom_error[2]=0.1`` keeps the other two), else an empty mapping or list."""
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    tp = _unwrap_optional(type_hints(cls)[name])
    if typing.get_origin(tp) is not tuple:
        return {}
    default = f.default if f.default is not dataclasses.MISSING else ()
    return typing.cast(list[Any], plain(default))


def _unwrap_optional(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return next(a for a in typing.get_args(tp) if a is not type(None))
    return tp


def _apply_one(data: dict[str, Any], text: str, source: str) -> None:
    """Set one ``PATH=VALUE`` override in the raw mapping ``data`` (in place), the path checked against
    the schema (FleetConfig) so that a typo is an unknown key with a did-you-mean."""
    path_text, eq, value_text = text.partition("=")
    path_text = path_text.strip()
    if not eq:
        raise ConfigError(
            source,
            path_text,
            f"--set {text!r} has no '='",
            f"write --set {path_text or 'PATH'}=VALUE, {_SET_EXAMPLE}",
        )
    steps = _parse_override_path(path_text)
    if not steps:
        indexed = re.sub(r"\.([0-9]+)(?=\.|$)", r"[\1]", path_text)
        raise ConfigError(
            source,
            path_text or "(empty)",
            f"--set {text!r}: the path is not of the form a.b[0].c",
            f"index a list in brackets, --set {indexed}={value_text}"
            if indexed != path_text and _parse_override_path(indexed)
            else f"name a config field as errors do, {_SET_EXAMPLE}",
        )
    try:
        value = read_yaml(value_text, source)
    except ConfigError as exc:  # a key twice inside the value
        inner = exc.field_path
        raise ConfigError(
            source,
            path_text + (inner if inner.startswith("[") else f".{inner}"),
            f"{exc.problem} of the --set value",
            exc.fix,
        ) from None
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(
            source,
            path_text,
            f"--set value {value_text!r} is not valid YAML ({problem})",
            "quote the value for the shell, e.g. --set 'robots=[{id: r1}]'",
        ) from None
    tp: Any = FleetConfig
    node: Any = data
    where = ""
    for i, step in enumerate(steps):
        last = i == len(steps) - 1
        tp = _unwrap_optional(tp)
        if isinstance(step, str):
            if not dataclasses.is_dataclass(tp):
                raise ConfigError(
                    source,
                    where,
                    f"--set {path_text}: {where} is {describe(tp)}, it has no key '{step}'",
                    f"set {where} itself, {_SET_EXAMPLE}",
                )
            owner = tp
            fields = _field_types(typing.cast(type, tp))
            sub = join_path(where, step)
            if step not in fields:
                raise ConfigError(
                    source, sub, f"unknown key in --set {path_text}", did_you_mean(step, fields)
                )
            tp = fields[step]
            if not isinstance(node, dict):
                raise ConfigError(
                    source,
                    where,
                    f"--set {path_text}: the file gives {where} as {type(node).__name__}, not a mapping",
                    f"fix {where} in the file first",
                )
            if last:
                node[step] = value
            else:
                if node.get(step) is None:
                    node[step] = _blank(typing.cast(type, owner), step)
                node = node[step]
            where = sub
        else:
            sub = f"{where}[{step}]"
            if typing.get_origin(tp) is not tuple:
                raise ConfigError(
                    source,
                    sub,
                    f"--set {path_text}: {where} is {describe(tp)}, not a list",
                    f"drop the index, {_SET_EXAMPLE}",
                )
            items = typing.get_args(tp)
            if not isinstance(node, list):
                raise ConfigError(
                    source,
                    where,
                    f"--set {path_text}: the file gives {where} as {type(node).__name__}, not a list",
                    f"fix {where} in the file first",
                )
            if step >= len(node):
                raise ConfigError(
                    source,
                    sub,
                    f"--set {path_text}: {where} has {len(node)} items",
                    (f"use an index below {len(node)}, or " if node else "")
                    + f"set the whole list, e.g. --set '{where}=[...]'",
                )
            tp = items[0] if len(items) == 2 and items[1] is Ellipsis else items[min(step, len(items) - 1)]
            if last:
                node[step] = value
            else:
                if node[step] is None:
                    node[step] = {}
                node = node[step]
            where = sub


def apply_overrides(data: Any, overrides: Sequence[str], source: str | Path) -> Any:
    """The raw config mapping with each ``PATH=VALUE`` override applied in order (later ones win).

    ``PATH`` names a field as errors do (``sim.seed``, ``robots[0].start.x_m``, ``target.waypoints[1]``);
    ``VALUE`` is read as YAML with :class:`ConfigLoader` (``3``, ``1e-3``, ``none``, ``[1, 2]``, ``{x_m: 1,
    y_m: 2}``, empty or ``null`` for "not given"). Missing mappings on the way are created; a list index
    must exist. ``data`` is not modified. The result still goes through :func:`parse_config`, so an
    override is validated exactly as the same value written in the file. Raises ConfigError.
    """
    if not overrides:
        return data
    out: Any = {} if data is None else copy.deepcopy(data)
    if not isinstance(out, dict):
        return out  # parse_config reports that the file is not a mapping
    for text in overrides:
        _apply_one(out, text, str(source))
    return out
