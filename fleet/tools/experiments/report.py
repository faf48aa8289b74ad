"""The experiment report: trials.csv, report.md with the paper's tables side by side, and PNG plots.

``write_report(rows, spec, out_dir, rng)`` turns the runner's trial rows into

- ``trials.csv``: every row (valid or not), columns in the order of ``COLUMNS`` then any extra keys in
  sorted order, rows sorted by (experiment, condition, trial, robot; the team row last). Floats are
  written with ``repr`` (they read back bit for bit), ``params`` as sorted JSON, None as an empty cell.
  ``read_trials_csv`` reads it back into rows.
- ``report.md``: per experiment, the paper's comparisons ("paper | ours") grouped by the paper's table
  (Tables 1, 2: t-tests on B1; Tables 3, 4: Wilcoxon signed-rank on B2), the numbers behind Figure 13,
  a descriptive table per metric (each condition's n, censored, mean, sd, median, bootstrap 95 % CI),
  the plots, and the invalid trials with their reason.
- PNGs (matplotlib, Agg): Figure 13's stacked bars (per condition: mean % of the trial before the first
  sighting + mean % unobserved after it), Figure 15's histograms of the time to locate the target per
  team size and mode, and a box plot per condition with the points over it, one PNG per metric
  (a panel per robot and one per team).

Every number in report.md is computable from trials.csv with ``fleet.tools.experiments.stats``: invalid trials are
dropped (a trial is invalid when any of its rows has ``valid`` false or ``missed_commands`` > 0); a
per-robot sample is the rows with robot != "team", a per-team sample the team rows; rows whose metric is
empty are left out; ``first_seen_s`` and ``unobserved_s`` are censored at the limit for rows with
``censored`` true (the runner writes the limit there); paired tests pair by (seed, robot) per robot and by
seed per team, and pairs present in one condition only are left out (and counted). The bootstrap CI of a
cell uses ``cell_rng(base_seed, experiment, metric, per, condition)``, ``base_seed`` being drawn once from
the ``rng`` passed in and printed in the report.

THE SPEC (one dict per experiment, or a list of them; the runner builds it from the experiment file)::

    {
      "name": "b1",                        # the rows' "experiment"
      "title": "B1: effect of sharing",    # optional
      "source": "Section 5.3",             # optional, where in the paper
      "conditions": {cond_id: label},      # optional: display order and labels
      "metrics": ["first_seen_s", ...],    # optional, default METRICS (those with data are shown)
      "tables": {"table1": {"title": ..., "source": ...}},   # optional; PAPER's tables are known
      "comparisons": [{
          "table": "table1",               # groups rows under one of the paper's tables
          "label": "Shared observation and pose",
          "metric": "first_seen_s", "a": cond_id, "b": cond_id,
          "test": "paired_t" | "welch_t" | "wilcoxon",   # Wilcoxon: d = b - a (see fleet.tools.experiments.stats)
          "per": "robot" | "team",
          "paper": {"a_mean": 175.7, "a_sd": 99.5, "b_mean": 106.5, "b_sd": 85.3, "p": 0.0076}
                   # or {"z", "p", "neg_ranks", "pos_ranks"} for Wilcoxon, or a reference "table1.pose"
                   # into PAPER (see paper_comparison); any key may be missing
      }],
      "figures": [
          {"kind": "unobserved_stacked", "per": "robot", "conditions": [ids], "paper": "figure13"},
          {"kind": "histogram", "metric": "first_seen_s", "per": "team",
           "rows": "robots", "cols": "comms.mode", "bins": 10},
      ],
    }

``PAPER`` holds the paper's published numbers with the section and table each comes from.
"""

from __future__ import annotations

import csv
import json
import math
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fleet.tools.experiments import stats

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
)
INT_COLUMNS = frozenset(
    {"trial", "seed", "collisions", "stalls", "false_clears", "missed_commands", "target_collisions"}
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
)
CENSORED_AT_LIMIT = frozenset({"first_seen_s", "unobserved_s"})  # a never-seen row holds the limit here
TEAM = "team"
PERS = ("robot", "team")
TESTS = ("paired_t", "welch_t", "wilcoxon")

