"""What a Dask worker runs: a batch of (family, robot, seed, method) runs → rows.

Every run builds its scenario anew from the seed (:meth:`Family.build`), runs
one method on it (:func:`redres.study.run_method`) and becomes one row of
``runs.parquet``: the key, the method's resolver and parameters, the
metrics (:func:`redres.metrics.run_metrics`, :func:`~redres.metrics.campaign_metrics`,
:func:`~redres.metrics.timing_metrics`), and the scenario's parameters. Any
exception of a family or of a plugin is a row with status ``error`` and its
message, never the end of the batch. Nothing here depends on which worker
runs the batch or when: the rows of a key are the same everywhere (the
timing columns aside).
"""

from __future__ import annotations

import json
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from redres.deployability import deployability_metrics
from redres.errors import InputError
from redres.metrics import campaign_metrics, run_metrics, timing_metrics
from redres.resolver import available_resolvers, register
from redres.run_record import write_record
from redres.study import MethodSpec, run_method

from .families import Family
from .store import RESULT_COLUMNS, TIMING_COLUMNS

__all__ = ["CampaignContext", "run_batch", "error_row", "run_log_path", "rerun_log"]

_RESERVED = set(RESULT_COLUMNS) | set(TIMING_COLUMNS)


@dataclass(frozen=True)
class CampaignContext:
    """What every batch needs, shipped to the workers with each task.

    ``classes`` maps resolver names to classes, so that resolvers registered
    at run time in the client (not through entry points) exist on the workers.
    ``save_dir``: write each run's log under ``save_dir/runs/...`` (a path the
    workers can write), or None; ``run_format``: its format, "parquet" or "csv".
    """

    families: dict[str, Family]
    methods: dict[str, MethodSpec]
    classes: dict[str, type]
    duration: float | None = None
    save_dir: str | None = None
    run_format: str = "parquet"


def run_log_path(root: str | Path, key: tuple, format: str = "parquet") -> Path:
    """``root/runs/<family>/<robot>/<seed>/<method>.<format>`` (``format``: "parquet" or "csv")."""
    family, robot, seed, method = key
    return Path(root) / "runs" / family / robot / str(seed) / f"{method}.{format}"


def _base(key: tuple, ctx: CampaignContext) -> dict:
    family, robot, seed, method = key
    spec = ctx.methods[method]
    return {"family": family, "robot": robot, "seed": int(seed), "method": method,
            "resolver": spec.resolver, "params": json.dumps(spec.params, sort_keys=True)}


def _describe(exc: BaseException) -> str:
    """``Type: message (file:line)`` of the innermost frame of ``exc``."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" ({frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def _empty_metrics(status: str, message: str) -> dict:
    return {"status": status, "iae": np.nan, "max_error": np.nan, "satisfied": False,
            "max_violation": np.nan, "time_violated": np.nan, "n_violated_rows": 0, "violated_rows": 0,
            "violated": "", "sigma_min": np.nan, "min_sigma": np.nan, "min_task_scale": np.nan, "n_steps": 0,
            "failed_step": np.nan,
            "error": message, "us_per_step_median": np.nan, "us_per_step_p95": np.nan}


def error_row(key: tuple, ctx: CampaignContext, message: str) -> dict:
    """The row of a run that could not produce a result (e.g. its worker died)."""
    return {**_base(key, ctx), **_empty_metrics("error", message), "run_s": np.nan}


def _row(key: tuple, ctx: CampaignContext) -> dict:
    family, robot, seed, method = key
    spec = ctx.methods[method]
    row, log = _base(key, ctx), None
    params: dict = {}
    start = time.perf_counter()
    try:
        inst, params = ctx.families[family].build(seed, robot)
        clash = {p for p in params if p in _RESERVED or p.startswith("max_violation")}
        if clash:
            raise InputError(f"family {family!r} returns parameters named like run columns: {sorted(clash)}")
        if ctx.duration is not None:
            inst.duration = ctx.duration
        params["sim_duration"] = float(inst.duration if inst.duration is not None else params["duration"])
        log, status, message = run_method(lambda: inst, spec)
    except Exception as exc:  # a family's or a plugin's bug: a row with its message
        status, message = "error", _describe(exc)
    if log is None:
        metrics = _empty_metrics(status, message)
    else:
        metrics = run_metrics(log)
        metrics.update(campaign_metrics(log), status=status, error=message,
                       failed_step=np.nan if log.failed_step is None else float(log.failed_step))
        metrics.update(timing_metrics(log))
        if inst.robot.limits is not None:  # acc/jerk/torque ratios and the deployable verdict
            metrics.update(deployability_metrics(inst.robot, log.t, log.q, log.dq, log.ddq,
                                                 bool(metrics["satisfied"])))
        if ctx.save_dir is not None:
            path = log.write(run_log_path(ctx.save_dir, key, ctx.run_format))
            if log.run:  # the run's record, for `redres replay` (redres.run_record)
                write_record(path.with_suffix(".json"), log.run)
    return {**row, **metrics, **params, "run_s": time.perf_counter() - start}


def rerun_log(key: tuple, ctx: CampaignContext):
    """Run ``key`` again in this process and return its log (None when the run made none).

    The same scenario and method as the campaign's run: identical numbers.
    """
    family, robot, seed, method = key
    inst, _ = ctx.families[family].build(seed, robot)
    if ctx.duration is not None:
        inst.duration = ctx.duration
    log, _, _ = run_method(lambda: inst, ctx.methods[method])
    return log


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # not on a Dask worker
        return "local"


def run_batch(keys: list[tuple], ctx: CampaignContext) -> dict:
    """Run every key of a batch.

    Returns ``{"rows": [...], "compute_s", "start", "end", "worker"}``:
    ``compute_s`` is the time spent in the runs, ``start``/``end`` the
    worker's clock (``time.time()``) around them, to measure the scheduling
    overhead (the gaps between a worker's tasks) against.
    """
    installed = set(available_resolvers())
    for name, cls in ctx.classes.items():
        if name not in installed:
            register(cls, name)
    start, wall_start = time.perf_counter(), time.time()
    rows = []
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # a diverging run says so in its row
        for key in keys:
            rows.append(_row(key, ctx))
    return {"rows": rows, "compute_s": time.perf_counter() - start, "start": wall_start,
            "end": time.time(), "worker": _worker_name()}
