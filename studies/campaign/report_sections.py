"""The sections of CAMPAIGN.md that say how far its verdicts can be trusted and under which plant.

The success tolerance and the rates at other tolerances, the fragile runs,
the code versions the rows come from, one line per session, and the
comparison of the methods between plants.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from redres.fragility import MARGIN_MULTIPLE, PERTURBATION, SIGMA_FRAGILE
from redres.tolerance import TOLERANCE_SWEEP, TolerancePolicy

from ..freshness import rows_current
from .cells import md
from .plants import plant_label
from .stats import code_versions, fragile_runs, success_by_tolerance

__all__ = ["row_codes", "code_lines", "tolerance_lines", "fragile_lines", "session_line", "throughput_line",
           "plant_labels", "plant_lines"]


def row_codes(runs: pd.DataFrame, sessions: list[dict]) -> list[str]:
    """The short commits of the code that computed the stored rows, for a headline's first line.

    From the rows' ``code_hash`` (each named as its session named it, in the
    sessions' order), not from every session that ever computed runs: a row
    computed again (``--recompute-stale``) no longer counts its first code.
    Rows that do not record their code name the sessions' codes (or none).
    """
    ran = [(str(s.get("code_hash") or ""), str(s["code"])) for s in sessions if s.get("computed") and s.get("code")]
    counts = code_versions(runs)
    recorded = [str(c) for c in counts.index if c != "not recorded"]
    if not recorded:
        return list(dict.fromkeys(code for _, code in ran))
    short = {full: code for full, code in ran if full}
    ordered = [full for full, _ in ran if full in recorded] + sorted(recorded)
    codes = [short.get(full, full[:7]) for full in dict.fromkeys(ordered)]
    return codes + (["unrecorded code"] if "not recorded" in counts.index else [])


def code_lines(runs: pd.DataFrame, sessions: list[dict], current: str | None) -> list[str]:
    """Which code versions the rows come from, and whether they are ``current``'s."""
    counts = code_versions(runs)
    lines = ["## Code versions", ""]
    recorded = [c for c in counts.index if c != "not recorded"]
    if len(counts) == 1 and recorded:
        lines.append(f"All {len(runs)} rows come from one code version, `{recorded[0]}`.")
    elif len(counts) == 1:
        codes = list(dict.fromkeys(s.get("code_hash") or s.get("code") for s in sessions
                                   if s.get("computed", 1) and (s.get("code_hash") or s.get("code"))))
        lines.append(f"The rows do not record their code (computed before rows carried `code_hash`); the "
                     f"sessions that computed them ran {', '.join(f'`{c}`' for c in codes) or 'unrecorded code'}"
                     + (" (more than one code version)." if len(codes) > 1 else "."))
    else:
        lines += [f"The rows come from {len(counts)} code versions (rows per `code_hash`):", "",
                  *(f"- `{c}`: {n}" for c, n in counts.items())]
    if current is not None:
        other = counts.drop(current, errors="ignore")
        same = [c for c in other.index if c != "not recorded" and rows_current(c)]
        stale, alike = int(other.drop(same).sum()), int(other[same].sum())
        said = ["every row comes from it" if other.empty else
                f"{alike} of {len(runs)} rows come from {', '.join(f'`{c}`' for c in same)}, whose sources that "
                "compute rows are this code's (only sources that render reports changed since)" if alike else ""]
        if stale:
            said.append(f"{stale} of {len(runs)} rows come from other (or unrecorded) code; `redres campaign ... "
                        "--recompute-stale` recomputes them")
        lines += ["", f"This report was rendered by code `{current}`: " + "; ".join(s for s in said if s) + "."]
    return lines + [""]


def tolerance_lines(runs: pd.DataFrame, order: list[str], tolerance: TolerancePolicy) -> list[str]:
    table = success_by_tolerance(runs, TOLERANCE_SWEEP, order)
    lines = ["## Success rate against the tolerance", "",
             "The success rate over the accepted runs of every family if the success tolerance were each "
             "of these values in every unit (from the stored max. violations; per family and robot in "
             f"`tolerance.csv`). The verdicts of this report use {tolerance.describe()}.", ""]
    if table.empty:
        return lines + ["(none)", ""]
    cells = table.copy()
    for column in [f"{t:g}" for t in TOLERANCE_SWEEP]:
        cells[column] = cells[column].map(lambda v: f"{v:.2f}")
    cells["n"] = cells["n"].astype(str)
    return lines + [cells.to_markdown(index=False, disable_numparse=True), ""]


def fragile_lines(runs: pd.DataFrame) -> list[str]:
    lines = ["## Fragile verdicts", ""]
    if "fragile" not in runs:
        return lines + ["These rows were computed before fragile verdicts were checked: not checked.", ""]
    checked = runs["fragile_reasons"].fillna("").astype(str) != "" if "fragile_reasons" in runs else runs["fragile"]
    frame = fragile_runs(runs)
    lines += [f"{int(checked.sum())} runs could flip (σ_min below {SIGMA_FRAGILE:g}, a margin within "
              f"{MARGIN_MULTIPLE:g} tolerances of the threshold, or a divergence) and were re-run from starts "
              f"perturbed by up to {PERTURBATION:g} rad per joint; {len(frame)} of them changed verdict "
              "(fragile, counted apart in the summary's `fragile` column; also in `fragile.csv`):", ""]
    shown = frame.head(50)
    return lines + [md(shown), "" if len(frame) <= 50 else f"\n… and {len(frame) - 50} more.", ""]