_B1_LIMIT_S = 300.0  # "10 trials of five minutes of tracking" (section 5.3)

PAPER: dict[str, dict[str, Any]] = {
    "table1": {
        "source": "Section 5.3 (experiment B1), Table 1",
        "title": "Time that the searchers had no observation before the first observation of the target",
        "metric": "first_seen_s",
        "per": "robot",  # "two robots in 10 trials ... (20 samples for each experiment in total)"
        "test": "t-test, kind not stated; p against No coordination",
        "limit_s": _B1_LIMIT_S,
        "n": 20,
        "baseline": "none",
        "rows": {
            "none": {"label": "No coordination", "mean_s": 175.7, "sd_s": 99.5, "p": None},
            "pose": {"label": "Shared observation and pose", "mean_s": 106.5, "sd_s": 85.3, "p": 0.0076},
            "particles": {
                "label": "Shared observation, pose and particles",
                "mean_s": 85.7,
                "sd_s": 54.5,
                "p": 0.0009,
            },
        },
    },
    "table2": {
        "source": "Section 5.3 (experiment B1), Table 2",
        "title": "The total time that the searchers had no observation of the target",
        "metric": "unobserved_s",
        "per": "robot",
        "test": "t-test, kind not stated; p against No coordination",
        "limit_s": _B1_LIMIT_S,
        "n": 20,
        "baseline": "none",
        "rows": {
            "none": {"label": "No coordination", "mean_s": 215.8, "sd_s": 70.3, "p": None},
            "pose": {"label": "Shared observation and pose", "mean_s": 164.6, "sd_s": 63.7, "p": 0.0208},
            "particles": {
                "label": "Shared observation, pose and particles",
                "mean_s": 153.4,
                "sd_s": 53.3,
                "p": 0.0046,
            },
        },
    },
    "table3": {
        "source": "Section 5.4 (experiment B2), Table 3",
        "title": "Wilcoxon test results for checking the difference between coordinated and "
        "non-coordinated cases for different population sizes",
        "metric": "first_seen_s",
        "per": "team",  # the time taken to locate the target; the trial ends when found or at 400 s
        "test": "wilcoxon",
        "limit_s": 400.0,
        "n_trials": 50,
        "a": "coordinated (comms.mode pose)",
        "b": "uncoordinated (comms.mode none)",
        "rows": {
            "4": {"label": "Four", "z": -4.518, "p": 0.000, "neg_ranks": 59.00, "pos_ranks": 682.00},
            "3": {"label": "Three", "z": -2.540, "p": 0.011, "neg_ranks": 234.50, "pos_ranks": 626.50},
            "2": {"label": "Two", "z": -0.942, "p": 0.346, "neg_ranks": 475.00, "pos_ranks": 653.00},
        },
    },
    "table4": {
        "source": "Section 5.4 (experiment B2), Table 4",
        "title": "Pairwise Wilcoxon test results to check if there is any advantage in increasing the "
        "population size",
        "metric": "first_seen_s",
        "per": "team",
        "test": "wilcoxon",
        "limit_s": 400.0,
        "n_trials": 50,
        "a": "the larger team (coordinated)",
        "b": "the smaller team (coordinated; one robot alone has no one to coordinate with)",
        "rows": {
            "4v3": {"label": "4 vs. 3", "z": -4.283, "p": 0.000, "neg_ranks": 170.50, "pos_ranks": 1005.50},
            "4v2": {"label": "4 vs. 2", "z": -4.949, "p": 0.000, "neg_ranks": 105.50, "pos_ranks": 1070.50},
            "4v1": {"label": "4 vs. 1", "z": -6.144, "p": 0.000, "neg_ranks": 1.00, "pos_ranks": 1274.00},
            "3v2": {"label": "3 vs. 2", "z": -2.241, "p": 0.025, "neg_ranks": 369.50, "pos_ranks": 806.50},
            "3v1": {"label": "3 vs. 1", "z": -4.614, "p": 0.000, "neg_ranks": 159.50, "pos_ranks": 1115.50},
            "2v1": {"label": "2 vs. 1", "z": -3.171, "p": 0.002, "neg_ranks": 309.00, "pos_ranks": 966.00},
        },
    },
    "figure13": {
        "source": "Section 5.3 (experiment B1), Figure 13, derived from Tables 1 and 2",
        "title": "Mean % of the trial before the first sighting and unobserved after it",
        "note": "the figure prints no numbers; the text says its two areas add up to Table 2's total "
        "and the light one is Table 1's, so before = Table 1 / 300 s, after = (Table 2 - Table 1) / 300 s",
        "per": "robot",
        "limit_s": _B1_LIMIT_S,
        "rows": {
            mode: {
                "before_pct": 100.0 * t1 / _B1_LIMIT_S,
                "after_pct": 100.0 * (t2 - t1) / _B1_LIMIT_S,
            }
            for mode, t1, t2 in (("none", 175.7, 215.8), ("pose", 106.5, 164.6), ("particles", 85.7, 153.4))
        },
    },
    "figure15": {
        "source": "Section 5.4 (experiment B2), Figure 15",
        "title": "Histograms of the time spent finding the target, per team size, with and without "
        "coordination",
        "metric": "first_seen_s",
        "per": "team",
        "note": "histograms only; no numbers printed",
    },
}


