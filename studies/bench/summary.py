"""``bench-summary.md``: the bench's headline ratios in a few lines, for the README to quote unedited.

Every number comes from the run's tables: ``bench.csv`` (the rows of
:func:`~redres_studies.bench.timing.time_resolver`) and, when the run
measured them, the campaign throughput, the distance row's cost and the
side-by-side comparisons with an earlier commit. :func:`write_summary`
writes the tables it was given beside ``bench.csv`` (``bench-*.csv``), so
:func:`render_summary` can render the snippet again from the stored files
alone. The README quotes the snippet between ``<!-- begin reports/bench-summary.md -->``
and ``<!-- end … -->`` (``python -m redres_studies.quotes README.md`` copies every such
quoted file into its block; ``tests/test_readme.py`` checks they match).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from redres.atomic import atomic_path, write_text

from .paired import Side, ratio_between
from .scenarios import REFERENCE
from .targets import targets, versus_speedup

__all__ = ["EXTRAS", "summary_markdown", "write_summary", "render_summary"]

#: The optional tables of a run, stored as ``bench-<name>.csv``.
EXTRAS = ("throughput", "distance", "versus", "pink", "paired")


def _value(df: pd.DataFrame, method: str, scenario: str, column: str = "us_per_step_median") -> float:
    sel = df[(df["method"] == method) & (df["scenario"] == scenario) & (df["status"] == "completed")]
    return float(sel[column].iloc[0]) if len(sel) and column in sel else np.nan


def _x(value: float) -> str:
    return "not measured" if not np.isfinite(value) else f"{value:.2f}×"


def summary_markdown(df: pd.DataFrame, extras: dict[str, pd.DataFrame | None], baseline: str = "") -> str:
    """The snippet (Markdown) of the bench table ``df`` and the optional ``extras`` (see :data:`EXTRAS`)."""
    paired = extras.get("paired")
    timed_apart = paired is None or paired.empty

    def against(method, scenario, kind="loop", denominator=None, denominator_kind=None):
        """method on scenario over ``denominator`` (default the same method) on Table 4, paired when measured."""
        return ratio_between(df, paired, Side(method, scenario, kind),
                             Side(denominator or method, "table4", denominator_kind or kind))

    def step(method):  # over Pink's step
        return against(method, "table4", "step", REFERENCE)

    def loop(method, over=REFERENCE, kind="step"):  # the method's loop over Pink's step (or loop)
        return against(method, "table4", "loop", over, kind)

    lines = ["On Table 4's scenario (7 joints, 14 constraint rows), as ratios to Pink's step in the same run "
             + ("(medians over the whole run's blocks):" if timed_apart else
                "(medians over the whole run's blocks; each ratio timed side by side in rounds):"), "",
             f"- `vjwln`: step {_x(step('vjwln'))}, closed loop {_x(loop('vjwln'))} "
             f"({_x(loop('vjwln', REFERENCE, 'loop'))} Pink's loop); `vjwln-robust`'s step "
             f"{_x(against('vjwln-robust', 'table4', 'step', 'vjwln'))} `vjwln`'s.",
             f"- `ln`: step {_x(step('ln'))}, closed loop {_x(loop('ln'))}.",
             f"- `hqp` with two levels: {_x(step('hqp'))} task first, {_x(step('hqp-constraints-first'))} "
             "constraints first (its p95 "
             f"{_x(_value(df, 'hqp-constraints-first', 'table4', 'us_per_step_p95') / _value(df, 'hqp-constraints-first', 'table4'))} "  # noqa: E501
             "its median).",
             f"- `sns`: {_x(step('sns'))}; `gpm`: {_x(step('gpm'))}; `dls`: {_x(step('dls'))}.",
             "- Closed loops against the same method's Table 4 loop: Table 5's dual arm "
             f"{_x(against('vjwln', 'table5'))} (`vjwln`), {_x(against('ln', 'table5'))} (`ln`); Case III's distance "
             f"row {_x(against('vjwln', 'case3'))} (`vjwln`), {_x(against('ln', 'case3'))} (`ln`).",
             f"- `vjwln` at 28 joints: {_x(_value(df, 'vjwln', 'dof-28') / _value(df, 'vjwln', 'dof-7'))} its "
             "step at 7."]
    throughput, distance = extras.get("throughput"), extras.get("distance")
    versus, pink_versus = extras.get("versus"), extras.get("pink")
    if distance is not None and (distance["pairs"] == 20).any():
        ratio = float(distance.loc[distance["pairs"] == 20, "ratio"].iloc[0])
        lines.append(f"- One distance row over 20 candidate pairs: {_x(ratio)} the `vjwln` step.")
    if throughput is not None and (throughput["workers"] == 2).any():
        two = throughput[throughput["workers"] == 2].iloc[0]
        text = f"- The small campaign on two Dask workers: {_x(float(two['speedup']))} faster than on one"
        one = throughput[throughput["workers"] == 1]
        if len(one) and "wall_per_loop" in one:
            text += (f"; on one, its wall time is {_x(float(one['wall_per_loop'].iloc[0]))} the time of its closed "
                     "loops (the simulation, fragility re-runs included)")
        lines.append(text + ".")
    if pink_versus is not None and len(pink_versus):
        lines.append(f"- Pink's step, set up as at commit {baseline}: "
                     f"{_x(float(pink_versus['current_step_us'].median() / pink_versus['baseline_step_us'].median()))} "
                     "that commit's (median of the rounds, side by side).")
    if versus is not None and len(versus):
        lines.append(f"- `redres reproduce` of Tables 3–5 against commit {baseline}, side by side: "
                     f"{_x(versus_speedup(versus, one_command=True))} faster as one command, "
                     f"{_x(versus_speedup(versus))} each table alone (`--jobs 1`).")
    table = targets(df, None, throughput, versus, baseline, pink_versus, distance, paired)
    measured = table[table[""] != "—"]
    met = int((measured[""] == "met").sum())
    missed = measured.loc[measured[""] != "met", "target"].tolist()
    lines += ["", f"Speed targets measured in this run: {met} of {len(measured)} met"
              + (f"; not met: {'; '.join(missed)}." if missed else ".")]
    return "\n".join(lines) + "\n"


def write_summary(out: Path, df: pd.DataFrame, extras: dict[str, pd.DataFrame | None],
                  baseline: str = "") -> list[Path]:
    """Write ``out/bench-summary.md`` and each given extra as ``out/bench-<name>.csv``; returns the paths.

    A stale ``bench-<name>.csv`` of an earlier run that did not measure it is removed.
    """
    out = Path(out)
    paths = []
    for name in EXTRAS:
        path = out / f"bench-{name}.csv"
        table = extras.get(name)
        if table is None or table.empty:
            path.unlink(missing_ok=True)
            continue
        frame = table if name not in ("versus", "pink") else table.assign(baseline=baseline)
        with atomic_path(path) as tmp:
            frame.to_csv(tmp, index=False)
        paths.append(path)
    md = out / "bench-summary.md"
    write_text(md, summary_markdown(df, extras, baseline))
    return [md, *paths]


def render_summary(out: Path) -> Path:
    """Render ``out/bench-summary.md`` again from ``out/bench.csv`` and the stored ``bench-*.csv``."""
    out = Path(out)
    df = pd.read_csv(out / "bench.csv")
    extras: dict[str, pd.DataFrame | None] = {}
    baseline = ""
    for name in EXTRAS:
        path = out / f"bench-{name}.csv"
        table = pd.read_csv(path) if path.is_file() else None
        if table is not None and "baseline" in table:
            baseline = str(table["baseline"].iloc[0])
            table = table.drop(columns="baseline")
        extras[name] = table
    md = out / "bench-summary.md"
    write_text(md, summary_markdown(df, extras, baseline))
    return md
