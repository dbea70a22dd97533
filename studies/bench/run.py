"""``run_bench``: every resolver on every scenario, then the report."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from redres.atomic import atomic_path
from redres.constraints import ConstraintSet
from redres.errors import InputError, RedresError, ResolverUnavailableError, UnknownResolverError
from redres.resolver import available_resolvers, get_resolver_class

from .costs import command_cost, distance_cost, study_cost
from .figures import plots
from .paired import paired_ratios
from .profile import profile_vjwln
from .report import write_report
from .scenarios import REFERENCE, SCENARIOS, VARIANTS
from .summary import write_summary
from .timing import BenchSettings, time_resolver
from .versus import baseline_commit, pink_versus, reproduce_versus

__all__ = ["COLUMNS", "run_bench"]

def _method_names(methods: Sequence[str] | None) -> tuple[list[str], dict[str, str]]:
    """Names to bench and, for those that cannot be loaded, why."""
    names = list(methods) if methods is not None else available_resolvers()
    if REFERENCE not in names and methods is None:
        names.append(REFERENCE)
    broken = {}
    for name in names:
        try:
            get_resolver_class(name)
        except (UnknownResolverError, ResolverUnavailableError) as exc:
            broken[name] = f"{type(exc).__name__}: {exc}"
    return names, broken


COLUMNS = ["method", "scenario", "n_dof", "n_constraints", "us_per_step_median", "us_per_step_p95",
           "us_per_step_min", "status", "loop_us_median", "loop_us_p95", "loop_us_min", "sim_us_per_step",
           "blocks", "block_steps", "call_us_median", "call_us_p99", "call_us_max", "call_best_us_median",
           "call_best_us_p99", "call_best_us_max", "message"]


def run_bench(out: Path, quick: bool = False, *, scenarios: Sequence[str] | None = None,
              methods: Sequence[str] | None = None, profile: bool | None = None,
              versus: str | Path | None = None, progress: Callable[[str], None] | None = None) -> dict:
    """Benchmark every resolver on ``scenarios`` (default all of :data:`SCENARIOS`).

    Writes ``out/bench.csv``, ``out/bench.md``, ``out/bench-summary.md`` (the README's quote, with
    the optional tables it reads as ``out/bench-*.csv``, :mod:`~redres_studies.bench.summary`),
    ``out/figures/bench_dof.png``
    and ``out/figures/bench_constraints.png``; returns their paths and the
    rows as a DataFrame (key ``table``). ``quick`` uses fewer repetitions and
    skips the whole-study timing; the study timing runs only with the full
    scenario list, the vjwln profile too unless ``profile`` says otherwise.
    ``versus``: the Python interpreter of an installation of an earlier commit,
    to time ``redres reproduce`` of Tables 3–5 side by side with it
    (:mod:`~redres_studies.bench.versus`).
    """
    if progress is None:
        import sys

        def progress(msg: str) -> None:
            print(msg, file=sys.stderr, flush=True)

    t_start = time.perf_counter()
    # the real commands first, in a process that has not yet held thousands of
    # recorded inputs (the garbage collector's passes grow with them)
    settings = BenchSettings.for_mode(quick)
    full = scenarios is None
    names = list(SCENARIOS) if scenarios is None else list(scenarios)
    unknown = [s for s in names if s not in SCENARIOS]
    if unknown:
        raise InputError(f"unknown bench scenario(s) {unknown} (available: {list(SCENARIOS)})")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"the output path {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    commands = command_cost(progress) if settings.study_cost and full else None
    side_by_side, pink, baseline = None, None, ""
    if versus is not None:  # first: a baseline that cannot run is known before the long part
        baseline = baseline_commit(versus)
        progress(f"Pink and redres reproduce of Tables 3-5 side by side with {baseline} ({versus})...")
        try:
            pink = pink_versus(versus, progress=progress)
            side_by_side = reproduce_versus(versus, progress=progress)
        except RedresError as exc:  # the report says so; the rest of the bench still runs
            progress(f"side by side with {baseline} failed: {exc}")
            baseline = f"{baseline} (failed: {exc})"
    method_names, broken = _method_names(methods)
    rows = []
    for scen_name in names:
        scen = SCENARIOS[scen_name]
        variants: dict[str, tuple[str, dict | None]] = {m: (m, None) for m in method_names}
        if methods is None:
            variants.update({v: spec for v, spec in VARIANTS.items() if spec[0] not in broken})
        for method, (name, params) in variants.items():
            if name in broken:
                row = {"method": method, "scenario": scen_name, "status": "unavailable", "message": broken[name]}
            else:
                row = {**time_resolver(name, scen, settings, params), "method": method}
            rows.append(row)
            progress(f"bench {scen_name:<8} {method:<8} {row['status']:<11} "
                     f"step {row.get('us_per_step_median', np.nan):8.1f} µs  "
                     f"loop {row.get('loop_us_median', np.nan):8.1f} µs")
    df = pd.DataFrame(rows).reindex(columns=COLUMNS)
    for scen_name in names:  # sizes for rows that never built the scenario
        mask = df["scenario"] == scen_name
        if df.loc[mask, "n_dof"].isna().any():
            try:
                inst = SCENARIOS[scen_name].build()
                df.loc[mask, "n_dof"] = inst.robot.n
                df.loc[mask, "n_constraints"] = ConstraintSet(inst.constraints).bind(inst.robot).size
            except RedresError:
                pass
    csv_path = out / "bench.csv"
    with atomic_path(csv_path) as tmp:
        df.to_csv(tmp, index=False)
    figures = plots(df, out / "figures")
    studies = study_cost(progress) if settings.study_cost and full else None
    throughput = None
    if settings.study_cost and full:
        from ..campaign.throughput import measure_throughput

        progress("campaign throughput on 1 and 2 local Dask workers...")
        throughput = measure_throughput()
    distance = None
    if settings.study_cost and full:
        progress("one distance row (Case III) beside the vjwln step...")
        distance = distance_cost()
    paired = None
    if full:
        progress("ratios between rows, timed side by side...")
        paired = paired_ratios(settings, rounds=settings.paired_rounds)
    prof = None
    if full if profile is None else profile:
        try:
            prof = profile_vjwln(settings.profile_steps)
        except RedresError as exc:  # vjwln itself failing is reported, not fatal
            progress(f"vjwln profile failed: {exc}")
    md_path = write_report(df, out, figures, settings, studies, prof, time.perf_counter() - t_start, commands,
                           throughput, side_by_side, baseline, pink, distance, paired)
    summary = write_summary(out, df, {"throughput": throughput, "distance": distance, "versus": side_by_side,
                                      "pink": pink, "paired": paired}, baseline)
    progress(f"wrote {csv_path}, {md_path}, {summary[0]}, {', '.join(str(p) for p in figures.values())}")
    from ..freshness import write_stamp

    figure_paths = list(figures.values()) if isinstance(figures, dict) else list(figures)
    stamp = write_stamp(out, "bench", [csv_path, md_path, *summary, *figure_paths])
    return {"csv": csv_path, "md": md_path, "summary": summary[0], "figures": figures, "table": df, "stamp": stamp}
