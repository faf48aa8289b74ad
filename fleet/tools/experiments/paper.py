"""The paper's published numbers, read from ``paper.yaml`` beside this module.

``PAPER`` maps a table or figure of the paper (``table1`` to ``table4``, ``figure13``, ``figure15``) to
its source, title, metric, test and rows, as ``paper.yaml`` has them; Figure 13's rows, which the paper
does not print, are derived from Tables 1 and 2 here. :func:`paper_comparison` turns a reference such as
``"table1.pose"`` into the ``paper`` numbers of one comparison of the report.
"""

from __future__ import annotations

from importlib import resources
from typing import Any

import yaml


def _load() -> dict[str, dict[str, Any]]:
    paper: dict[str, dict[str, Any]] = yaml.safe_load(
        resources.files(__package__).joinpath("paper.yaml").read_text(encoding="utf-8")
    )
    f13 = paper["figure13"]
    before, unobserved = paper[f13["derived_from"]["before"]], paper[f13["derived_from"]["unobserved"]]
    limit_s = float(f13["limit_s"])
    f13["rows"] = {
        mode: {
            "before_pct": 100.0 * row["mean_s"] / limit_s,
            "after_pct": 100.0 * (unobserved["rows"][mode]["mean_s"] - row["mean_s"]) / limit_s,
        }
        for mode, row in before["rows"].items()
    }
    return paper


PAPER: dict[str, dict[str, Any]] = _load()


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