def paper_comparison(ref: str, baseline: str | None = None) -> dict[str, float]:
    """The ``paper`` dict of a comparison from a reference into PAPER, "table.row".

    Tables 1 and 2 give a = the table's baseline (No coordination) and b = the row; Tables 3 and 4 give
    the row's z, p and rank sums.

    >>> paper_comparison("table1.pose")
    {'a_mean': 175.7, 'a_sd': 99.5, 'b_mean': 106.5, 'b_sd': 85.3, 'p': 0.0076}
    >>> paper_comparison("table3.4")["pos_ranks"]
    682.0
    """
    table_id, _, row_id = ref.partition(".")
    table = PAPER[table_id]
    row = table["rows"][row_id]
    if "mean_s" in row:
        base = table["rows"][baseline or table["baseline"]]
        out = {"a_mean": base["mean_s"], "a_sd": base["sd_s"], "b_mean": row["mean_s"], "b_sd": row["sd_s"]}
        if row["p"] is not None:
            out["p"] = row["p"]
        return out
    return {k: float(row[k]) for k in ("z", "p", "neg_ranks", "pos_ranks") if k in row}


# ---------------------------------------------------------------- trials.csv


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
    if column in FLOAT_COLUMNS:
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


def run_comparison(
    rows: Sequence[Mapping[str, Any]], comparison: Mapping[str, Any]
) -> tuple[stats.TTest | stats.Wilcoxon, int]:
    """The test of one spec comparison over valid rows, and the number of unpaired values left out."""
    a = select(rows, comparison["a"], comparison["metric"], comparison["per"])
    b = select(rows, comparison["b"], comparison["metric"], comparison["per"])
    test = comparison["test"]
    if test == "welch_t":
        return stats.welch_t(a.values, b.values, a.censored, b.censored), 0
    pa, pb, unpaired = pair(a, b)
    if test == "paired_t":
        return stats.paired_t(pa.values, pb.values, pa.censored, pb.censored), unpaired
    if test == "wilcoxon":
        return stats.wilcoxon_signed_rank(pa.values, pb.values, pa.censored, pb.censored), unpaired
    raise ValueError(f"unknown test {test!r}; expected one of {TESTS}")


# ---------------------------------------------------------------- formatting

DASH = "—"


def fmt(x: Any, digits: int = 3) -> str:
    """A number as report.md prints it: fixed ``digits`` decimals, ints as ints, None/nan as a dash."""
    if x is None:
        return DASH
    if isinstance(x, int | np.integer) and not isinstance(x, bool):
        return str(int(x))
    xf = float(x)
    return DASH if math.isnan(xf) else f"{xf:.{digits}f}"


def fmt_p(p: Any) -> str:
    """A p-value: four decimals, or two significant digits below 0.0001."""
    if p is None or math.isnan(float(p)):
        return DASH
    return f"{float(p):.4f}" if float(p) >= 1e-4 or float(p) == 0.0 else f"{float(p):.1e}"


def _md_table(header: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(cells) + " |" for cells in body]
    return [*out, ""]


# ---------------------------------------------------------------- the report


