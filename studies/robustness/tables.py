"""The campaign tables of the robustness report: outcome counts, the issue's targets, costs.

Pure functions of a campaign's ``runs.parquet`` rows (no runs are made here). The
outcome of a run and the Wilson intervals are the campaign's own
(:func:`redres_studies.campaign.stats.outcome`, :func:`~redres_studies.campaign.stats.wilson_interval`,
:func:`~redres_studies.campaign.stats.paired_comparison`): *kept* = completed with
every margin ≥ −its success tolerance (``satisfied``, :mod:`redres.tolerance`), *violating* =
completed with a margin below that, *failed* / *diverged* / *error* = did not complete.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from redres.errors import InputError

from ..campaign.report import seed_ranges
from ..campaign.stats import outcome, paired_comparison, wilson_interval

__all__ = ["TARGETS", "MIN_SEEDS", "COUNT_METHODS", "ROBUST", "load_campaign", "outcome_counts",
           "target_table", "cost_table"]

#: The issue's success targets for ``vjwln-robust``, per family (completed and kept).
TARGETS = {"case1": 0.99, "urdf": 0.99, "case1-vel": 0.97, "dual-arm": 0.97}
#: Seeds per family the issue asks of the measuring campaign.
MIN_SEEDS = 200
#: The methods whose outcomes are counted, in report order.
COUNT_METHODS = ("vjwln", "vjwln-robust", "sns")
ROBUST = "vjwln-robust"
_FAILURES = ("failed", "diverged", "error")


def load_campaign(path: str | Path) -> pd.DataFrame:
    """The rows of ``path/runs.parquet`` (read only).

    Raises
    ------
    InputError
        ``path`` is not a directory, has no ``runs.parquet``, or the file
        cannot be read or lacks the campaign's key and outcome columns.
    """
    path = Path(path)
    if not path.is_dir():
        raise InputError(f"--campaign {str(path)!r} is not a directory; give a campaign's output directory "
                         "(the --out of `redres campaign`)")
    runs_path = path / "runs.parquet"
    if not runs_path.is_file():
        raise InputError(f"--campaign {str(path)!r} has no runs.parquet; is it a campaign's output directory?")
    try:
        runs = pd.read_parquet(runs_path)
    except Exception as exc:  # pyarrow's own errors: a truncated or foreign file
        raise InputError(f"--campaign {str(path)!r}: runs.parquet cannot be read ({type(exc).__name__}: {exc})") \
            from exc
    missing = sorted({"family", "robot", "seed", "method", "status", "satisfied", "iae"} - set(runs.columns))
    if missing:
        raise InputError(f"--campaign {str(path)!r}: runs.parquet lacks the columns {missing}")
    return runs


def outcome_counts(runs: pd.DataFrame, label: str, methods=COUNT_METHODS) -> pd.DataFrame:
    """Per (family, robot, method) of ``methods``: the counts of each outcome, the success
    rate over the accepted runs and its 95 % Wilson interval."""
    rows: list[dict] = []
    if runs.empty:
        return pd.DataFrame(rows)
    frame = runs[runs["method"].isin(methods)]
    result = outcome(frame) if len(frame) else pd.Series(dtype=str)
    for (family, robot, method), group in frame.groupby(["family", "robot", "method"], sort=True):
        res = result.loc[group.index]
        accepted = int((res != "unsupported").sum())
        kept = int((res == "success").sum())
        low, high = wilson_interval(kept, accepted)
        rows.append({"campaign": label, "family": family, "robot": robot, "method": method,
                     "seeds": seed_ranges(group["seed"]), "runs": len(group), "kept": kept,
                     **{name: int((res == name).sum()) for name in _FAILURES},
                     "violating": int((res == "violation").sum()), "unsupported": len(group) - accepted,
                     "success_rate": kept / accepted if accepted else math.nan,
                     "ci_low": low, "ci_high": high})
    out = pd.DataFrame(rows)
    order = {m: i for i, m in enumerate(methods)}
    return out.assign(_o=out["method"].map(order)).sort_values(["family", "robot", "_o"]).drop(columns="_o") \
        .reset_index(drop=True)


def _verdict(ok: bool | None) -> str:
    return "no data" if ok is None else ("met" if ok else "NOT met")


def target_table(campaigns: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The issue's targets for ``vjwln-robust``, measured on every campaign that ran it.

    Rows (``campaign``, ``target``, ``family``, ``measured``, ``required``,
    ``verdict`` = met / NOT met / no data):

    - success rate ≥ :data:`TARGETS` per family (the point estimate; the Wilson
      interval is in ``measured``);
    - seeds per family ≥ :data:`MIN_SEEDS` (the size the issue asks of the
      measuring campaign);
    - no run diverged, over all families;
    - median IAE ≤ ``sns``'s over the seeds where both succeeded, per family
      (no data where ``sns`` accepted no scenario or none was a success of both).
    """
    rows = []
    for label, runs in campaigns.items():
        robust = runs[runs["method"] == ROBUST]
        if robust.empty:
            continue
        counts = outcome_counts(runs, label, (ROBUST,))
        for family, need in TARGETS.items():
            mine = counts[counts["family"] == family]
            if mine.empty:
                rows.append(_row(label, "kept every constraint", family, "no runs", f"≥ {need:.0%}", None))
                rows.append(_row(label, "seeds per family", family, "0", f"≥ {MIN_SEEDS}", False))
                continue
            kept, accepted = int(mine["kept"].sum()), int(mine["runs"].sum() - mine["unsupported"].sum())
            rate = kept / accepted if accepted else math.nan
            low, high = wilson_interval(kept, accepted)
            measured = f"{kept}/{accepted} = {rate:.1%} [{low:.1%}, {high:.1%}]" if accepted else "none accepted"
            rows.append(_row(label, "kept every constraint", family, measured, f"≥ {need:.0%}",
                             None if not accepted else rate >= need))
            seeds = robust.loc[robust["family"] == family, "seed"].nunique()
            rows.append(_row(label, "seeds per family", family, str(seeds), f"≥ {MIN_SEEDS}", seeds >= MIN_SEEDS))
        diverged = int((robust["status"] == "diverged").sum())
        rows.append(_row(label, "never diverges", "all", f"{diverged} of {len(robust)} runs diverged", "0",
                         diverged == 0))
        pair = runs[runs["method"].isin([ROBUST, "sns"])]
        paired = paired_comparison(pair, [ROBUST, "sns"]) if pair["method"].nunique() == 2 else pd.DataFrame()
        for family in TARGETS:
            got = paired[paired["family"] == family] if len(paired) else paired
            if got.empty or int(got["both"].sum()) == 0:
                sns = runs[(runs["method"] == "sns") & (runs["family"] == family)]
                why = ("no sns runs" if sns.empty else "sns unsupported here"
                       if (sns["status"] == "unsupported").all() else
                       "no seed both ran" if got.empty or int(got["n_pairs"].sum()) == 0
                       else "no seed where both succeeded")
                rows.append(_row(label, "median IAE ≤ sns's (both succeed)", family, why, "≤ sns", None))
                continue
            g = got.iloc[0]
            measured = f"{g['iae_median_a']:.3g} vs {g['iae_median_b']:.3g} m·s on {int(g['both'])} seeds"
            rows.append(_row(label, "median IAE ≤ sns's (both succeed)", family, measured, "≤ sns",
                             bool(g["iae_median_a"] <= g["iae_median_b"])))
    return pd.DataFrame(rows)


def _row(label, target, family, measured, required, ok) -> dict:
    return {"campaign": label, "target": target, "family": family, "measured": measured, "required": required,
            "verdict": _verdict(ok)}


def cost_table(campaigns: dict[str, pd.DataFrame], methods=COUNT_METHODS) -> pd.DataFrame:
    """Median per-step cost [µs] (of the runs' ``us_per_step_median``) per campaign, family and
    method, and the ratio of ``vjwln-robust`` to ``vjwln`` where a campaign ran both."""
    rows = []
    for label, runs in campaigns.items():
        if "us_per_step_median" not in runs:
            continue
        frame = runs[runs["method"].isin(methods)]
        for family, group in frame.groupby("family", sort=True):
            med = group.groupby("method")["us_per_step_median"].median()
            row = {"campaign": label, "family": family,
                   **{f"{m} [µs]": float(med.get(m, math.nan)) for m in methods}}
            both = {"vjwln", ROBUST} <= set(med.index)
            row["vjwln-robust / vjwln"] = float(med[ROBUST] / med["vjwln"]) if both else math.nan
            rows.append(row)
    return pd.DataFrame(rows)
