"""Figures of typical failures for the robustness report: σ_min, weights, worst margin.

One PNG per reproducer, ``out/figures/robustness_<name>.png``: three panels over
time, one line per method (old ``vjwln``, ``vjwln``, ``vjwln-robust``):

1. σ_min of J_v W⁻¹ J_vᵀ (log scale, round-off below 1e-16 drawn at 1e-16) with
   each run's damping threshold ε;
2. the smallest weight w_i (43) over the rows (0: a row fully suppressed), with
   the binding level 0.1;
3. the worst margin over the rows (row units: rad, rad/s or m; symmetric log
   scale, since a diverging run leaves its limits by orders of magnitude).

Drawn with :mod:`redres.figures`'s helpers (Agg backend, decimation, atomic save).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from redres.figures import _every, _pyplot, _save
from redres.vjwln import BINDING_WEIGHT

from .runs import Run

__all__ = ["plot_reproducer"]

_FLOOR = 1e-16  # σ_min below this is round-off; drawn at the floor
_COLOURS = {"vjwln (old)": "tab:red", "vjwln": "tab:blue", "vjwln-robust": "tab:green"}


def plot_reproducer(runs: dict[str, Run], path: Path, title: str) -> Path:
    """Draw the three panels for the runs of one reproducer (label → run); returns ``path``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the last sample of a run has no weights
        return _draw(runs, path, title)


def _draw(runs: dict[str, Run], path: Path, title: str) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for label, r in reversed(list(runs.items())):  # the old scheme on top
        if r.log is None:
            continue
        log, colour = r.log, _COLOURS.get(label)
        sl = _every(len(log.t))
        t = log.t[sl]
        sigma = log.diagnostics["sigma_min"][sl]
        end = f" ({r.status})" if r.status != "completed" else ""
        axes[0].semilogy(t, np.maximum(sigma, _FLOOR), color=colour, lw=1, label=label + end)
        axes[0].axhline(r.threshold, color=colour, lw=0.8, ls=":")
        weights = log.diagnostics["weights"][sl]
        axes[1].plot(t, np.nanmin(weights, axis=1) if weights.size else t * np.nan, color=colour, lw=1)
        margins = log.margins[sl]
        axes[2].plot(t, np.nanmin(margins, axis=1) if margins.size else t * np.nan, color=colour, lw=1)
    axes[0].set_ylabel(f"σ_min of J_v W⁻¹ J_vᵀ (≥ {_FLOOR:g})")
    handles, labels = axes[0].get_legend_handles_labels()
    axes[0].legend(handles[::-1], labels[::-1], loc="lower left", fontsize=8)
    axes[0].set_title(title + "  (dotted: each run's ε)", fontsize=10)
    axes[1].axhline(BINDING_WEIGHT, color="0.5", lw=0.8, ls="--")
    axes[1].set_ylabel("min weight w_i (43)")
    axes[1].set_ylim(-0.05, 1.05)
    axes[2].axhline(0.0, color="k", lw=0.8)
    axes[2].set_yscale("symlog", linthresh=1e-3)
    axes[2].set_ylabel("worst margin (row units)")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _save(fig, Path(path))