@dataclass
class Report:
    """What ``write_report`` wrote."""

    trials_csv: Path
    report_md: Path
    base_seed: int
    pngs: list[Path] = field(default_factory=list)


def _conditions(spec: Mapping[str, Any], rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    labels = dict(spec.get("conditions") or {})
    for c in sorted({str(r["condition"]) for r in rows}):
        labels.setdefault(c, c)
    return {c: str(lbl) for c, lbl in labels.items()}


def _paper(comparison: Mapping[str, Any]) -> dict[str, Any]:
    p = comparison.get("paper") or {}
    return paper_comparison(p) if isinstance(p, str) else dict(p)


def _comparison_tables(
    spec: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], labels: Mapping[str, str]
) -> list[str]:
    comparisons = list(spec.get("comparisons") or [])
    if not comparisons:
        return []
    tables = dict(spec.get("tables") or {})
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for c in comparisons:
        if c.get("test") not in TESTS:
            raise ValueError(f"comparison {c!r}: test must be one of {TESTS}")
        groups.setdefault(str(c.get("table") or "other"), []).append(c)
    out = ["### The paper's tables, side by side", ""]
    for table_id, group in groups.items():
        info = tables.get(table_id) or PAPER.get(table_id) or {"title": "Other comparisons"}
        title = info.get("title", table_id)
        source = info.get("source")
        out += [f"#### {table_id}: {title}", ""]
        if source:
            out += [f"Source: {source}.", ""]
        ts = [c for c in group if c["test"] != "wilcoxon"]
        ws = [c for c in group if c["test"] == "wilcoxon"]
        if ts:
            body = []
            for c in ts:
                res, unpaired = run_comparison(rows, c)
                assert isinstance(res, stats.TTest)
                pp = _paper(c)
                body.append(
                    [
                        str(c.get("label") or labels.get(c["b"], c["b"])),
                        f"`{c['a']}`",
                        f"`{c['b']}`",
                        c["metric"],
                        c["per"],
                        c["test"],
                        f"{res.n_a}/{res.n_b}",
                        fmt(pp.get("a_mean"), 1),
                        fmt(res.mean_a, 1),
                        fmt(pp.get("a_sd"), 1),
                        fmt(res.sd_a, 1),
                        fmt(pp.get("b_mean"), 1),
                        fmt(res.mean_b, 1),
                        fmt(pp.get("b_sd"), 1),
                        fmt(res.sd_b, 1),
                        fmt(res.statistic_t, 3),
                        fmt(res.df, 2),
                        fmt_p(pp.get("p")),
                        fmt_p(res.p),
                        f"{res.n_censored_a}/{res.n_censored_b}",
                        str(unpaired),
                    ]
                )
            out += _md_table(
                [
                    "comparison",
                    "a",
                    "b",
                    "metric",
                    "per",
                    "test",
                    "n a/b",
                    "mean a paper",
                    "mean a ours",
                    "sd a paper",
                    "sd a ours",
                    "mean b paper",
                    "mean b ours",
                    "sd b paper",
                    "sd b ours",
                    "t ours",
                    "df ours",
                    "p paper",
                    "p ours",
                    "censored a/b",
                    "unpaired",
                ],
                body,
            )
        if ws:
            body = []
            for c in ws:
                res, unpaired = run_comparison(rows, c)
                assert isinstance(res, stats.Wilcoxon)
                pp = _paper(c)
                n_paper = (
                    stats.wilcoxon_n_from_rank_sums(pp["neg_ranks"], pp["pos_ranks"])
                    if "neg_ranks" in pp and "pos_ranks" in pp
                    else None
                )
                body.append(
                    [
                        str(c.get("label") or f"{c['a']} vs {c['b']}"),
                        f"`{c['a']}`",
                        f"`{c['b']}`",
                        c["metric"],
                        c["per"],
                        str(res.n_pairs),
                        fmt(n_paper),
                        str(res.n_nonzero),
                        fmt(pp.get("z"), 3),
                        fmt(res.z, 3),
                        fmt_p(pp.get("p")),
                        fmt_p(res.p),
                        fmt(pp.get("neg_ranks"), 2),
                        fmt(res.neg_rank_sum, 2),
                        fmt(pp.get("pos_ranks"), 2),
                        fmt(res.pos_rank_sum, 2),
                        str(res.n_zero),
                        f"{res.n_censored_a}/{res.n_censored_b}/{res.n_both_censored}",
                        str(unpaired),
                    ]
                )
            out += _md_table(
                [
                    "comparison",
                    "a",
                    "b",
                    "metric",
                    "per",
                    "pairs",
                    "n paper",
                    "n ours",
                    "z paper",
                    "z ours",
                    "p paper",
                    "p ours",
                    "neg. ranks paper",
                    "neg. ranks ours",
                    "pos. ranks paper",
                    "pos. ranks ours",
                    "zero d",
                    "censored a/b/both",
                    "unpaired",
                ],
                body,
            )
    return out


