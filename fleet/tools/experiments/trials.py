"""An experiment's trial rows: their columns, ``trials.csv`` written and read back, and samples for the tests.

A row is one robot of one trial (or the team, ``robot == "team"``), with the columns of
:data:`COLUMNS`. ``trials.csv`` holds every row (valid or not), columns in the order of ``COLUMNS`` then
any extra keys in sorted order, rows sorted by (experiment, condition, trial, robot; the team row last).
Floats are written with ``repr`` (they read back bit for bit), ``params`` as sorted JSON, None as an empty
cell; :func:`read_trials_csv` reads it back into rows.

A trial is invalid when any of its rows has ``valid`` false or ``missed_commands`` > 0
(:func:`invalid_trials`). :func:`select` makes the sample of one metric for one condition, per robot or
per team, with ``first_seen_s`` and ``unobserved_s`` censored at the limit for rows with ``censored``
true; :func:`pair` pairs two samples by (seed, robot) per robot and by seed per team. A report cell's
bootstrap draws come from :func:`cell_rng`, independent of the order cells are computed in.
"""

from __future__ import annotations

import csv
import json
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

COLUMNS: tuple[str, ...] = (
    "experiment",
    "condition",
    "params",
    "trial",
    "seed",
    "robot",
    "first_seen_s",
    "censored",
    "unobserved_s",
    "tracked_share",
    "est_error_m",
    "distance_m",
    "collisions",
    "stalls",
    "false_clears",
    "map_cleared_s",
    "missed_commands",
    "valid",
    "wall_s",
    "limit_s",
    "target_collisions",
    "dispersion_m",
    "overlap_share",
    "live_share",
    "same_chase_share",
    "loc_error_median_m",
    "loc_error_p95_m",
)
INT_COLUMNS = frozenset(
    {
        "trial",
        "seed",
        "collisions",
        "stalls",
        "false_clears",
        "missed_commands",
        "target_collisions",
        "targets_seen",
    }
)
FLOAT_COLUMNS = frozenset(
    {
        "first_seen_s",
        "unobserved_s",
        "tracked_share",
        "est_error_m",
        "distance_m",
        "map_cleared_s",
        "wall_s",
        "limit_s",
        "dispersion_m",
        "overlap_share",
        "live_share",
        "same_chase_share",
        "loc_error_median_m",
        "loc_error_p95_m",
        "all_seen_s",
        "tracked_share_all",
    }
)
BOOL_COLUMNS = frozenset({"censored", "valid"})
METRICS: tuple[str, ...] = (
    "first_seen_s",
    "unobserved_s",
    "tracked_share",
    "est_error_m",
    "distance_m",
    "collisions",
    "stalls",
    "false_clears",
    "map_cleared_s",
    "wall_s",
    "target_collisions",
    "dispersion_m",
    "overlap_share",
    "live_share",
    "same_chase_share",
    "loc_error_median_m",
    "loc_error_p95_m",
)
CENSORED_AT_LIMIT = frozenset({"first_seen_s", "unobserved_s"})  # a never-seen row holds the limit here
TEAM = "team"
PERS = ("robot", "team")
TESTS = ("paired_t", "welch_t", "wilcoxon")


def _encode(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    if isinstance(value, float | np.floating):
        return repr(float(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    return str(value)


def _decode(column: str, text: str) -> Any:
    if column == "params":
        return json.loads(text) if text else {}
    if text == "":
        return None
    if column in BOOL_COLUMNS:
        return text == "true"
    if column in INT_COLUMNS:
        return int(text)
    if column in FLOAT_COLUMNS or "@" in column:  # "@": a per-target column, first_seen_s@t1
        return float(text)
    return text


def _robot_order(robot: str) -> tuple[int, str]:
    return (1, "") if robot == TEAM else (0, robot)


def sorted_rows(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The rows in trials.csv order: experiment, condition, trial, robot (the team row last)."""
    return sorted(
        (dict(r) for r in rows),
        key=lambda r: (str(r["experiment"]), str(r["condition"]), int(r["trial"]), _robot_order(r["robot"])),
    )


def write_trials_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> list[str]:
    """Write the rows to ``path``; returns the columns (COLUMNS, then extra keys sorted)."""
    extra = sorted({k for r in rows for k in r} - set(COLUMNS))
    columns = [*COLUMNS, *extra]
    with path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for r in sorted_rows(rows):
            w.writerow([_encode(r.get(c)) for c in columns])
    return columns


def read_trials_csv(path: Path) -> list[dict[str, Any]]:
    """The rows of a trials.csv, typed as the runner wrote them."""
    with path.open(newline="") as f:
        return [{k: _decode(k, v) for k, v in r.items()} for r in csv.DictReader(f)]


# ---------------------------------------------------------------- selection


def trial_key(row: Mapping[str, Any]) -> tuple[str, str, int]:
    return (str(row["experiment"]), str(row["condition"]), int(row["trial"]))


def invalid_trials(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[str, str, int], str]:
    """Trials with a row that is not valid or missed commands, and why (per robot)."""
    reasons: dict[tuple[str, str, int], list[str]] = {}
    for r in sorted_rows(rows):
        missed = int(r.get("missed_commands") or 0)
        why = []
        if missed > 0:
            why.append(f"{missed} missed command{'s' if missed != 1 else ''}")
        if not r.get("valid", True):
            extra = r.get("invalid_reason")
            why.append(f"marked invalid ({extra})" if extra else "marked invalid")
        if why:
            reasons.setdefault(trial_key(r), []).append(f"{r['robot']}: {', '.join(why)}")
    return {k: "; ".join(v) for k, v in reasons.items()}


@dataclass(frozen=True)
class Sample:
    """The values of one metric for one condition, per robot or per team, with their pairing keys."""

    values: np.ndarray
    censored: np.ndarray
    keys: tuple[tuple[int, str], ...]


def select(rows: Iterable[Mapping[str, Any]], condition: str, metric: str, per: str) -> Sample:
    """The sample of ``metric`` for ``condition`` from valid rows (the caller drops invalid trials)."""
    if per not in PERS:
        raise ValueError(f"per must be one of {PERS}, got {per!r}")
    vals, cens, keys = [], [], []
    for r in sorted_rows(rows):
        if r["condition"] != condition or (r["robot"] == TEAM) != (per == TEAM):
            continue
        v = r.get(metric)
        if v is None:
            continue
        c = bool(r.get("censored")) and metric in CENSORED_AT_LIMIT
        vals.append(float(r["limit_s"]) if c else float(v))
        cens.append(c)
        keys.append((int(r["seed"]), str(r["robot"]) if per == "robot" else TEAM))
    return Sample(np.asarray(vals, dtype=float), np.asarray(cens, dtype=bool), tuple(keys))


def pair(a: Sample, b: Sample) -> tuple[Sample, Sample, int]:
    """a and b restricted to their common keys, in key order, and how many values had no partner."""
    ia = {k: i for i, k in enumerate(a.keys)}
    ib = {k: i for i, k in enumerate(b.keys)}
    common = sorted(set(ia) & set(ib))
    sa = [ia[k] for k in common]
    sb = [ib[k] for k in common]
    unpaired = len(a.keys) + len(b.keys) - 2 * len(common)
    return (
        Sample(a.values[sa], a.censored[sa], tuple(common)),
        Sample(b.values[sb], b.censored[sb], tuple(common)),
        unpaired,
    )


def cell_rng(base_seed: int, *key: str) -> np.random.Generator:
    """The generator of one report cell: independent of the order in which cells are computed."""
    return np.random.default_rng([int(base_seed), zlib.crc32("/".join(key).encode())])
