"""fleet.tools.experiments.report: every number in report.md recomputed from trials.csv; the PNGs are real PNGs."""

from __future__ import annotations

import math
import random
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from fleet.tools.experiments import stats
from fleet.tools.experiments.markdown import fmt, fmt_p
from fleet.tools.experiments.paper import PAPER, paper_comparison
from fleet.tools.experiments.report import write_report
from fleet.tools.experiments.trials import COLUMNS, cell_rng, read_trials_csv

LIMIT_S = 300.0
A, B = "comms=none", "comms=pose"
# first_seen_s per (condition, trial) for robots s1, s2; None = never seen (censored at the limit)
FIRST_SEEN_S = {
    (A, 0): (40.0, 100.0),
    (A, 1): (None, 250.0),
    (A, 2): (90.0, 60.0),
    (B, 0): (20.0, 70.0),
    (B, 1): (150.0, 110.0),
    (B, 2): (None, None),
}
SEEDS = (11, 12, 13)


def make_rows() -> list[dict[str, Any]]:
    rows = []
    for (cond, trial), firsts in FIRST_SEEN_S.items():
        mode = cond.split("=")[1]
        base = {
            "experiment": "b1",
            "condition": cond,
            "params": {"comms.mode": mode, "robots": 2},
            "trial": trial,
            "seed": SEEDS[trial],
            "collisions": trial,
            "stalls": 0,
            "false_clears": 0,
            "map_cleared_s": None,
            "missed_commands": 0,
            "valid": True,
            "limit_s": LIMIT_S,
        }
        for i, first in enumerate(firsts):
            seen = first is not None
            rows.append(
                {
                    **base,
                    "robot": f"s{i + 1}",
                    "first_seen_s": first if seen else LIMIT_S,
                    "censored": not seen,
                    "unobserved_s": (first + 10.0 * (i + 1) + trial) if first is not None else LIMIT_S,
                    "tracked_share": (0.5 + 0.1 * i - 0.05 * trial) if seen else None,
                    "est_error_m": (0.25 + 0.125 * trial) if seen else None,
                    "distance_m": 40.0 + 3.5 * i + trial,
                    "wall_s": 5.0 + i,
                }
            )
        seen_firsts = [f for f in firsts if f is not None]
        team_first = min(seen_firsts) if seen_firsts else LIMIT_S
        rows.append(
            {
                **base,
                "robot": "team",
                "first_seen_s": team_first,
                "censored": not seen_firsts,
                "unobserved_s": team_first + 5.0 if seen_firsts else LIMIT_S,
                "tracked_share": 0.75 if seen_firsts else None,
                "est_error_m": 0.2 if seen_firsts else None,
                "distance_m": 80.0 + trial,
                "wall_s": 6.0,
            }
        )
    return rows


SPEC: dict[str, Any] = {
    "name": "b1",
    "title": "B1: effect of sharing",
    "source": "Section 5.3",
    "conditions": {A: "No coordination", B: "Shared observation and pose"},
    "comparisons": [
        {
            "table": "table1",
            "label": "Shared observation and pose",
            "metric": "first_seen_s",
            "a": A,
            "b": B,
            "test": "paired_t",
            "per": "robot",
            "paper": "table1.pose",
        },
        {
            "table": "table2",
            "label": "Shared observation and pose",
            "metric": "unobserved_s",
            "a": A,
            "b": B,
            "test": "welch_t",
            "per": "robot",
            "paper": {"a_mean": 215.8, "b_mean": 164.6, "p": 0.0208},
        },
        {
            "table": "table3",
            "label": "Two",
            "metric": "first_seen_s",
            "a": B,
            "b": A,
            "test": "wilcoxon",
            "per": "robot",
            "paper": "table3.2",
        },
    ],
    "figures": [
        {"kind": "unobserved_stacked", "per": "robot", "paper": "figure13"},
        {
            "kind": "histogram",
            "metric": "first_seen_s",
            "per": "team",
            "rows": "robots",
            "cols": "comms.mode",
        },
    ],
}


def parse_md_tables(text: str) -> dict[str, list[dict[str, str]]]:
    """Every table of a report.md, under the heading just above it."""
    tables: dict[str, list[dict[str, str]]] = {}
    heading = ""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            heading = line.lstrip("#").strip()
        elif line.startswith("| ") and i + 1 < len(lines) and lines[i + 1].startswith("|---"):
            header = [c.strip() for c in line.strip("|").split("|")]
            body = []
            i += 2
            while i < len(lines) and lines[i].startswith("| "):
                body.append(
                    dict(zip(header, (c.strip() for c in lines[i].strip("|").split("|")), strict=True))
                )
                i += 1
            tables[heading] = body
            continue
        i += 1
    return tables