def _descriptives(
    name: str,
    rows: Sequence[Mapping[str, Any]],
    labels: Mapping[str, str],
    metrics: Sequence[str],
    base_seed: int,
) -> tuple[list[str], list[tuple[str, str]]]:
    out = ["### Descriptives", ""]
    shown: list[tuple[str, str]] = []
    for metric in metrics:
        for per in PERS:
            samples = {c: select(rows, c, metric, per) for c in labels}
            if not any(s.values.size for s in samples.values()):
                continue
            shown.append((metric, per))
            body = []
            for c, s in samples.items():
                d = stats.describe(s.values, cell_rng(base_seed, name, metric, per, c), s.censored)
                body.append(
                    [
                        f"`{c}`",
                        labels[c],
                        str(d.n),
                        str(d.n_censored),
                        fmt(d.mean),
                        fmt(d.sd),
                        fmt(d.median),
                        fmt(d.ci_low),
                        fmt(d.ci_high),
                    ]
                )
            out += [f"#### {metric} (per {per})", ""]
            out += _md_table(
                ["condition", "label", "n", "censored", "mean", "sd", "median", "CI95 low", "CI95 high"], body
            )
    return out, shown


def stacked_percentages(
    rows: Sequence[Mapping[str, Any]], condition: str, per: str
) -> tuple[float, float, int]:
    """Figure 13's two bars for a condition: mean % of the limit before the first sighting, after it.

    Per row: before = 100 first_seen_s / limit_s, after = 100 (unobserved_s - first_seen_s) / limit_s.
    """
    before, after = [], []
    for r in sorted_rows(rows):
        if r["condition"] != condition or (r["robot"] == TEAM) != (per == TEAM):
            continue
        if r.get("first_seen_s") is None or r.get("unobserved_s") is None:
            continue
        limit = float(r["limit_s"])
        first = limit if r.get("censored") else float(r["first_seen_s"])
        unobserved = limit if r.get("censored") else float(r["unobserved_s"])
        before.append(100.0 * first / limit)
        after.append(100.0 * (unobserved - first) / limit)
    if not before:
        return float("nan"), float("nan"), 0
    return float(np.mean(before)), float(np.mean(after)), len(before)


