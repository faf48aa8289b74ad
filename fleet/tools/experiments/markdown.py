"""Numbers and tables as ``report.md`` prints them."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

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


def md_table(header: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    """A Markdown table, one string a line, and a blank line after it."""
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(cells) + " |" for cells in body]
    return [*out, ""]
