"""The speed targets of the project's issues, each beside the value a run measured."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .paired import PINK_STEP, Side, ratio_between
from .versus import ONE_COMMAND

__all__ = ["targets", "versus_speedup"]


def targets(df: pd.DataFrame, commands: dict[str, float] | None,
            throughput: pd.DataFrame | None = None, versus: pd.DataFrame | None = None,
            baseline: str = "", pink: pd.DataFrame | None = None,
            distance: pd.DataFrame | None = None, paired: pd.DataFrame | None = None) -> pd.DataFrame:
    """The speed targets of the issues, each with the value this run measured.

    ``throughput`` is :func:`redres_studies.campaign.measure_throughput`'s table
    (one row per worker count), ``versus`` :func:`~redres_studies.bench.versus.reproduce_versus`'s
    against the commit ``baseline``, ``pink`` :func:`~redres_studies.bench.versus.pink_versus`'s,
    ``distance`` :func:`~redres_studies.bench.costs.distance_cost`'s and ``paired``
    :func:`~redres_studies.bench.paired.paired_ratios`', when they were measured. A target on the
    ratio of two bench rows (two scenarios, or two methods) reads the paired ratio when it was
    measured, else the ratio of the two rows.
    """
    def median(method, scenario, column="us_per_step_median"):
        if column not in df.columns:
            return np.nan
        sel = df[(df["method"] == method) & (df["scenario"] == scenario) & (df["status"] == "completed")]
        return float(sel[column].iloc[0]) if len(sel) else np.nan

    def between(num: Side, den: Side) -> float:
        return ratio_between(df, paired, num, den)

    def vs_pink(method: str, kind: str = "step") -> float:
        """method's step (or loop) on Table 4 over Pink's step there."""
        return between(Side(method, "table4", kind), PINK_STEP)

    rows = []

    def target(what, value, limit, unit="", at_least=False):
        met = value >= limit if at_least else value <= limit
        ok = "—" if not np.isfinite(value) else ("met" if met else "NOT met")
        bound = f"{'≥' if at_least else '≤'} {limit:g}{unit}"
        rows.append({"target": what, "measured": f"{value:.3g}{unit}", "limit": bound, "": ok})

    # the second rung of the speed targets (ratios against Pink in this run)
    target("vjwln step on Table 4 / Pink's", vs_pink("vjwln"), 0.30)
    target("vjwln closed loop on Table 4 / Pink's loop",
           between(Side("vjwln", "table4", "loop"), Side("pink", "table4", "loop")), 0.45)
    target("ln step on Table 4 / Pink's", vs_pink("ln"), 0.10)
    target("vjwln-robust step on Table 4 / vjwln's",
           between(Side("vjwln-robust", "table4", "step"), Side("vjwln", "table4", "step")), 1.3)
    target("hqp task-first (two levels) step on Table 4 / Pink's", vs_pink("hqp"), 1.0)
    target("hqp constraints-first (two levels) step on Table 4 / Pink's", vs_pink("hqp-constraints-first"), 1.0)
    target("vjwln step on Table 4 with acceleration limits (table4-acc) / on Table 4",
           between(Side("vjwln", "table4-acc", "step"), Side("vjwln", "table4", "step")), 1.5)
    target("vjwln closed loop on Table 5 / on Table 4",
           between(Side("vjwln", "table5", "loop"), Side("vjwln", "table4", "loop")), 1.5)
    # the third rung: the loops against Pink's *step* (Pink's loop shares our loop's overhead)
    target("vjwln closed loop on Table 4 / Pink's step", vs_pink("vjwln", "loop"), 0.20)
    target("ln closed loop on Table 4 / Pink's step", vs_pink("ln", "loop"), 0.12)
    target("vjwln step on Table 4 / Pink's (third rung)", vs_pink("vjwln"), 0.15)
    hqp_cf = median("hqp-constraints-first", "table4")
    target("hqp constraints-first step on Table 4 / Pink's (third rung)", vs_pink("hqp-constraints-first"), 0.40)
    target("hqp constraints-first step on Table 4: p95 / median",
           median("hqp-constraints-first", "table4", "us_per_step_p95") / hqp_cf, 2)
    for method in ("sns", "gpm"):
        target(f"{method} step on Table 4 / Pink's", vs_pink(method), 0.20)
    for method in ("vjwln", "ln"):
        for scenario, what in (("table5", "Table 5 (dual arm)"), ("case3", "Case III (a distance row)")):
            if (method, scenario) != ("vjwln", "table5"):  # that one is the second rung's row above
                target(f"{method} closed loop on {what} / on Table 4",
                       between(Side(method, scenario, "loop"), Side(method, "table4", "loop")), 1.5)
    target("OnlineController.step on Table 4 (vjwln), per call, each call's fastest of the repeats: p99 / median",
           median("vjwln", "table4", "call_best_us_p99") / median("vjwln", "table4", "call_best_us_median"), 3)
    target("OnlineController.step on Table 4 (vjwln), per call, one run (this machine's load included): "
           "p99 / median", median("vjwln", "table4", "call_us_p99") / median("vjwln", "table4", "call_us_median"), 3)
    target("vjwln step at 28 DOF / at 7 DOF", median("vjwln", "dof-28") / median("vjwln", "dof-7"), 2)
    for method in ("vjwln", "ln", "dls"):
        base = median(method, "table3")
        growth = max((median(method, sc) / base) / (r / 7)
                     for sc, r in (("table4", 14), ("cons-28", 28), ("cons-56", 56)))
        target(f"{method}: cost(r)/cost(7) over r/7, worst of r = 14, 28, 56 (≤ 1: at most linear)", growth, 1)
    if commands:
        target("`redres reproduce --study table3 --method ln vjwln`, wall", commands["table3 ln+vjwln"], 10, " s")
        # 60 s for Tables 3-5 (the first rung), plus 40 s allowed for the Case III studies added since
        target("`redres reproduce` (every study, every method, figures, report), wall", commands["all"], 100, " s")
    if throughput is not None and len(throughput):
        two = throughput[throughput["workers"] == 2]
        if len(two):
            target("campaign: 2 workers' speed-up over 1 worker", float(two["speedup"].iloc[0]), 1.6,
                   at_least=True)
            target("campaign: 2 workers' speed-up over 1 worker (third rung)", float(two["speedup"].iloc[0]), 1.7,
                   at_least=True)
        one = throughput[throughput["workers"] == 1]
        if len(one) and "wall_per_loop" in one:
            target("campaign on 1 worker: wall time / its closed loops' time (third rung)",
                   float(one["wall_per_loop"].iloc[0]), 1.25)
        target("campaign: scheduling overhead / compute, worst worker count",
               float(throughput["overhead"].max()), 0.05)
    if distance is not None and (distance["pairs"] == 20).any():
        twenty = distance[distance["pairs"] == 20].iloc[0]
        target("one distance row over 20 candidate pairs / the vjwln step on Table 4", float(twenty["ratio"]), 1.0)
    if versus is not None and len(versus):
        if (versus["table"] == ONE_COMMAND).any():
            target(f"`redres reproduce --study {ONE_COMMAND}` (replays off, default --jobs), speed-up over "
                   f"{baseline}'s three commands, side by side", versus_speedup(versus, one_command=True), 1.5,
                   at_least=True)
        target(f"`redres reproduce` of each of Tables 3–5 in one process (--jobs 1, replays off), speed-up over "
               f"{baseline} side by side", versus_speedup(versus), 1.5, at_least=True)
    if pink is not None and len(pink):
        target(f"Pink's step on Table 4 / at {baseline}, side by side (median of rounds)",
               float(pink["current_step_us"].median() / pink["baseline_step_us"].median()), 1.05)
        if "current_step_min_us" in pink:
            target(f"Pink's step on Table 4 / at {baseline}, side by side (fastest block of all rounds)",
                   float(pink["current_step_min_us"].min() / pink["baseline_step_min_us"].min()), 1.05)
    return pd.DataFrame(rows)


def versus_speedup(versus: pd.DataFrame, one_command: bool = False) -> float:
    """Baseline over current wall time, each side's median over the rounds.

    Of the three per-table rows (sum of the per-table medians), or with
    ``one_command`` of the rows timing one command for the three tables.
    """
    whole = versus["table"] == ONE_COMMAND
    if one_command:
        return float(versus.loc[whole, "baseline_s"].median() / versus.loc[whole, "current_s"].median())
    per = versus[~whole].groupby("table")[["baseline_s", "current_s"]].median()
    return float(per["baseline_s"].sum() / per["current_s"].sum())