def _figure_stacked(
    name: str,
    idx: int,
    fig_spec: Mapping[str, Any],
    rows: Sequence[Mapping[str, Any]],
    labels: Mapping[str, str],
    out_dir: Path,
) -> tuple[list[str], Path]:
    per = str(fig_spec.get("per", "robot"))
    conds = [str(c) for c in (fig_spec.get("conditions") or list(labels))]
    paper = fig_spec.get("paper") or {}
    if isinstance(paper, str):
        paper = PAPER[paper]["rows"]
    ours = {c: stacked_percentages(rows, c, per) for c in conds}
    fig, ax = plt.subplots(figsize=(1.6 + 1.5 * len(conds), 4.0))
    x = np.arange(len(conds), dtype=float)
    width = 0.38 if paper else 0.6
    b0 = [ours[c][0] for c in conds]
    b1 = [ours[c][1] for c in conds]
    ax.bar(x, b0, width, color="0.8", edgecolor="k", label="before first sighting (ours)")
    ax.bar(x, b1, width, bottom=b0, color="0.35", edgecolor="k", label="unobserved after it (ours)")
    if paper:
        p0 = [paper.get(c, {}).get("before_pct", np.nan) for c in conds]
        p1 = [paper.get(c, {}).get("after_pct", np.nan) for c in conds]
        ax.bar(x + width, p0, width, color="0.8", edgecolor="k", hatch="//", label="before (paper)")
        ax.bar(
            x + width, p1, width, bottom=p0, color="0.35", edgecolor="k", hatch="//", label="after (paper)"
        )
        ax.set_xticks(x + width / 2)
    else:
        ax.set_xticks(x)
    ax.set_xticklabels([labels.get(c, c) for c in conds], fontsize=8, rotation=10)
    ax.set_ylabel("% of trial time")
    ax.set_ylim(0, 100)
    ax.set_title(str(fig_spec.get("title", f"{name}: time unobserved (Figure 13)")), fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    path = out_dir / str(fig_spec.get("file", f"{name}_figure{idx}_unobserved_stacked.png"))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    body = []
    for c in conds:
        before, after, n = ours[c]
        pr = paper.get(c, {})
        pb, pa = pr.get("before_pct"), pr.get("after_pct")
        body.append(
            [
                f"`{c}`",
                labels.get(c, c),
                str(n),
                fmt(pb, 1),
                fmt(before, 1),
                fmt(pa, 1),
                fmt(after, 1),
                fmt(None if pb is None or pa is None else pb + pa, 1),
                fmt(before + after, 1),
            ]
        )
    md = [f"#### Figure: {path.name} (per {per})", "", f"![{path.stem}]({path.name})", ""]
    md += _md_table(
        [
            "condition",
            "label",
            "n",
            "before % paper",
            "before % ours",
            "after % paper",
            "after % ours",
            "total % paper",
            "total % ours",
        ],
        body,
    )
    return md, path


def _param(row: Mapping[str, Any], key: str | None) -> str:
    if key is None:
        return ""
    return str((row.get("params") or {}).get(key, DASH))


def _figure_histogram(
    name: str,
    idx: int,
    fig_spec: Mapping[str, Any],
    rows: Sequence[Mapping[str, Any]],
    out_dir: Path,
) -> tuple[list[str], Path]:
    metric = str(fig_spec.get("metric", "first_seen_s"))
    per = str(fig_spec.get("per", TEAM))
    rkey, ckey = fig_spec.get("rows"), fig_spec.get("cols")
    bins = int(fig_spec.get("bins", 10))
    panels: dict[tuple[str, str], list[tuple[float, bool]]] = {}
    hi = 0.0
    for r in sorted_rows(rows):
        if (r["robot"] == TEAM) != (per == TEAM) or r.get(metric) is None:
            continue
        c = bool(r.get("censored")) and metric in CENSORED_AT_LIMIT
        v = float(r["limit_s"]) if c else float(r[metric])
        hi = max(hi, float(r["limit_s"]) if metric in CENSORED_AT_LIMIT else v)
        panels.setdefault((_param(r, rkey), _param(r, ckey)), []).append((v, c))

    def order(s: str) -> tuple[int, float | str]:
        try:
            return (0, float(s))
        except ValueError:
            return (1, s)

    rvals = sorted({k[0] for k in panels}, key=order)
    cvals = sorted({k[1] for k in panels}, key=order)
    nr, nc = max(1, len(rvals)), max(1, len(cvals))
    fig, axes = plt.subplots(nr, nc, figsize=(3.0 * nc, 2.2 * nr), squeeze=False, sharex=True)
    edges = np.linspace(0.0, hi if hi > 0 else 1.0, bins + 1)
    body = []
    for i, rv in enumerate(rvals):
        for j, cv in enumerate(cvals):
            ax = axes[i][j]
            pts = panels.get((rv, cv), [])
            vals = np.array([v for v, _ in pts], dtype=float)
            ax.hist(vals, bins=edges, color="0.5", edgecolor="k")
            ax.set_title(f"{rkey}={rv} {ckey}={cv}" if rkey or ckey else name, fontsize=8)
            ax.tick_params(labelsize=7)
            if i == nr - 1:
                ax.set_xlabel(metric, fontsize=8)
            body.append(
                [
                    str(rv),
                    str(cv),
                    str(vals.size),
                    str(sum(c for _, c in pts)),
                    fmt(np.mean(vals) if vals.size else None),
                ]
            )
    fig.suptitle(str(fig_spec.get("title", f"{name}: {metric} (Figure 15)")), fontsize=10)
    fig.tight_layout()
    path = out_dir / str(fig_spec.get("file", f"{name}_figure{idx}_histogram_{metric}.png"))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    md = [
        f"#### Figure: {path.name} (per {per}, {bins} bins over 0–{fmt(hi, 1)})",
        "",
        f"![{path.stem}]({path.name})",
        "",
    ]
    md += _md_table([str(rkey), str(ckey), "n", "censored", f"mean {metric}"], body)
    return md, path


def _box_plot(
    name: str,
    metric: str,
    pers: Sequence[str],
    rows: Sequence[Mapping[str, Any]],
    labels: Mapping[str, str],
    out_dir: Path,
    base_seed: int,
) -> Path:
    """One PNG per metric: a box per condition with the values over it, one panel per robot/team."""
    fig, axes = plt.subplots(
        1, len(pers), figsize=(len(pers) * (1.8 + 1.1 * len(labels)), 3.6), squeeze=False
    )
    for ax, per in zip(axes[0], pers, strict=True):
        samples = [select(rows, c, metric, per) for c in labels]
        ax.boxplot([s.values for s in samples], showfliers=False)
        jitter_rng = cell_rng(base_seed, name, metric, per, "jitter")
        for i, s in enumerate(samples, start=1):
            xs = i + jitter_rng.uniform(-0.15, 0.15, size=s.values.size)
            ax.scatter(xs[~s.censored], s.values[~s.censored], s=10, color="k", alpha=0.6)
            ax.scatter(xs[s.censored], s.values[s.censored], s=14, marker="x", color="tab:red", alpha=0.8)
        ax.set_xticks(range(1, len(labels) + 1))
        ax.set_xticklabels(list(labels.values()), fontsize=7, rotation=15)
        ax.set_ylabel(metric)
        ax.set_title(f"per {per}", fontsize=9)
    fig.suptitle(f"{name}: {metric} (x: censored at the limit)", fontsize=10)
    fig.tight_layout()
    path = out_dir / f"{name}_{metric}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _experiment_section(
    spec: Mapping[str, Any],
    all_rows: Sequence[Mapping[str, Any]],
    invalid: Mapping[tuple[str, str, int], str],
    out_dir: Path,
    base_seed: int,
) -> tuple[list[str], list[Path]]:
    name = str(spec["name"])
    exp_rows = [r for r in all_rows if r["experiment"] == name]
    rows = [r for r in exp_rows if trial_key(r) not in invalid]
    labels = _conditions(spec, exp_rows)
    out = [f"## {name}: {spec.get('title', name)}", ""]
    if spec.get("source"):
        out += [f"Source: {spec['source']}.", ""]
    body = []
    for c, lbl in labels.items():
        trials = {trial_key(r) for r in exp_rows if r["condition"] == c}
        bad = {k for k in trials if k in invalid}
        params = next((r.get("params") or {} for r in exp_rows if r["condition"] == c), {})
        body.append(
            [
                f"`{c}`",
                lbl,
                f"`{json.dumps(params, sort_keys=True)}`",
                str(len(trials) - len(bad)),
                str(len(bad)),
            ]
        )
    out += ["### Conditions", ""]
    out += _md_table(["condition", "label", "params", "valid trials", "invalid trials"], body)
    out += _comparison_tables(spec, rows, labels)
    metrics = [str(m) for m in (spec.get("metrics") or METRICS)]
    desc, shown = _descriptives(name, rows, labels, metrics, base_seed)
    pngs: list[Path] = []
    figs_md = ["### Figures", ""]
    for idx, f in enumerate(spec.get("figures") or [], start=1):
        kind = f.get("kind")
        if kind == "unobserved_stacked":
            md, path = _figure_stacked(name, idx, f, rows, labels, out_dir)
        elif kind == "histogram":
            md, path = _figure_histogram(name, idx, f, rows, out_dir)
        else:
            raise ValueError(f"unknown figure kind {kind!r}; expected unobserved_stacked or histogram")
        figs_md += md
        pngs.append(path)
    for metric in dict.fromkeys(m for m, _ in shown):
        pers = [per for m, per in shown if m == metric]
        path = _box_plot(name, metric, pers, rows, labels, out_dir, base_seed)
        figs_md += [f"![{metric} per {' and per '.join(pers)}]({path.name})", ""]
        pngs.append(path)
    out += figs_md + desc
    out += ["### Invalid trials (excluded)", ""]
    bad_rows = sorted((k, v) for k, v in invalid.items() if k[0] == name)
    if bad_rows:
        seeds = {trial_key(r): r["seed"] for r in exp_rows}
        out += _md_table(
            ["condition", "trial", "seed", "reason"],
            [[f"`{k[1]}`", str(k[2]), str(seeds.get(k, DASH)), why] for k, why in bad_rows],
        )
    else:
        out += ["None.", ""]
    return out, pngs


