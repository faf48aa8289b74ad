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
- PNGs (:mod:`fleet.tools.experiments.figures`): Figure 13's stacked bars (per condition: mean % of the trial before the first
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

``PAPER`` (:mod:`fleet.tools.experiments.paper`, from ``paper.yaml``) holds the paper's published numbers
with the section and table each comes from; the rows and ``trials.csv`` are :mod:`fleet.tools.experiments.trials`'.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fleet.tools.experiments import stats
from fleet.tools.experiments.figures import box_plot, figure_histogram, figure_stacked
from fleet.tools.experiments.markdown import DASH, fmt, fmt_p, md_table
from fleet.tools.experiments.paper import PAPER, paper_comparison
from fleet.tools.experiments.trials import (
    METRICS,
    PERS,
    TESTS,
    cell_rng,
    invalid_trials,
    pair,
    select,
    sorted_rows,
    trial_key,
    write_trials_csv,
)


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
            out += md_table(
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
            out += md_table(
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
            out += md_table(
                ["condition", "label", "n", "censored", "mean", "sd", "median", "CI95 low", "CI95 high"], body
            )
    return out, shown


Progress = Callable[[str, int, int], None]
"""``progress(what, done, total)``: :func:`write_report` names each step before it takes it, with the
steps done and the steps in all (a box plot per metric that has data: the total settles once the
statistics are done); a last call has ``done == total``."""


@dataclass
class _Steps:
    progress: Progress | None
    done: int = 0
    total: int = 0

    def start(self, what: str) -> None:
        if self.progress is not None:
            self.progress(what, self.done, self.total)
        self.done += 1


def _planned_steps(spec: Mapping[str, Any]) -> int:
    """The statistics, each figure, a box plot per metric (at most)."""
    return 1 + len(spec.get("figures") or []) + len(spec.get("metrics") or METRICS)


def _experiment_section(
    spec: Mapping[str, Any],
    all_rows: Sequence[Mapping[str, Any]],
    invalid: Mapping[tuple[str, str, int], str],
    out_dir: Path,
    base_seed: int,
    steps: _Steps | None = None,
) -> tuple[list[str], list[Path]]:
    steps = steps if steps is not None else _Steps(None)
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
    out += md_table(["condition", "label", "params", "valid trials", "invalid trials"], body)
    steps.start(f"{name}: the paper's tables and the descriptives")
    out += _comparison_tables(spec, rows, labels)
    metrics = [str(m) for m in (spec.get("metrics") or METRICS)]
    desc, shown = _descriptives(name, rows, labels, metrics, base_seed)
    box_metrics = list(dict.fromkeys(m for m, _ in shown))
    steps.total -= len(metrics) - len(box_metrics)
    pngs: list[Path] = []
    figs_md = ["### Figures", ""]
    for idx, f in enumerate(spec.get("figures") or [], start=1):
        kind = f.get("kind")
        steps.start(f"{name}: figure {idx} ({kind})")
        if kind == "unobserved_stacked":
            md, path = figure_stacked(name, idx, f, rows, labels, out_dir)
        elif kind == "histogram":
            md, path = figure_histogram(name, idx, f, rows, out_dir)
        else:
            raise ValueError(f"unknown figure kind {kind!r}; expected unobserved_stacked or histogram")
        figs_md += md
        pngs.append(path)
    for metric in box_metrics:
        steps.start(f"{name}: box plot of {metric}")
        pers = [per for m, per in shown if m == metric]
        path = box_plot(name, metric, pers, rows, labels, out_dir, base_seed)
        figs_md += [f"![{metric} per {' and per '.join(pers)}]({path.name})", ""]
        pngs.append(path)
    out += figs_md + desc
    out += ["### Invalid trials (excluded)", ""]
    bad_rows = sorted((k, v) for k, v in invalid.items() if k[0] == name)
    if bad_rows:
        seeds = {trial_key(r): r["seed"] for r in exp_rows}
        out += md_table(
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
`numpy.random.default_rng([{seed}, crc32("experiment/metric/per/condition")])` (`fleet.tools.experiments.trials.cell_rng`).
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
    progress: Progress | None = None,
) -> Report:
    """Write trials.csv, report.md and the PNGs for ``rows`` into ``out_dir`` (created if missing).

    ``spec`` is one experiment's spec or a list of them (see the module docstring); an experiment in
    the rows without a spec gets the descriptives only. ``rng`` gives the one base seed from which every
    random number of the report (bootstrap, jitter) is derived. ``progress`` hears of every step
    (:data:`Progress`): a big experiment's report takes a minute.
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
    steps = _Steps(progress, total=sum(_planned_steps(s) for s in specs))
    for s in specs:
        section, pngs = _experiment_section(s, all_rows, invalid, out, base_seed, steps)
        md += section
        report.pngs += pngs
    report.report_md.write_text("\n".join(md).rstrip() + "\n")
    if progress is not None:
        progress("written", steps.done, steps.done)
    return report


def report_progress(name: str, progress: bool, err: Any) -> Progress | None:
    """The report's steps on a bar on ``err`` (without ``progress``, a line): statistics and figures
    of a big experiment take a minute."""
    if not progress:
        print(f"experiment {name}: writing the report (tables, statistics, figures)", file=err, flush=True)
        return None
    from tqdm import tqdm

    bar = tqdm(desc=f"{name} report", unit="step", file=err, dynamic_ncols=True, total=1)

    def step(what: str, done: int, total: int) -> None:
        bar.total, bar.n = total, done
        bar.set_postfix_str(what)  # redraws
        if done == total:
            bar.close()

    return step
