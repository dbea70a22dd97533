"""``bench.md``: the benchmark's rows, ratios, scaling plots, targets and profile as Markdown."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from redres.atomic import write_text

from ..machine import hardware_line
from .scenarios import REFERENCE, SCENARIOS
from .targets import targets, versus_speedup
from .timing import BenchSettings
from .versus import ONE_COMMAND

__all__ = ["write_report"]


def _with_ratios(df: pd.DataFrame) -> pd.DataFrame:
    """Add ``ratio_vs_pink`` (resolver medians) and ``loop_ratio_vs_pink`` per scenario."""
    df = df.copy()
    df["ratio_vs_pink"] = np.nan
    df["loop_ratio_vs_pink"] = np.nan
    for _scenario, grp in df.groupby("scenario", sort=False):
        ref = grp[(grp["method"] == REFERENCE) & (grp["status"] == "completed")]
        if ref.empty:
            continue
        df.loc[grp.index, "ratio_vs_pink"] = grp["us_per_step_median"] / ref["us_per_step_median"].iloc[0]
        df.loc[grp.index, "loop_ratio_vs_pink"] = grp["loop_us_median"] / ref["loop_us_median"].iloc[0]
    return df


def _md_table(df: pd.DataFrame, columns: list[tuple[str, str, int]]) -> str:
    """A Markdown table of ``columns`` (name, title, decimals; −1 = as text) via pandas."""
    frame = pd.DataFrame({
        title: (df[col].map(lambda x, d=digits: "—" if pd.isna(x) else f"{x:.{d}f}") if digits >= 0
                else df[col].astype(str))
        for col, title, digits in columns
    })
    return frame.to_markdown(index=False, disable_numparse=True)


def _profile_section(prof: dict | None) -> list[str]:
    if prof is None:
        return ["## Profile of the vjwln step", "", "Not run (scenarios subset)."]
    parts, parts5 = prof["parts"], prof["parts_table5"]
    total, total5 = sum(parts.values()), sum(parts5.values())
    lines = ["## Profile of the vjwln step (Table 4's scenario)", "",
             f"n = {prof['n_dof']}, r = {prof['n_constraints']} (> n: the weighted left inverse (45)-(47) path), "
             f"{prof['steps']} closed-loop steps; each part timed separately every step (median µs; the "
             "timer calls add about a µs per part). Table 5's dual arm (n = 14, relative task, sphere) "
             "for comparison:", "",
             "| part | table4 µs | share | table5 µs | share |", "|---|---|---|---|---|"]
    for name, us in parts.items():
        us5 = parts5[name]
        lines.append(f"| {name} | {us:.1f} | {us / total:.0%} | {us5:.1f} | {us5 / total5:.0%} |")
    lines += [f"| total | {total:.1f} | 100% | {total5:.1f} | 100% |", "",
              f"Inside `step` (cProfile, which inflates Python-level costs; {prof['profiled_us_per_step']:.0f} µs "
              "per profiled step), share of own time:", "", "| category | share |", "|---|---|"]
    for name, share in prof["categories"].items():
        lines.append(f"| {name} | {share:.0%} |")
    lines += ["", "Heaviest functions (own time per step under cProfile):", "",
              "| function | calls/step | µs/step |", "|---|---|---|"]
    for label, calls, us in prof["top"]:
        lines.append(f"| `{label}` | {calls:.1f} | {us:.1f} |")
    lines += ["", "Cost of single numpy calls at these sizes (µs per call, no profiler): the floor that "
              "per-call overhead sets on a step made of a few dozen such calls; the step calls LAPACK "
              "directly (redres.numerics.lapack) instead of numpy.linalg's wrappers:", "",
              "| call | µs |", "|---|---|"]
    for name, us in prof["kernels"].items():
        lines.append(f"| {name} | {us:.2f} |")
    return lines


def _extent(settings: BenchSettings, df: pd.DataFrame) -> str:
    """How many steps each recording run lasted (the whole run when ``blocks`` is None)."""
    if settings.blocks is not None:
        return f"{settings.warmup + settings.blocks * settings.block_steps} steps"
    steps = sorted({settings.warmup + int(b) * settings.block_steps for b in df["blocks"].dropna()})
    return f"its whole duration ({' or '.join(str(n) for n in steps) or '?'} steps)"


def _blocks(settings: BenchSettings) -> str:
    return "as many as it holds:" if settings.blocks is None else str(settings.blocks)


def _distance_section(distance: pd.DataFrame | None) -> list[str]:
    """The cost of one distance row (:func:`~redres_studies.bench.costs.distance_cost`)."""
    lines = ["## Distance rows (Case III's collision avoidance)", ""]
    if distance is None or distance.empty:
        return lines + ["Skipped (quick mode or scenario subset).", ""]
    return lines + ["One `DistanceConstraint` row over k candidate link–ball pairs of the paper's arm, every "
                    "pair within the activation distance (coal's distances, witness points, gradient and "
                    "drift; `redres_studies.paper.distance_cost`), timed interleaved with the `vjwln` step on "
                    "Table 4's scenario (median µs):", "",
                    distance.to_markdown(index=False, floatfmt=".3g"), ""]


def _paired_section(paired: pd.DataFrame | None) -> list[str]:
    """The ratios timed side by side (:func:`~redres_studies.bench.paired.paired_ratios`)."""
    if paired is None or paired.empty:
        return []
    rounds = int(paired["rounds"].iloc[0])
    return ["## Ratios timed side by side", "",
            "The bench times each row once, at its own moment of a run of several minutes, and a shared "
            "machine's speed drifts meanwhile. Each ratio below, between two rows (two scenarios, or two "
            f"methods), is timed again in {rounds} rounds, both sides back to back in alternating order, each "
            "as in the tables above (the whole run's blocks; *loop*: a fresh closed loop, *step*: the replay); "
            "*ratio* is the median of the rounds' ratios, *min* and *max* their range, the µs the medians "
            "over the rounds (`redres_studies.bench.paired`).", "",
            paired.drop(columns=["rounds", *(["message"] if not paired["message"].astype(bool).any() else [])])
            .rename(columns={"ratio_min": "min", "ratio_max": "max", "numerator_us": "numerator µs",
                             "denominator_us": "denominator µs"}).to_markdown(index=False, floatfmt=".3g"), ""]


def _versus_section(versus: pd.DataFrame | None, baseline: str, pink: pd.DataFrame | None) -> list[str]:
    """The side-by-side comparison with an earlier commit (:mod:`redres_studies.bench.versus`)."""
    lines = ["## Against an earlier commit, side by side", ""]
    if versus is None or versus.empty:
        if baseline:  # asked for, and it failed
            return lines + [f"Not measured: the side-by-side run with {baseline}.", ""]
        return lines + ["Not measured in this run (`redres bench --versus PYTHON`, PYTHON the interpreter of an "
                        "installation of the earlier commit; see the README's speed section).", ""]
    whole = versus["table"] == ONE_COMMAND
    methods = versus.groupby("table", sort=False)["methods"].first()
    lines += [f"`redres reproduce --study T --jobs 1` in an installation of commit {baseline} and in this one, "
              "alternating which goes first; this one runs the methods the baseline completed, without the 3D "
              f"replays. Then, each round, the one command `redres reproduce --study {ONE_COMMAND} --method M... "
              "--no-replays` here (default `--jobs`: the runs on a local cluster of worker processes), against "
              "the sum of the baseline's three (`redres_studies.bench.versus`). Wall times in seconds, each "
              "command its own process:", "",
              versus.drop(columns="methods").to_markdown(index=False, floatfmt=".3g"), "",
              f"Methods: {'; '.join(f'{t}: {m}' for t, m in methods.items())}.",
              "", f"Speed-up, each table in one process (sum of the per-table medians): {versus_speedup(versus):.2f}×."]
    if whole.any():
        lines += [f"Speed-up, the one command (median of the rounds): {versus_speedup(versus, one_command=True):.2f}×."]
    lines += [""]
    if pink is not None and not pink.empty:
        lines += ["Pink, the reference of every ratio, timed the same way in both installations (the bench's "
                  "Table 4 scenario, full settings; µs):", "", pink.to_markdown(index=False, floatfmt=".1f"), ""]
    return lines


def write_report(df: pd.DataFrame, out: Path, figures: dict[str, Path], settings: BenchSettings,
                 studies: pd.DataFrame | None, prof: dict | None, elapsed: float,
                 commands: dict[str, float] | None = None,
                 throughput: pd.DataFrame | None = None, versus: pd.DataFrame | None = None,
                 baseline: str = "", pink: pd.DataFrame | None = None,
                 distance: pd.DataFrame | None = None, paired: pd.DataFrame | None = None) -> Path:
    """``out/bench.md`` from the benchmark rows (generated; no hand-written numbers)."""
    df = _with_ratios(df)
    lines = ["# redres bench: per-step compute cost", "",
             f"Generated by `redres bench` ({'quick' if settings.warmup < 100 else 'full'} mode) in "
             f"{elapsed:.0f} s.", "", hardware_line(), "",
             "Method (see `redres_studies.bench`): each resolver first runs the scenario in the simulator for "
             f"{_extent(settings, df)} (warm-up and recording); its "
             f"recorded inputs are replayed: {settings.warmup} untimed steps, then {_blocks(settings)} timed blocks of "
             f"{settings.block_steps} consecutive `step` calls (µs per step = block time / "
             f"{settings.block_steps}; median, p95 and min over the blocks). *Loop* is a fresh closed loop "
             "(kinematics, task map, trajectory, constraint evaluation, resolver, integration; no logging), "
             "timed the same way. Pink runs its own forward kinematics inside `step`, the others reuse the "
             "loop's: compare the loop columns for like with like. Ratios are medians divided by Pink's on "
             "the same scenario (— when Pink cannot run it). *Call* is the latency of one "
             "`redres.OnlineController.step` (what a robot's control loop calls each period) in a "
             "hand-written loop feeding back the integrated command: each of the loop's timed steps timed "
             f"alone (median, p99, max over the calls of one run; *best*: each call's fastest of "
             f"{settings.call_repeats} runs, the machine's preemptions left out). GC disabled in timed blocks; "
             "one process, "
             "one method at a time.", ""]
    for scen in SCENARIOS.values():
        sub = df[df["scenario"] == scen.name]
        if sub.empty:
            continue
        n = sub["n_dof"].dropna()
        r = sub["n_constraints"].dropna()
        lines += [f"## {scen.name}: {scen.description}", "",
                  f"n = {int(n.iloc[0]) if len(n) else '?'}, r = {int(r.iloc[0]) if len(r) else '?'}", "",
                  _md_table(sub, [("method", "method", -1), ("status", "status", -1),
                                  ("us_per_step_median", "step median µs", 1),
                                  ("us_per_step_p95", "step p95 µs", 1), ("us_per_step_min", "step min µs", 1),
                                  ("ratio_vs_pink", "step / Pink", 2), ("loop_us_median", "loop median µs", 1),
                                  ("loop_us_p95", "loop p95 µs", 1), ("loop_ratio_vs_pink", "loop / Pink", 2),
                                  ("call_us_median", "call median µs", 1), ("call_us_p99", "call p99 µs", 1),
                                  ("call_us_max", "call max µs", 1), ("call_best_us_p99", "call p99 µs (best)", 1),
                                  ("sim_us_per_step", "simulate µs/step", 1)]), ""]
        failed = sub[sub["status"] != "completed"]
        for _, row in failed.iterrows():
            lines.append(f"- `{row['method']}` {row['status']}: {row['message']}")
        if not failed.empty:
            lines.append("")
    lines += ["## Scaling", ""]
    for key, title in (("dof", "Cost against the number of joints (dof-7, dof-14, dof-28)"),
                       ("constraints", "Cost against the number of constraint rows on the 7-DOF arm "
                                       "(table3, table4, cons-28, cons-56)")):
        if key in figures:
            lines += [f"{title}:", "", f"![{key}](figures/{figures[key].name})", ""]
    lines += ["## Whole-study cost (`redres reproduce` without writing reports)", ""]
    if studies is None or studies.empty:
        lines += ["Skipped (quick mode or scenario subset).", ""]
    else:
        lines += [_md_table(studies, [("study", "study", -1), ("method", "method", -1), ("status", "status", -1),
                                      ("wall_s", "wall s", 2), ("n_steps", "steps", -1),
                                      ("us_per_step", "µs per step (run_study wall / steps)", 1)]), ""]
        per = studies.groupby("study")["wall_s"].sum()
        lines += [", ".join(f"{k}: {v:.1f} s" for k, v in per.items()) +
                  f"; all three: {studies['wall_s'].sum():.1f} s.", ""]
    lines += ["## Campaign throughput", ""]
    if throughput is None or throughput.empty:
        lines += ["Skipped (quick mode or scenario subset).", ""]
    else:
        lines += ["The same small campaign (`redres_studies.campaign.measure_throughput`: "
                  f"{int(throughput['runs'].iloc[0]) // 2} seeds of `case1` × ln, vjwln, 2 s each) on a local "
                  "Dask cluster of 1 and 2 worker processes. *Overhead* is the time between a worker's "
                  "consecutive tasks over the time spent in runs; *loop_s* the time of the runs' closed loops "
                  "(the simulation, with the fragility re-runs); *wall_per_loop* the wall time × workers over it.",
                  "",
                  throughput.to_markdown(index=False, floatfmt=".3g"), ""]
    lines += _distance_section(distance)
    lines += _paired_section(paired)
    lines += _versus_section(versus, baseline, pink)
    lines += ["## Targets", "", "The speed targets of the project's issues against this run"
              + (" (a ratio of two rows of the tables above: its paired rounds)" if paired is not None else "")
              + ":", "",
              targets(df, commands, throughput, versus, baseline, pink, distance, paired).to_markdown(index=False),
              ""]
    lines += _profile_section(prof)
    lines.append("")
    path = out / "bench.md"
    write_text(path, "\n".join(lines))
    return path
