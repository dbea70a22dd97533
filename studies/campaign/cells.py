"""Cells and tables of a campaign's Markdown reports (shared by :mod:`.report` and its sections)."""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["fmt", "rate_cell", "md", "pair_matrix"]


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
