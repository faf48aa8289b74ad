"""The report's plots (matplotlib, Agg), each with the Markdown table of the numbers it shows.

Figure 13's stacked bars (per condition: mean % of the trial before the first sighting and mean %
unobserved after it, beside the paper's), Figure 15's histograms of the time to locate the target per
team size and mode, and a box plot per metric with the points over it (a panel per robot and one per
team).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fleet.tools.experiments.markdown import DASH, fmt, md_table
from fleet.tools.experiments.paper import PAPER
from fleet.tools.experiments.trials import CENSORED_AT_LIMIT, TEAM, cell_rng, select, sorted_rows


def _pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (files, no display), imported at the first figure: its
    import takes 0.6 CPU-s, which a process that loads the report's tables without drawing need not pay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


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


def figure_stacked(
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
    plt = _pyplot()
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
    md += md_table(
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


def figure_histogram(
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
    plt = _pyplot()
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
    md += md_table([str(rkey), str(ckey), "n", "censored", f"mean {metric}"], body)
    return md, path


def box_plot(
    name: str,
    metric: str,
    pers: Sequence[str],
    rows: Sequence[Mapping[str, Any]],
    labels: Mapping[str, str],
    out_dir: Path,
    base_seed: int,
) -> Path:
    """One PNG per metric: a box per condition with the values over it, one panel per robot/team."""
    plt = _pyplot()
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