def base_seed_of(text: str) -> int:
    m = re.search(r"Bootstrap base seed: (\d+)\.", text)
    assert m, "report.md must print the bootstrap base seed"
    return int(m.group(1))


def values_from_csv(rows, cond, metric, per):
    """The test's own selection rule (as the report documents it), over rows read from trials.csv."""
    out = []
    for r in sorted(rows, key=lambda r: (r["trial"], r["robot"])):
        if r["condition"] != cond or (r["robot"] == "team") != (per == "team") or r[metric] is None:
            continue
        c = bool(r["censored"]) and metric in ("first_seen_s", "unobserved_s")
        out.append(((r["seed"], r["robot"]), r["limit_s"] if c else r[metric], c))
    return out


def paired_from_csv(rows, a, b, metric, per):
    va = {k: (v, c) for k, v, c in values_from_csv(rows, a, metric, per)}
    vb = {k: (v, c) for k, v, c in values_from_csv(rows, b, metric, per)}
    keys = sorted(set(va) & set(vb))
    return (
        np.array([va[k][0] for k in keys]),
        np.array([vb[k][0] for k in keys]),
        np.array([va[k][1] for k in keys]),
        np.array([vb[k][1] for k in keys]),
    )


@pytest.fixture(scope="module", autouse=True)
def fewer_resamples():
    """999 bootstrap resamples instead of 9999: the same code path in a tenth of the time."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(stats, "BOOTSTRAP_RESAMPLES", 999)
        yield


REPORT_SEED = 2024


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    rep = write_report(
        make_rows(), SPEC, tmp_path_factory.mktemp("report"), np.random.default_rng(REPORT_SEED)
    )
    return rep, rep.report_md.read_text(), read_trials_csv(rep.trials_csv)


def test_trials_csv_holds_every_row_in_stable_columns(report):
    rep, _, csv_rows = report
    header = rep.trials_csv.read_text().splitlines()[0].split(",")
    assert tuple(header) == COLUMNS
    assert len(csv_rows) == 2 * 3 * 3  # 2 conditions x 3 trials x (2 robots + team)
    by_key = {(r["condition"], r["trial"], r["robot"]): r for r in make_rows()}
    for r in csv_rows:
        src = by_key[(r["condition"], r["trial"], r["robot"])]
        assert {k: r[k] for k in src} == src  # typed round trip, bit for bit
        assert all(r[k] is None for k in set(r) - set(src))  # columns these rows do not fill are empty
    assert [r["robot"] for r in csv_rows[:3]] == ["s1", "s2", "team"]


def test_descriptives_equal_those_recomputed_from_trials_csv(report):
    _, md, csv_rows = report
    tables = parse_md_tables(md)
    seed = base_seed_of(md)
    checked = 0
    for metric in (
        "first_seen_s",
        "unobserved_s",
        "tracked_share",
        "est_error_m",
        "distance_m",
        "collisions",
    ):
        for per in ("robot", "team"):
            table = tables[f"{metric} (per {per})"]
            assert [row["condition"] for row in table] == [f"`{A}`", f"`{B}`"]
            for row in table:
                cond = row["condition"].strip("`")
                picked = values_from_csv(csv_rows, cond, metric, per)
                vals = np.array([v for _, v, _ in picked], dtype=float)
                cens = np.array([c for _, _, c in picked], dtype=bool)
                assert int(row["n"]) == vals.size
                assert int(row["censored"]) == int(cens.sum())
                if vals.size:
                    assert float(row["mean"]) == pytest.approx(np.mean(vals), abs=5.01e-4)
                    assert float(row["median"]) == pytest.approx(np.median(vals), abs=5.01e-4)
                if vals.size > 1:
                    assert float(row["sd"]) == pytest.approx(np.std(vals, ddof=1), abs=5.01e-4)
                d = stats.describe(vals, cell_rng(seed, "b1", metric, per, cond), cens)
                assert (row["CI95 low"], row["CI95 high"]) == (fmt(d.ci_low), fmt(d.ci_high))
                checked += 1
    assert checked == 24
    # the hand-made data: A per robot first_seen_s = 40, 100, 300 (censored), 250, 90, 60
    a_robot = {r["condition"]: r for r in tables["first_seen_s (per robot)"]}[f"`{A}`"]
    assert (a_robot["n"], a_robot["censored"], a_robot["mean"]) == ("6", "1", fmt(840.0 / 6))
    b_team = {r["condition"]: r for r in tables["first_seen_s (per team)"]}[f"`{B}`"]
    assert (b_team["n"], b_team["censored"], b_team["mean"]) == ("3", "1", fmt((20.0 + 110.0 + 300.0) / 3))


def test_paper_tables_side_by_side_equal_those_recomputed(report):
    _, md, csv_rows = report
    tables = parse_md_tables(md)
    t1 = tables[f"table1: {PAPER['table1']['title']}"][0]
    a, b, ca, cb = paired_from_csv(csv_rows, A, B, "first_seen_s", "robot")
    r = stats.paired_t(a, b, ca, cb)
    assert t1["n a/b"] == "6/6"
    assert t1["mean a ours"] == fmt(np.mean(a), 1) and t1["mean b ours"] == fmt(np.mean(b), 1)
    assert t1["sd a ours"] == fmt(np.std(a, ddof=1), 1) and t1["sd b ours"] == fmt(np.std(b, ddof=1), 1)
    assert (t1["t ours"], t1["df ours"], t1["p ours"]) == (fmt(r.statistic_t), fmt(r.df, 2), fmt_p(r.p))
    assert (t1["mean a paper"], t1["sd a paper"], t1["mean b paper"], t1["p paper"]) == (
        "175.7",
        "99.5",
        "106.5",
        "0.0076",
    )
    assert t1["censored a/b"] == "1/2"

    t2 = tables[f"table2: {PAPER['table2']['title']}"][0]
    xa = [v for _, v, _ in values_from_csv(csv_rows, A, "unobserved_s", "robot")]
    xb = [v for _, v, _ in values_from_csv(csv_rows, B, "unobserved_s", "robot")]
    w = stats.welch_t(np.array(xa), np.array(xb))
    assert (t2["t ours"], t2["df ours"], t2["p ours"]) == (fmt(w.statistic_t), fmt(w.df, 2), fmt_p(w.p))
    assert (t2["sd a paper"], t2["p paper"]) == ("—", "0.0208")

    t3 = tables[f"table3: {PAPER['table3']['title']}"][0]
    a, b, ca, cb = paired_from_csv(csv_rows, B, A, "first_seen_s", "robot")
    ws = stats.wilcoxon_signed_rank(a, b, ca, cb)
    assert (t3["pairs"], t3["n ours"], t3["zero d"]) == ("6", str(ws.n_nonzero), str(ws.n_zero))
    assert (t3["z ours"], t3["p ours"]) == (fmt(ws.z), fmt_p(ws.p))
    assert (t3["neg. ranks ours"], t3["pos. ranks ours"]) == (
        fmt(ws.neg_rank_sum, 2),
        fmt(ws.pos_rank_sum, 2),
    )
    assert (t3["z paper"], t3["n paper"], t3["neg. ranks paper"]) == ("-0.942", "47", "475.00")
    # by hand: d = A - B per (seed, robot) = [40-20, 100-70, 300-150, 250-110, 90-300, 60-300]
    #        = [20, 30, 150, 140, -210, -240] -> ranks of |d| 1, 2, 4, 3, 5, 6: R- = 11, R+ = 10
    assert (ws.neg_rank_sum, ws.pos_rank_sum) == (11.0, 10.0)
    assert t3["censored a/b/both"] == "2/1/0"


def test_figure13_numbers_equal_those_recomputed(report):
    _, md, csv_rows = report
    table = parse_md_tables(md)["Figure: b1_figure1_unobserved_stacked.png (per robot)"]
    for row in table:
        cond = row["condition"].strip("`")
        picked = [r for r in csv_rows if r["condition"] == cond and r["robot"] != "team"]
        before = [100 * r["first_seen_s"] / r["limit_s"] for r in picked]
        after = [100 * (r["unobserved_s"] - r["first_seen_s"]) / r["limit_s"] for r in picked]
        assert row["n"] == str(len(picked))
        assert (row["before % ours"], row["after % ours"]) == (
            fmt(np.mean(before), 1),
            fmt(np.mean(after), 1),
        )
        assert row["total % ours"] == fmt(np.mean(before) + np.mean(after), 1)
        assert row["before % paper"] == "—"  # the paper's modes are not our condition ids
    hist = parse_md_tables(md)[
        "Figure: b1_figure2_histogram_first_seen_s.png (per team, 10 bins over 0–300.0)"
    ]
    assert [(h["comms.mode"], h["n"], h["censored"]) for h in hist] == [
        ("none", "3", "0"),
        ("pose", "3", "1"),
    ]


def test_pngs_exist_and_are_valid(report):
    rep, md, _ = report
    links = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert sorted(links) == sorted(p.name for p in rep.pngs)
    assert "b1_figure1_unobserved_stacked.png" in links and "b1_figure2_histogram_first_seen_s.png" in links
    assert "b1_first_seen_s.png" in links
    for p in rep.pngs:
        assert p.is_file() and p.stat().st_size > 0
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        with Image.open(p) as im:
            im.verify()
        with Image.open(p) as im:
            assert im.format == "PNG" and im.size[0] > 0 and im.size[1] > 0


def test_report_is_deterministic_and_independent_of_row_order(report, tmp_path):
    """The rows of the module's report, shuffled, with a generator of the same seed: the same bytes."""
    first, first_md, _ = report
    shuffled = make_rows()
    random.Random(3).shuffle(shuffled)
    second = write_report(shuffled, SPEC, tmp_path, np.random.default_rng(REPORT_SEED))
    assert second.report_md.read_text() == first_md
    assert second.trials_csv.read_bytes() == first.trials_csv.read_bytes()


