"""A campaign report's figures (``DIR/figures/*.png``), drawn from stored rows.

Success rates with their Wilson intervals, and box plots of a column per
method (IAE, largest violation, the deployability ratios), one panel per
(family, robot). :func:`campaign_figures` draws the set ``CAMPAIGN.md`` shows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from redres.deployability import RATIOS
from redres.figures import _pyplot, _save
from redres.tolerance import TolerancePolicy

from .stats import NOT_JUDGED, judged, outcome

__all__ = ["groups", "plot_success", "plot_distribution", "campaign_figures"]


def groups(frame: pd.DataFrame) -> list[tuple[str, str]]:
    """The (family, robot) pairs of ``frame``'s rows, sorted: one panel each."""
    return sorted({(f, r) for f, r in frame[["family", "robot"]].itertuples(index=False)})


def plot_success(summary: pd.DataFrame, order: list[str], path: Path) -> Path:
    """Success rate with its 95 % Wilson interval, per method, one panel per (family, robot)."""
    plt = _pyplot()
    panels = groups(summary)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 0.35 * len(order) + 1.6),
                             squeeze=False, sharey=True)
    for ax, (family, robot) in zip(axes[0], panels, strict=True):
        sub = summary[(summary["family"] == family) & (summary["robot"] == robot)].set_index("method")
        y = np.arange(len(order))
        rate = np.array([sub["success_rate"].get(m, np.nan) for m in order], dtype=float)
        low = np.array([sub["success_ci_low"].get(m, np.nan) for m in order], dtype=float)
        high = np.array([sub["success_ci_high"].get(m, np.nan) for m in order], dtype=float)
        # the interval's ends can sit a rounding error past a rate of 0 or 1
        xerr = np.clip([rate - low, high - rate], 0.0, None)
        ax.errorbar(rate, y, xerr=xerr, fmt="o", capsize=3)
        ax.set_yticks(y, order)
        ax.set_xlim(-0.02, 1.02)
        ax.set_ylim(len(order) - 0.5, -0.5)  # first method on top (shared axis: set, not toggled)
        ax.set_xlabel("success rate (95 % Wilson interval)")
        ax.set_title(f"{family} / {robot}", fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def plot_distribution(runs: pd.DataFrame, column: str, order: list[str], path: Path, *,
                      successes_only: bool, label: str, floor: float, mark: float | None = None) -> Path:
    """Box plots of ``column`` per method (log axis, values below ``floor`` drawn at it),
    one panel per (family, robot); ``mark`` draws a dashed line (e.g. the tolerance)."""
    plt = _pyplot()
    result = outcome(runs)
    keep = result.eq("success") if successes_only else ~result.isin(NOT_JUDGED)
    frame = runs[keep]
    panels = groups(runs)
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 0.35 * len(order) + 1.6),
                             squeeze=False, sharey=True)
    for ax, (family, robot) in zip(axes[0], panels, strict=True):
        sub = frame[(frame["family"] == family) & (frame["robot"] == robot)]
        data, infinite = [], 0
        for m in order:
            values = sub.loc[sub["method"] == m, column].to_numpy(dtype=float)
            infinite += int(np.isinf(values).sum())
            data.append(np.maximum(values[np.isfinite(values)], floor))  # NaN: no log (failed early)
        positions = [i for i, d in enumerate(data) if d.size]
        if positions:
            ax.boxplot([data[i] for i in positions], positions=positions, orientation="horizontal", widths=0.6)
        if mark is not None:
            ax.axvline(mark, color="k", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yticks(range(len(order)), order)
        ax.set_ylim(len(order) - 0.5, -0.5)
        ax.set_xlabel(f"{label} (≤ {floor:g} drawn at {floor:g})")
        note = f" ({infinite} unmeasurable, not shown)" if infinite else ""
        ax.set_title(f"{family} / {robot}{note}", fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def campaign_figures(runs: pd.DataFrame, summary: pd.DataFrame, order: list[str], tolerance: TolerancePolicy,
                     figdir: Path) -> dict[str, Path]:
    """Draw a campaign's figures into ``figdir``: caption → PNG path, in the order CAMPAIGN.md shows them.

    Success rate, IAE of successful runs, largest violation (dashed: the default
    success tolerance) and, for the runs with a deployable verdict, each ratio of
    :data:`redres.deployability.RATIOS` (dashed: the limit, 1).
    """
    figures = {
        "success rate": plot_success(summary, order, figdir / "success_rate.png"),
        "IAE of successful runs": plot_distribution(runs, "iae", order, figdir / "iae.png",
                                                    successes_only=True, label="IAE [m·s]", floor=1e-9),
        "max. violation (dashed: the default success tolerance)": plot_distribution(
            runs, "max_violation", order, figdir / "max_violation.png", successes_only=False,
            label="max. violation", floor=1e-12, mark=tolerance.default),
    }
    if judged(runs):
        profiled = runs[runs["deployable"].notna()]
        for ratio, kind in RATIOS.items():
            if ratio in profiled and profiled[ratio].notna().any():
                figures[f"{ratio} (largest |{kind.replace('_', ' ')}| / limit; dashed: 1)"] = plot_distribution(
                    profiled, ratio, order, figdir / f"{ratio}.png", successes_only=False,
                    label=ratio, floor=1e-6, mark=1.0)
    return figures
