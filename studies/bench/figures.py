"""The scaling plots of the benchmark (cost against joints, against constraint rows)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from redres.atomic import atomic_path

from .scenarios import REFERENCE, SCENARIOS

__all__ = ["plots"]


def plots(df: pd.DataFrame, figdir: Path) -> dict[str, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figdir.mkdir(parents=True, exist_ok=True)
    out = {}
    for series, xcol, xlabel, fname in (("dof", "n_dof", "degrees of freedom n", "bench_dof.png"),
                                        ("constraints", "n_constraints", "constraint rows r (7-DOF arm)",
                                         "bench_constraints.png")):
        names = [s.name for s in SCENARIOS.values() if series in s.series]
        sub = df[df["scenario"].isin(names)]
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=False)
        for method, grp in sub.groupby("method"):
            ok = grp[grp["status"] == "completed"].sort_values(xcol)
            if ok.empty:
                continue
            style = dict(marker="o", lw=2.5 if method == REFERENCE else 1.5,
                         ls="--" if method == REFERENCE else "-")
            axes[0].plot(ok[xcol], ok["us_per_step_median"], label=method, **style)
            axes[1].plot(ok[xcol], ok["loop_us_median"], label=method, **style)
        for ax, title in zip(axes, ("resolver step (replayed inputs)", "full loop step"), strict=True):
            ax.set_xlabel(xlabel)
            ax.set_ylabel("µs per step (median over blocks)")
            ax.set_title(title)
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
        if not sub.empty:
            axes[1].legend(fontsize=8, loc="best")
        fig.tight_layout()
        path = figdir / fname
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120, format="png")
        plt.close(fig)
        out[series] = path
    return out