def test_invalid_trials_are_excluded_and_listed(tmp_path):
    rows = make_rows()
    for r in rows:
        if r["condition"] == B and r["trial"] == 1 and r["robot"] == "s2":
            r["missed_commands"] = 2
            r["valid"] = False
    rep = write_report(rows, SPEC, tmp_path, np.random.default_rng(1))
    md = rep.report_md.read_text()
    tables = parse_md_tables(md)
    assert tables["Invalid trials (excluded)"] == [
        {"condition": f"`{B}`", "trial": "1", "seed": "12", "reason": "s2: 2 missed commands, marked invalid"}
    ]
    b_robot = {r["condition"]: r for r in tables["first_seen_s (per robot)"]}[f"`{B}`"]
    assert b_robot["n"] == "4"  # the whole trial is out, s1 with it
    conds = {r["condition"]: r for r in tables["Conditions"]}
    assert (conds[f"`{B}`"]["valid trials"], conds[f"`{B}`"]["invalid trials"]) == ("2", "1")
    assert len(read_trials_csv(rep.trials_csv)) == 18  # trials.csv keeps every row


def test_paper_numbers_and_references():
    assert paper_comparison("table2.particles") == {
        "a_mean": 215.8,
        "a_sd": 70.3,
        "b_mean": 153.4,
        "b_sd": 53.3,
        "p": 0.0046,
    }
    assert paper_comparison("table1.none") == {"a_mean": 175.7, "a_sd": 99.5, "b_mean": 175.7, "b_sd": 99.5}
    assert paper_comparison("table4.4v1") == {"z": -6.144, "p": 0.0, "neg_ranks": 1.0, "pos_ranks": 1274.0}
    for table in ("table3", "table4"):
        for row in PAPER[table]["rows"].values():
            assert stats.wilcoxon_n_from_rank_sums(row["neg_ranks"], row["pos_ranks"]) <= 50
    f13 = PAPER["figure13"]["rows"]["none"]
    assert f13["before_pct"] == pytest.approx(100 * 175.7 / 300) and f13["after_pct"] == pytest.approx(
        100 * (215.8 - 175.7) / 300
    )
    assert all(math.isfinite(v) for row in PAPER["figure13"]["rows"].values() for v in row.values())


def test_bad_spec_is_refused(tmp_path):
    spec = {**SPEC, "comparisons": [{**SPEC["comparisons"][0], "test": "anova"}]}
    with pytest.raises(ValueError, match="test must be one of"):
        write_report(make_rows(), spec, tmp_path, np.random.default_rng(0))
    with pytest.raises(ValueError, match="without"):
        write_report([{"experiment": "b1"}], SPEC, tmp_path, np.random.default_rng(0))


def test_experiment_without_spec_gets_descriptives(tmp_path: Path):
    rows = [dict(r, experiment="a2") for r in make_rows()]
    rep = write_report(rows, [], tmp_path, np.random.default_rng(0))
    md = rep.report_md.read_text()
    assert "## a2: a2" in md and "first_seen_s (per robot)" in parse_md_tables(md)


def test_docstring_examples():
    import doctest

    import fleet.tools.experiments.paper

    result = doctest.testmod(fleet.tools.experiments.paper)
    assert result.attempted > 0 and result.failed == 0