METHOD_TEXT = """\
Invalid trials (any row with `valid` false or `missed_commands` > 0) are left out of every statistic
and listed at the end of each experiment. Per robot = the rows with robot != "team"; per team = the team
rows. `first_seen_s` and `unobserved_s` of a trial in which the target was never seen (`censored`) enter
at the trial's limit `limit_s`; "censored" columns count them. sd has ddof = 1. The CI is the
`scipy.stats.bootstrap` {method} {conf:.0f} % interval of the mean, {resamples} resamples, generator
`numpy.random.default_rng([{seed}, crc32("experiment/metric/per/condition")])` (`fleet.tools.experiments.report.cell_rng`).
t-tests are two-sided (`scipy.stats.ttest_rel` paired by (seed, robot) per robot and by seed per team,
`ttest_ind(equal_var=False)` for Welch). Wilcoxon: d = b - a paired the same way, zero d dropped, average
ranks for ties; negative ranks are pairs where b < a; z and p are the normal approximation with
tie-corrected variance and no continuity correction (`scipy.stats.wilcoxon(method="asymptotic")`), z <= 0.
"n paper" is recovered from the paper's rank sums (R- + R+ = n(n+1)/2).
"""


def write_report(
    rows: Sequence[Mapping[str, Any]],
    spec: Mapping[str, Any] | Sequence[Mapping[str, Any]],
    out_dir: Path | str,
    rng: np.random.Generator,
) -> Report:
    """Write trials.csv, report.md and the PNGs for ``rows`` into ``out_dir`` (created if missing).

    ``spec`` is one experiment's spec or a list of them (see the module docstring); an experiment in
    the rows without a spec gets the descriptives only. ``rng`` gives the one base seed from which every
    random number of the report (bootstrap, jitter) is derived.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    specs = [spec] if isinstance(spec, Mapping) else list(spec)
    for r in rows:
        missing = [c for c in ("experiment", "condition", "trial", "seed", "robot", "limit_s") if c not in r]
        if missing:
            raise ValueError(f"row without {missing}: {r!r}")
    all_rows = sorted_rows(rows)
    known = {str(s["name"]) for s in specs}
    specs += [{"name": e} for e in sorted({str(r["experiment"]) for r in all_rows} - known)]
    base_seed = int(rng.integers(0, 2**32))
    trials_csv = out / "trials.csv"
    write_trials_csv(all_rows, trials_csv)
    invalid = invalid_trials(all_rows)
    n_trials = len({trial_key(r) for r in all_rows})
    md = [
        "# Experiment report",
        "",
        f"{len(all_rows)} rows from {n_trials} trials in `trials.csv`, {len(invalid)} trials invalid. "
        f"Bootstrap base seed: {base_seed}.",
        "",
        METHOD_TEXT.format(
            method=stats.BOOTSTRAP_METHOD,
            conf=100 * stats.CONFIDENCE,
            resamples=stats.BOOTSTRAP_RESAMPLES,
            seed=base_seed,
        ),
    ]
    report = Report(trials_csv, out / "report.md", base_seed)
    for s in specs:
        section, pngs = _experiment_section(s, all_rows, invalid, out, base_seed)
        md += section
        report.pngs += pngs
    report.report_md.write_text("\n".join(md).rstrip() + "\n")
    return report