def session_line(s: dict) -> str:
    status = f"{s['status']}: " if s.get("status") else ""
    code = s.get("code_hash") or s.get("code")
    cpu = f", on {s['cpu']}" if s.get("cpu") else ""
    return (f"- {status}{s.get('scheduler', '?')} ({s.get('workers', '?')} workers): {s.get('computed', 0)} runs "
            f"computed, {s.get('skipped', '?')} already there, {s.get('wall_s', '?')} s"
            + (f", code `{code}`" if code else "") + cpu)


def throughput_line(runs: pd.DataFrame, sessions: list[dict]) -> str:
    """Simulated steps per second per worker: in the closed loops, in the runs, and over the sessions' wall time.

    The closed loops: Σ (``n_steps`` + ``rerun_steps``) / Σ (``loop_s`` +
    ``rerun_loop_s``), every step simulated (the fragility re-runs' too) over
    the time of the loops that simulated them (with their logs). In the runs:
    Σ ``n_steps`` / Σ ``run_s`` (a run's set-up, loop and log, not its
    re-runs), with the share the resolvers' steps take (Σ ``n_steps`` ×
    ``us_per_step_median``). Over the sessions: the same steps over Σ
    (``wall_s`` × ``workers``) of the sessions that computed runs, when every
    one of them recorded both; its ratio to the loops' time is what the
    campaign spends outside simulation (set-up, verdicts, run files,
    scheduling, store writes, start-up, idle workers).
    """
    if "run_s" not in runs or "n_steps" not in runs:
        return "Throughput: not recorded (rows from before runs carried `run_s`)."
    timed = runs[np.isfinite(runs["run_s"].astype(float)) & (runs["run_s"] > 0)]
    steps = float(timed["n_steps"].sum())
    if not (len(timed) and steps):
        return "Throughput: no timed run."
    parts = []
    simulated, loops = float(runs["n_steps"].sum()), None
    if {"loop_s", "rerun_steps", "rerun_loop_s"} <= set(runs.columns):
        loop_s = runs["loop_s"].astype(float)
        if np.isfinite(loop_s[runs["n_steps"] > 0]).all():
            simulated += float(runs["rerun_steps"].fillna(0).sum())
            loops = float(loop_s.fillna(0.0).sum() + runs["rerun_loop_s"].astype(float).fillna(0.0).sum())
            parts.append(f"{simulated / loops:.0f} simulated steps per second per worker in the closed loops "
                         f"({simulated:.0f} steps, the fragility re-runs' included, in {loops:.0f} s)")
    run_s = float(timed["run_s"].sum())
    text = f"{steps / run_s:.0f} in the runs"
    if "us_per_step_median" in timed:  # the resolvers' own steps, of the run's time
        stepping = (timed["n_steps"] * timed["us_per_step_median"].astype(float)).sum() * 1e-6
        if np.isfinite(stepping):
            text += f" ({stepping / run_s:.0%} of their time in the resolvers' steps)"
    parts.append(text)
    computing = [s for s in sessions if s.get("computed", 1)]
    worker_s = [float(s["wall_s"]) * float(s["workers"]) for s in computing
                if isinstance(s.get("wall_s"), (int, float)) and isinstance(s.get("workers"), (int, float))]
    if computing and len(worker_s) == len(computing) and sum(worker_s) > 0:
        text = f"{simulated / sum(worker_s):.0f} over the computing sessions' wall time × workers"
        if loops:
            text += (f": the campaign took {sum(worker_s) / loops:.2f}× its closed loops' time (the rest: set-up, "
                     "verdicts, run files, scheduling, store writes, start-up, idle workers)")
        parts.append(text)
    return "Throughput: " + "; ".join(parts) + "."


def plant_labels(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with a ``plant_label`` column (rows from before plants were plugs: ``exact``)."""
    if "plant" not in runs.columns:
        runs = runs.assign(plant="exact", plant_params="{}")
    labels = [plant_label(p, pp) for p, pp in zip(runs["plant"], runs["plant_params"], strict=True)]
    return runs.assign(plant_label=labels)


def plant_lines(plants: list[str], comparison: pd.DataFrame, ranking: pd.DataFrame) -> list[str]:
    if len(plants) < 2:
        return [f"Plant: `{plants[0] if plants else 'exact'}` (`redres.plants`).", ""]
    lines = ["## Plants", "",
             f"Every run is made under {len(plants)} plants ({', '.join(f'`{p}`' for p in plants)}); above, "
             "each method under each plant is a row `METHOD @ PLANT`. Verdicts are on the plant's true state.", "",
             f"### Each method under `{plants[0]}` against the other plants (same seeds)", "",
             "Kept = completed with every constraint kept. Counts, McNemar p-values and the IAE under both "
             "plants on the seeds kept under both are in `plants.csv`.", ""]
    for (family, robot), sub in comparison.groupby(["family", "robot"], sort=True) if len(comparison) else []:
        table = pd.DataFrame({
            "method": sub["method"], "plant B": sub["plant_b"], "seeds": sub["n_pairs"],
            f"kept under {plants[0]}, lost under B": sub["kept_a_lost_b"],
            f"lost under {plants[0]}, kept under B": sub["kept_b_lost_a"],
            "kept under both": sub["both"], "lost under both": sub["neither"],
            "McNemar p": [f"{p:.2g}" for p in sub["mcnemar_p"]]})
        lines += [f"#### {family} / {robot}", "", md(table), ""]
    lines += ["### Ranking under each plant", "",
              "Methods by their rate of kept runs over the runs they accepted (families pooled; ties: smaller "
              "median IAE first); a cell reads `method kept/accepted`.", "", md(ranking), ""]
    return lines
