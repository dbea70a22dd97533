"""Running a campaign on Dask: plan the runs, compute the missing ones, stream them to disk.

:func:`run_campaign` is the Python API of ``redres campaign``. Steps:

1. validate every argument (families, robots, seeds, methods, duration,
   workers or scheduler, the output directory) before Dask starts;
2. plan the runs, every (family, robot, seed, method), and drop those the
   directory already holds (whatever workers or scheduler computed them);
3. submit the rest in batches of short runs (one task per batch, so that
   the scheduling cost stays far below the compute) and write each batch's
   rows the moment it arrives (``as_completed``; see :mod:`.store`);
4. a batch whose worker died (``KilledWorker``) is resubmitted run by run; a
   run that kills its worker again is recorded as ``error``;
5. fold the parts into ``runs.parquet`` and write the report.

Every call is a *session*, appended to ``campaign.json["sessions"]`` when it
starts (status ``running``) and completed when it ends (``completed`` or
``interrupted``, with the runs it computed): an interrupted and resumed
campaign keeps every session's record, each with its code
(:func:`~redres_studies.provenance.session_record`). Every row records the
``code_hash`` that computed it; ``recompute_stale`` recomputes the rows of
other code.

The rows do not depend on the number of workers, the scheduler or the order
in which results arrive (every column except :data:`~.store.TIMING_COLUMNS`).
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from redres.errors import ClusterError, InputError, StoreError
from redres.fragility import FRAGILE_SEEDS
from redres.interrupt import DeferredInterrupt
from redres.resolver import get_resolver_class
from redres.run_files import check_format
from redres.tolerance import parse_tolerance

from ..provenance import session_record
from .client import check_address, dask_client, default_workers
from .families import Family, get_family
from .methods import resolve_methods
from .plants import DEFAULT_PLANT, PlantSpec, check_plants, resolve_plants
from .replays import write_replays
from .seeds import MAX_RUNS, check_plan_size, parse_seeds
from .setup import check_setup
from .store import CampaignStore, save_unwritten
from .tuned import copy_tuning, read_params, tuned_campaign
from .worker import CampaignContext, error_row, run_batch

__all__ = ["CampaignResult", "run_campaign", "plan_runs", "parse_seeds", "default_batch_size",
           "TARGET_STEPS_PER_TASK", "SINGLE_ATTEMPTS", "CONSOLIDATE_EVERY", "NO_WORKER_GRACE", "MAX_RUNS",
           "MAX_WORKERS", "SCHEDULER_TIMEOUT"]

#: Aim for tasks of about this many simulation steps (≈ 1 s of compute).
TARGET_STEPS_PER_TASK = 20_000
#: A single run whose worker dies this many times is recorded as ``error``. One is
#: enough: a local worker runs one task at a time (so the task that was running
#: is the one that killed it), and a remote scheduler has already retried it on
#: other workers (its ``allowed-failures``).
SINGLE_ATTEMPTS = 1
#: Fold the parts into runs.parquet at least this often [s] while running.
CONSOLIDATE_EVERY = 120.0
#: With runs still to do and no worker on the cluster for this long [s], stop with
#: ClusterError instead of waiting for ever (a killed worker's nanny restarts it
#: within seconds; a cluster whose workers all died, or were all retired, never does).
NO_WORKER_GRACE = 120.0
#: The most local worker processes a campaign starts (more would exhaust the machine; use --scheduler).
MAX_WORKERS = 1024
#: Seconds to wait for a ``--scheduler`` to answer before giving up (nothing is written meanwhile).
SCHEDULER_TIMEOUT = 5.0


@dataclass
class CampaignResult:
    """What :func:`run_campaign` returns.

    ``runs``: every row of the directory (not only this call's); ``computed``:
    runs computed by this call; ``skipped``: planned runs already there;
    ``summary``: per (family, robot, method) statistics (None without
    report); ``paths``: the files written; ``timing``: wall and compute
    seconds of the Dask phase, tasks, workers.
    """

    out: Path
    runs: pd.DataFrame
    computed: int
    skipped: int
    summary: pd.DataFrame | None = None
    paths: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)


def _family_robots(families: list[Family], robots: Sequence[str] | None) -> list[tuple[Family, str]]:
    """(family, robot) pairs: the requested robots a family takes, or its default one."""
    requested = list(robots or [])
    accepted = {r for f in families for r in f.robots}
    unknown = [r for r in requested if r not in accepted]
    if unknown:
        raise InputError(f"robot {unknown[0]!r} is taken by none of the families "
                         f"{[f.name for f in families]} (robots: {sorted(accepted)})")
    pairs = []
    for fam in families:
        mine = [r for r in requested if r in fam.robots]
        pairs += [(fam, r) for r in (mine or [fam.robots[0]])]
    return pairs


def plan_runs(pairs: list[tuple[Family, str]], seeds: list[int], methods: list[str],
              plants: Sequence[PlantSpec] = (DEFAULT_PLANT,)) -> list[tuple]:
    """Every (family, robot, seed, method, plant, plant_params) key, in a fixed order."""
    return [(fam.name, robot, seed, m, p.name, p.params) for p in plants for fam, robot in pairs
            for seed in seeds for m in methods]


def default_batch_size(n_runs: int, workers: int, duration: float | None) -> int:
    """Runs per task: about :data:`TARGET_STEPS_PER_TASK` steps (1 ms steps; 5 s per
    run unless ``duration`` is given), yet at least 4 tasks per worker."""
    steps = (duration if duration is not None else 5.0) / 1e-3
    target = max(1, math.ceil(TARGET_STEPS_PER_TASK / steps))
    balance = max(1, n_runs // (4 * max(1, workers)))
    return max(1, min(target, balance))


def _finished(ac, client, grace: float, interrupt: DeferredInterrupt):
    """The futures of ``ac`` as they finish; :class:`ClusterError` once no worker has been
    on the cluster for ``grace`` seconds while futures are still pending, KeyboardInterrupt
    at the first poll after a Ctrl-C (``interrupt``)."""
    lost_since, last_check = None, 0.0
    while not ac.is_empty():
        interrupt.check()
        done = ac.next_batch(block=False)
        if done:
            lost_since = None
            yield from done
            continue
        now = time.monotonic()
        if now - last_check >= 1.0:  # ask the scheduler about once a second
            last_check = now
            if client.nthreads():
                lost_since = None
            elif lost_since is None:
                lost_since = now
            elif now - lost_since > grace:
                raise ClusterError(
                    f"no Dask worker has been on the cluster for {grace:.0f} s with runs still to do "
                    f"(every worker died or was retired, and none came back); the runs that finished "
                    f"are kept: run the same command again to compute the rest")
        time.sleep(0.02)


def _execute(client, todo: list[tuple], ctx: CampaignContext, store: CampaignStore,
             batch_size: int, progress: bool, interrupt: DeferredInterrupt) -> dict:
    """Compute ``todo`` on ``client``; every finished batch becomes a part file at once."""
    from distributed import KilledWorker, as_completed

    from ..progress import progress_bar

    batches = [todo[i:i + batch_size] for i in range(0, len(todo), batch_size)]
    pending: dict = {}

    def submit(batch: list[tuple], attempt: int):
        # ctx goes with every task (a few kB): a scattered copy would die with its worker
        fut = client.submit(run_batch, batch, ctx, pure=False)
        pending[fut] = (batch, attempt)
        return fut

    start = time.perf_counter()
    ac = as_completed([submit(b, 0) for b in batches], loop=client.loop)
    compute, failures, violating, last_fold = 0.0, 0, 0, time.monotonic()
    spans: dict[str, list] = {}  # worker → [first start, last end, busy seconds]
    bar = progress_bar(len(todo), "campaign", enabled=progress)
    try:
        for fut in _finished(ac, client, NO_WORKER_GRACE, interrupt):
            batch, attempt = pending.pop(fut)
            try:
                result = fut.result()
            except Exception as exc:  # the batch never returned: its worker died, or it could not run
                if len(batch) > 1:
                    for key in batch:
                        ac.add(submit([key], 1))
                    continue
                if isinstance(exc, KilledWorker) and attempt < SINGLE_ATTEMPTS:
                    ac.add(submit(batch, attempt + 1))
                    continue
                what = ("the worker process died running this method" if isinstance(exc, KilledWorker)
                        else "the task could not run")
                rows = [error_row(batch[0], ctx, f"{what} ({type(exc).__name__}: {exc})")]
            else:
                rows, compute = result["rows"], compute + result["compute_s"]
                span = spans.setdefault(result["worker"], [result["start"], result["end"], 0.0])
                span[0], span[1] = min(span[0], result["start"]), max(span[1], result["end"])
                span[2] += result["compute_s"]
            finally:
                fut.release()
            try:
                store.write_part(rows)
            except OSError as exc:  # the directory stopped taking writes: keep these rows elsewhere, stop
                saved = save_unwritten(rows, exc)
                raise StoreError(
                    f"cannot write into {str(store.parts)!r} any more ({exc.strerror or exc}); the runs stored "
                    f"before are kept there, the {len(rows)} of the last batch were saved to {str(saved)!r}; "
                    "make the directory writable and run the same command to compute the rest") from exc
            failures += sum(r["status"] not in ("completed", "unsupported", "invalid") for r in rows)
            violating += sum(r["status"] == "completed" and not r["satisfied"] for r in rows)
            bar.update(len(rows))
            bar.set_postfix(failed=failures, violating=violating, refresh=False)
            if time.monotonic() - last_fold > CONSOLIDATE_EVERY:
                store.consolidate()
                last_fold = time.monotonic()
    finally:
        bar.close()
        if pending:
            client.cancel(list(pending), force=True)
    n_workers = sum(client.nthreads().values())
    wall = time.perf_counter() - start
    busy = sum(s[2] for s in spans.values())
    gaps = sum(s[1] - s[0] - s[2] for s in spans.values())
    return {"wall_s": wall, "compute_s": compute, "tasks": len(batches), "workers": n_workers,
            # between a worker's first and last task, the time not spent in runs
            "overhead": gaps / busy if busy > 0 else float("nan"),
            # the workers' whole time not spent in runs (adds start-up and the last tasks' imbalance)
            "idle_fraction": 1.0 - compute / (wall * n_workers) if wall > 0 and n_workers else float("nan")}




def run_campaign(
    out: str | Path,
    *,
    families: Iterable = ("case1",),
    robots: Sequence[str] | None = None,
    seeds=10,
    methods: Sequence | None = None,
    add: Iterable[str] = (),
    duration: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    fresh: bool = False,
    save_runs: bool = False,
    run_format: str = "parquet",
    batch_size: int | None = None,
    progress: bool = False,
    report: bool = True,
    command: str | None = None,
    replay_worst: int = 0,
    plants: Sequence[str] | None = None,
    tolerance=None,
    fragile_seeds: int = FRAGILE_SEEDS,
    recompute_stale: bool = False,
    params: str | os.PathLike | None = None,
) -> CampaignResult:
    """Run (or complete) a campaign into ``out``.

    Parameters
    ----------
    out : directory of the results (created; resumed if it holds some).
    families : family names or :class:`Family` objects (default ``case1``).
    robots : robots for the families that take several (``urdf``: panda, xarm7, kinova).
    seeds : ``N`` (seeds 0 … N−1), ``"A:B"`` (A … B−1) or an iterable of seeds.
    methods : method ids (see :mod:`.methods`) or MethodSpecs; default every
        installed method of :data:`~.methods.DEFAULT_METHOD_IDS`.
    add : extra ``[ID=]RESOLVER[:JSON]`` specs.
    duration : simulate only the first ``duration`` seconds of each scenario
        (default: the scenario's own duration).
    workers : local-cluster worker processes (default: the number of cores).
    scheduler : address of a running Dask scheduler instead (``tcp://HOST:PORT``).
    client : a ``distributed.Client`` to use as it is (left open), instead of
        ``workers`` / ``scheduler``.
    fresh : delete the directory's previous results first.
    save_runs : also write the log of each run computed by this call to
        ``out/runs/<family>/<robot>/<seed>/<method>.parquet`` (the columns of
        ``redres reproduce``'s run logs; the workers write them, so ``out``
        must be on a file system they share).
    run_format : those logs' format, "parquet" (the default) or "csv"
        (both read by :func:`redres.run_files.read_run_log`).
    batch_size : runs per Dask task (default :func:`default_batch_size`).
    progress : show a progress bar (runs done, failures, time left) on stderr.
    report : write summary.csv/.md/.tex, paired.csv, unsolved.csv, figures, CAMPAIGN.md.
    command : the command line to quote in CAMPAIGN.md.
    replay_worst : write 3D replays of each method's ``replay_worst`` worst runs
        (largest max. violation, then largest IAE; re-run in this process) to
        ``out/replays/<method>/<family>_<robot>_<seed>.html``, linked from CAMPAIGN.md.
    plants : ``NAME[:JSON]`` plant specs (:mod:`redres.plants`; default ``exact``): every run
        is made under each; the report compares them seed by seed.
    tolerance : the success tolerance (:func:`redres.tolerance.parse_tolerance`: a number for
        every constraint family, ``"FAMILY=VALUE,..."`` or a policy); default 1e-9 in every
        unit. A directory holds the verdicts of one policy.
    fragile_seeds : perturbed re-runs of each run whose verdict could flip
        (:mod:`redres.fragility`); 0 checks none.
    recompute_stale : recompute the rows of the directory that another code computed (their
        ``code_hash`` differs from this code's, or was not recorded).
    params : a ``params.json`` of ``redres tune``: every method it tunes also runs as ``M@tuned``
        with its tuned parameters of each family (:mod:`.tuned`; the methods default to the
        file's); refused when a seed is among its training seeds.

    Returns
    -------
    CampaignResult

    Raises
    ------
    InputError, UnknownNameError
        Any bad argument, found before Dask starts.
    """
    given_client = client is not None
    fams = [get_family(f) for f in families]
    if not fams:
        raise InputError("a campaign needs at least one family")
    if len({f.name for f in fams}) != len(fams):
        raise InputError(f"a family is given twice: {[f.name for f in fams]}")
    pairs = _family_robots(fams, robots)
    seed_list = parse_seeds(seeds)
    tuning = read_params(params) if params is not None else None
    if tuning is not None and methods is None:
        methods = [m for m in tuning.get("methods", sorted(tuning["params"])) if m in tuning["params"]]
    specs = resolve_methods(methods, add)
    family_params: dict[str, dict[str, dict]] = {}
    if tuning is not None:
        specs, family_params = tuned_campaign(tuning, str(params), specs, seed_list, [f.name for f in fams])
    run_format = check_format(run_format)
    plant_specs = resolve_plants(plants)
    if duration is not None:
        if isinstance(duration, bool) or not isinstance(duration, (int, float)) \
                or not (np.isfinite(duration) and duration > 0):
            raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
        duration = float(duration)
    if scheduler is not None:
        check_address(scheduler)
    elif workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                  or not 1 <= workers <= MAX_WORKERS):
        raise InputError(f"workers must be an integer from 1 to {MAX_WORKERS} (local worker processes), "
                         f"got {workers!r}")
    if isinstance(replay_worst, bool) or not isinstance(replay_worst, int) or replay_worst < 0:
        raise InputError(f"replay_worst must be an integer ≥ 0, got {replay_worst!r}")
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int)
                                   or batch_size < 1):
        raise InputError(f"batch_size must be an integer ≥ 1, got {batch_size!r}")
    if isinstance(fragile_seeds, bool) or not isinstance(fragile_seeds, int) or fragile_seeds < 0:
        raise InputError(f"fragile_seeds must be an integer ≥ 0, got {fragile_seeds!r}")
    policy = parse_tolerance(tolerance)
    provenance = session_record()

    check_plan_size(len(pairs) * len(seed_list) * len(specs),
                     f"{len(pairs)} (family, robot) pairs × {len(seed_list)} seeds × {len(specs)} methods")
    if not isinstance(out, (str, os.PathLike)) or not str(out).strip():
        raise InputError(f"the campaign directory (--out) must be a non-empty path, got {out!r}")
    check_setup(pairs[0], seed_list[0], specs, duration)
    check_plants(pairs, seed_list[0], plant_specs)

    settings = {
        "duration": duration,
        "methods": {s.method: {"resolver": s.resolver, "params": s.params,
                               **({"tuned": family_params[s.method]} if s.method in family_params else {})}
                    for s in specs},
        "families": {f.name: {"description": f.description, "robots": list(f.robots), "ranges": dict(f.ranges)}
                     for f in fams},
        "method_order": [s.method for s in specs],
        "plant_order": [p.label for p in plant_specs],
        "tolerance": policy.to_json(),
    }
    with contextlib.ExitStack() as remote:
        if client is None and scheduler is not None:  # reachable, or refused before anything is written
            client = remote.enter_context(dask_client(scheduler=scheduler, timeout=SCHEDULER_TIMEOUT))
        return _run(out, store_settings=settings, fresh=fresh, pairs=pairs, seed_list=seed_list, specs=specs,
                    fams=fams, duration=duration, workers=workers, scheduler=scheduler, client=client,
                    given_client=given_client, save_runs=save_runs, batch_size=batch_size, progress=progress,
                    report=report, command=command, replay_worst=replay_worst, run_format=run_format,
                    plant_specs=plant_specs, policy=policy, fragile_seeds=fragile_seeds,
                    recompute_stale=recompute_stale, provenance=provenance, family_params=family_params,
                    params_path=params)


def _run(out, *, store_settings: dict, fresh: bool, pairs, seed_list, specs, fams, duration, workers, scheduler,
         client, given_client: bool, save_runs: bool, batch_size, progress: bool, report: bool, command,
         replay_worst: int, run_format: str, policy, fragile_seeds: int, recompute_stale: bool,
         provenance: dict, plant_specs: Sequence[PlantSpec] = (DEFAULT_PLANT,), family_params=None,
         params_path=None) -> CampaignResult:
    """:func:`run_campaign` once every argument is checked (and a ``scheduler`` answered)."""
    store = CampaignStore(out)
    store.open(store_settings, fresh=fresh)
    try:
        if params_path is not None:  # the tune's parameters and trials, for the report
            copy_tuning(params_path, store.out / "tuning")
        plan = plan_runs(pairs, seed_list, [s.method for s in specs], plant_specs)
        stale = store.drop_stale(provenance["code_hash"], set(plan)) if recompute_stale else 0
        done = store.done_keys()
        todo = [key for key in plan if key not in done]
        where = scheduler or ("given client" if given_client else "local cluster")
        session = store.record_session({**provenance, "status": "running", "started": time.time(),
                                        "scheduler": where, "command": command, "planned": len(plan),
                                        "skipped": len(plan) - len(todo), "recomputed_stale": stale,
                                        "tolerance": policy.label(), "fragile_seeds": fragile_seeds})
        timing: dict = {"wall_s": 0.0, "compute_s": 0.0, "tasks": 0, "workers": 0}
        ctx = CampaignContext(
            families={f.name: f for f in fams},
            methods={s.method: s for s in specs},
            classes={s.resolver: get_resolver_class(s.resolver) for s in specs},
            duration=duration,
            save_dir=str(Path(out).resolve()) if save_runs else None,
            run_format=run_format,
            tolerance=policy,
            fragile_seeds=fragile_seeds,
            code_hash=provenance["code_hash"],
            family_params=family_params or {},
        )
        if todo:
            try:
                # Ctrl-C is raised at the runner's next poll, never inside a __del__ (.interrupt)
                with DeferredInterrupt() as interrupt, contextlib.ExitStack() as stack:
                    if client is None:
                        client = stack.enter_context(dask_client(workers=workers or default_workers(),
                                                                 scheduler=scheduler))
                    n_workers = sum(client.nthreads().values())
                    size = batch_size or default_batch_size(len(todo), n_workers, duration)
                    timing = _execute(client, todo, ctx, store, size, progress, interrupt)
            except (KeyboardInterrupt, ClusterError, StoreError) as exc:
                with contextlib.suppress(OSError):  # the parts stay complete files if this cannot be done
                    store.consolidate()  # what finished is kept; the next call computes the rest
                    store.update_session(session, {
                        "status": "interrupted" if isinstance(exc, KeyboardInterrupt) else type(exc).__name__,
                        "computed": len(store.done_keys() & set(todo)), "ended": time.time()})
                raise
            timing["batch_size"] = size
        try:
            runs = store.consolidate()
            store.update_session(session, {"status": "completed", "workers": timing["workers"],
                                           "computed": len(todo), "wall_s": round(timing["wall_s"], 3),
                                           "ended": time.time()})
            result = CampaignResult(Path(out), runs, len(todo), len(plan) - len(todo), timing=timing)
            replays = write_replays(store.out, runs, ctx, replay_worst) if replay_worst else []
            if report:
                from .report import write_report

                result.summary, result.paths = write_report(store.out, runs, store.settings, replays)
        except OSError as exc:  # every row computed is in parts/ or runs.parquet (complete files)
            raise StoreError(f"cannot write the results of {str(store.out)!r} ({exc}); every computed row is "
                             f"kept in {str(store.runs_path)!r} or {str(store.parts)!r}: make the directory "
                             "writable and run the same command to finish") from exc
        return result
    finally:
        store.close()
