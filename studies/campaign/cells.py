"""Cells and tables of a campaign's Markdown reports (shared by :mod:`.report` and its sections)."""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["fmt", "rate_cell", "md", "pair_matrix", "seed_ranges"]


def fmt(value, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "—"
    return f"{value:.{digits}g}"


def rate_cell(rate, low, high) -> str:
    if np.isnan(rate):
        return "—"
    return f"{rate:.2f} [{low:.2f}, {high:.2f}]"


def md(frame: pd.DataFrame) -> str:
    return frame.to_markdown(index=False) if len(frame) else "(none)"


def pair_matrix(paired: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Cell (A, B): seeds where A succeeded and B did not."""
    present = [m for m in order if m in set(paired["method_a"]) | set(paired["method_b"])]
    cells = pd.DataFrame("", index=present, columns=present)
    for rec in paired.to_dict("records"):
        cells.loc[rec["method_a"], rec["method_b"]] = str(rec["a_only"])
        cells.loc[rec["method_b"], rec["method_a"]] = str(rec["b_only"])
    for m in present:
        cells.loc[m, m] = "·"
    return cells.rename_axis("A \\ B").reset_index()


def seed_ranges(seeds) -> str:
    """Seeds as compact ranges: [0, 1, 2, 5, 7, 8] → "0–2, 5, 7–8"."""
    values = sorted({int(s) for s in seeds})
    parts, start = [], None
    for i, s in enumerate(values):
        if start is None:
            start = s
        if i + 1 == len(values) or values[i + 1] != s + 1:
            parts.append(f"{start}" if start == s else f"{start}–{s}")
            start = None
    return ", ".join(parts)
