"""What a Dask worker runs: a batch of (family, robot, seed, method, plant, plant_params) runs → rows.

Every run builds its scenario anew from the seed (:meth:`Family.build`), runs
one method on it against a fresh plant (:func:`redres.study.run_method`,
:func:`.plants.build_plant`) and becomes one row of
``runs.parquet``: the key, the method's resolver and parameters, the
metrics (:func:`redres.metrics.run_metrics`, :func:`~redres.metrics.campaign_metrics`,
:func:`~redres.metrics.timing_metrics`), and the scenario's parameters. Any
exception of a family or of a plugin is a row with status ``error`` and its
message, never the end of the batch. Nothing here depends on which worker
runs the batch or when: the rows of a key are the same everywhere (the
timing columns aside).
"""

from __future__ import annotations

import hashlib
import json
import time
import traceback
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from redres.deployability import deployability_metrics
from redres.errors import InputError
from redres.fragility import FRAGILE_SEEDS, check_fragile
from redres.metrics import campaign_metrics, run_metrics, timing_metrics
from redres.resolver import available_resolvers, make_resolver, register
from redres.run_record import write_record
from redres.study import MethodSpec, enforceable, run_method
from redres.tolerance import SUCCESS_TOLERANCE, TolerancePolicy

from .families import Family
from .plants import build_plant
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
    ``tolerance``: the success policy of the verdicts; ``fragile_seeds``: perturbed re-runs of a run whose verdict
    could flip (:mod:`redres.fragility`; 0: none); ``code_hash``: the code
    computing the rows (:func:`redres_studies.provenance.code_hash`), written in each.
    ``family_params``: ``{method: {family: parameters}}`` replacing a method's parameters in the
    runs of that family (the tuned variants of :mod:`.tuned`).
    """

    families: dict[str, Family]
    methods: dict[str, MethodSpec]
    classes: dict[str, type]
    duration: float | None = None
    save_dir: str | None = None
    run_format: str = "parquet"
    tolerance: TolerancePolicy = SUCCESS_TOLERANCE
    fragile_seeds: int = FRAGILE_SEEDS
    code_hash: str = ""
    family_params: dict[str, dict[str, dict]] = field(default_factory=dict)

    def spec(self, method: str, family: str) -> MethodSpec:
        """The method ``method`` as it runs in ``family`` (its parameters for that family, if any)."""
        spec = self.methods[method]
        params = self.family_params.get(method, {}).get(family)
        return spec if params is None else replace(spec, params=params)


def run_log_path(root: str | Path, key: tuple, format: str = "parquet") -> Path:
    """``root/runs/<family>/<robot>/<seed>/<method>.<format>`` (``format``: "parquet" or "csv";
    ``<method>@<plant>[-<hash of its parameters>]`` for a plant other than a bare ``exact``)."""
    family, robot, seed, method, plant, plant_params = key
    if (plant, plant_params) != ("exact", "{}"):
        method += f"@{plant}" + ("" if plant_params == "{}" else
                                 "-" + hashlib.sha1(plant_params.encode()).hexdigest()[:8])
    return Path(root) / "runs" / family / robot / str(seed) / f"{method}.{format}"


def _base(key: tuple, ctx: CampaignContext) -> dict:
    family, robot, seed, method, plant, plant_params = key
    spec = ctx.spec(method, family)
    return {"family": family, "robot": robot, "seed": int(seed), "method": method, "plant": plant,
            "plant_params": plant_params, "resolver": spec.resolver,
            "params": json.dumps(spec.params, sort_keys=True),
            "success_tolerance": ctx.tolerance.label(), "code_hash": ctx.code_hash}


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
            "error": message, "fragile": False, "fragile_reasons": "", "fragile_verdicts": "", "rerun_steps": 0,
            "us_per_step_median": np.nan, "us_per_step_p95": np.nan, "loop_s": np.nan, "rerun_loop_s": 0.0}


def error_row(key: tuple, ctx: CampaignContext, message: str) -> dict:
    """The row of a run that could not produce a result (e.g. its worker died)."""
    return {**_base(key, ctx), **_empty_metrics("error", message), "run_s": np.nan}


def _row(key: tuple, ctx: CampaignContext) -> dict:
    family, robot, seed, method, plant, plant_params = key
    spec = ctx.spec(method, family)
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
        if any(getattr(block, "optional", False) for block in inst.constraints):
            params["unenforced"] = " ".join(enforceable(inst.constraints, make_resolver(spec.resolver,
                                                                                        **spec.params))[1])
        log, status, message = run_method(lambda: inst, spec, build_plant(plant, plant_params, seed))
    except Exception as exc:  # a family's or a plugin's bug: a row with its message
        status, message = "error", _describe(exc)
    run_s = time.perf_counter() - start  # the run itself, not its perturbed re-runs
    if log is None:
        metrics = _empty_metrics(status, message)
    else:
        metrics = run_metrics(log, ctx.tolerance)
        metrics.update(campaign_metrics(log, ctx.tolerance), status=status, error=message,
                       failed_step=np.nan if log.failed_step is None else float(log.failed_step))
        metrics.update(timing_metrics(log), loop_s=log.loop_s)
        metrics.update(_fragility(key, ctx, log, status))
        if inst.robot.limits is not None:  # acc/jerk/torque ratios and the deployable verdict
            metrics.update(deployability_metrics(inst.robot, log.t, log.q, log.dq, log.ddq,
                                                 bool(metrics["satisfied"])))
        if ctx.save_dir is not None:
            path = log.write(run_log_path(ctx.save_dir, key, ctx.run_format))
            if log.run:  # the run's record, for `redres replay` (redres.run_record)
                write_record(path.with_suffix(".json"), log.run)
    return {**row, **metrics, **params, "run_s": run_s}


def _fragility(key: tuple, ctx: CampaignContext, log, status: str) -> dict:
    """The ``fragile`` columns of a run (:func:`redres.fragility.check_fragile`, each
    re-run from the family's scenario built anew)."""
    family, robot, seed, method, plant, plant_params = key

    def build():
        inst, _ = ctx.families[family].build(seed, robot)
        if ctx.duration is not None:
            inst.duration = ctx.duration
        return inst

    check = check_fragile(build, ctx.spec(method, family), log, status, ctx.tolerance, seeds=ctx.fragile_seeds,
                          plant=lambda: build_plant(plant, plant_params, seed))
    return {"fragile": check.fragile, "fragile_reasons": " ".join(check.reasons),
            "fragile_verdicts": " ".join(check.verdicts), "rerun_steps": check.rerun_steps,
            "rerun_loop_s": check.rerun_loop_s}


def rerun_log(key: tuple, ctx: CampaignContext):
    """Run ``key`` again in this process and return its log (None when the run made none).

    The same scenario and method as the campaign's run: identical numbers.
    """
    family, robot, seed, method, plant, plant_params = key
    inst, _ = ctx.families[family].build(seed, robot)
    if ctx.duration is not None:
        inst.duration = ctx.duration
    log, _, _ = run_method(lambda: inst, ctx.spec(method, family), build_plant(plant, plant_params, seed))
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
    # one BLAS thread: the same summation order on every worker, and no oversubscription
    with threadpool_limits(limits=1), warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # a diverging run says so in its row
        for key in keys:
            rows.append(_row(key, ctx))
    return {"rows": rows, "compute_s": time.perf_counter() - start, "start": wall_start,
            "end": time.time(), "worker": _worker_name()}
