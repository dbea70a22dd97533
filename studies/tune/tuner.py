"""``redres tune``'s engine: each method's tunables drawn by Optuna's TPE on the training seeds.

:func:`run_tune` is the Python API of ``redres tune``. For every (method,
family) there is one Optuna study, minimizing :data:`~.objective.OBJECTIVE`,
with its own ``TPESampler(seed=sampler_seed)`` (Optuna's defaults otherwise:
the first 10 trials are drawn at random; two methods sharing a tunable's name
and range draw the same first values, common random numbers). Every method
gets the same budget, ``trials`` trials, asked ``batch`` at a time:

1. each study asks the next ``batch`` trials (their values drawn in each
   tunable's declared range, on its scale);
2. a trial runs the method, its default parameters updated by the trial's,
   on every training seed: one campaign of runs through the campaign's
   runner and workers (:func:`redres_studies.campaign.run_campaign`, on the
   Dask client of the tune: local processes, or ``scheduler``), all the
   trials of a family's batch in one campaign (without the fragility re-runs,
   which mark a verdict but never change it);
3. the trials are told back in trial order.

Since the asks and tells follow that fixed order and a run's rows do not
depend on the workers, the trials, and so ``params.json``, do not depend on
the number of workers or on the order in which runs finish. A resumed tune
replays the stored trials: each study asks them again (the seeded sampler
draws the same values, checked against the stored ones) and is told their
stored objective, so no trial is computed twice; runs of a trial that was
interrupted are in the family's campaign directory and are not computed
again either.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from redres.errors import InputError, StoreError
from redres.family import get_family
from redres.resolver import get_resolver_class
from redres.study import MethodSpec
from redres.tolerance import parse_tolerance
from redres.tunables import Tunable, tunables_of

from ..campaign.client import check_address, dask_client, default_workers
from ..campaign.methods import default_methods, resolve_methods
from ..campaign.runner import MAX_WORKERS, run_campaign
from ..campaign.seeds import parse_seeds
from ..campaign.tuned import params_document
from ..provenance import session_record
from .objective import MAX_TRAINING_RUNS, OBJECTIVE, score
from .trials import TuneStore

__all__ = ["TuneResult", "run_tune", "DEFAULT_BATCH", "SAMPLER"]

#: Trials asked at a time per study (a fixed size: the trials do not depend on the workers).
DEFAULT_BATCH = 4
#: The sampler (Optuna's), recorded in params.json.
SAMPLER = "TPESampler"


@dataclass
class TuneResult:
    """What :func:`run_tune` returns: the directory, every trial, params.json's document, trials computed / replayed."""

    out: Path
    trials: pd.DataFrame
    params: dict
    computed: int
    replayed: int


def _suggest(trial, t: Tunable):
    if t.type == "int":
        return trial.suggest_int(t.name, int(t.low), int(t.high), log=t.scale == "log")
    return trial.suggest_float(t.name, float(t.low), float(t.high), log=t.scale == "log")


def _count(value, what: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InputError(f"{what} must be an integer ≥ {low}, got {value!r}")
    return value


def _robots(family, robots: Sequence[str] | None) -> list[str]:
    """The requested robots ``family`` takes, or its first (as a campaign picks them)."""
    mine = [r for r in (robots or []) if r in family.robots]
    return mine or [family.robots[0]]


def _methods(methods: Sequence | None) -> list[MethodSpec]:
    """The methods to tune (default: every default method that declares tunables); each must declare some."""
    if methods is None:
        return [s for s in default_methods() if get_resolver_class(s.resolver).tunables]
    specs = resolve_methods(methods)
    bare = [s.method for s in specs if not tunables_of(get_resolver_class(s.resolver))]
    if bare:
        raise InputError(f"the methods {bare} declare no tunables (a resolver's `tunables`), so they cannot be tuned")
    return specs


def run_tune(out: str | Path, *, families: Sequence[str] = ("case1",), robots: Sequence[str] | None = None,
             seeds=5, methods: Sequence | None = None, duration: float | None = None, trials: int = 20,
             batch: int = DEFAULT_BATCH, sampler_seed: int = 0, workers: int | None = None,
             scheduler: str | None = None, client=None, tolerance=None, fresh: bool = False,
             progress: bool = False, command: str | None = None) -> TuneResult:
    """Tune every method on the training ``seeds`` of every family into ``out`` (resumed if it holds a tune).

    Parameters are those of :func:`redres_studies.campaign.run_campaign` (``seeds`` are the
    training seeds) plus ``trials`` (the budget per method and family), ``batch`` (trials asked at a
    time) and ``sampler_seed`` (the TPE sampler's seed). Returns a :class:`TuneResult`.

    Raises
    ------
    InputError, UnknownNameError
        Any bad argument, found before anything is computed or written.
    """
    import optuna

    fams = [get_family(f) for f in families]
    if not fams or len({f.name for f in fams}) != len(fams):
        raise InputError(f"a tune needs families, each once, got {[f.name for f in fams]}")
    unknown = [r for r in (robots or []) if not any(r in f.robots for f in fams)]
    if unknown:
        raise InputError(f"robot {unknown[0]!r} is taken by none of the families {[f.name for f in fams]}")
    seed_list = parse_seeds(seeds)
    specs = _methods(methods)
    if not specs:
        raise InputError("no method to tune")
    trials, batch = _count(trials, "trials", 1), _count(batch, "batch", 1)
    sampler_seed = _count(sampler_seed, "sampler_seed", 0)
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float))
                                 or not (math.isfinite(duration) and duration > 0)):
        raise InputError(f"duration must be a positive number of seconds, got {duration!r}")
    if scheduler is not None:
        check_address(scheduler)
    elif workers is not None:
        _count(workers, "workers", 1)
        if workers > MAX_WORKERS:
            raise InputError(f"workers must be at most {MAX_WORKERS}, got {workers}")
    policy = parse_tolerance(tolerance)
    robot_lists = {f.name: _robots(f, robots) for f in fams}
    for name, rs in robot_lists.items():
        if len(rs) * len(seed_list) > MAX_TRAINING_RUNS:
            raise InputError(f"{len(rs) * len(seed_list)} training runs per trial in family {name!r}: at most "
                             f"{MAX_TRAINING_RUNS} keep the objective lexicographic (fewer seeds or robots)")
    tunables = {s.method: tunables_of(get_resolver_class(s.resolver)) for s in specs}
    settings = {"families": robot_lists, "training_seeds": seed_list, "duration": duration, "batch": batch,
                "methods": {s.method: {"resolver": s.resolver, "params": s.params} for s in specs},
                "sampler": {"name": SAMPLER, "seed": sampler_seed}, "tolerance": policy.label()}
    store = TuneStore(out)
    store.open(settings, {**session_record(), "command": command, "optuna": optuna.__version__,
                          "trials": trials}, fresh=fresh)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    studies = {(s.method, f.name): optuna.create_study(direction="minimize",
                                                       sampler=optuna.samplers.TPESampler(seed=sampler_seed))
               for s in specs for f in fams}
    stored = {(r["method"], r["family"], int(r["trial"])): r for r in store.trials().to_dict("records")}
    rows = dict(stored)
    computed = replayed = 0
    status = "interrupted"
    with contextlib.ExitStack() as stack:
        def cluster():
            nonlocal client
            if client is None:
                client = stack.enter_context(dask_client(workers=workers or default_workers(), scheduler=scheduler))
            return client

        try:
            for start in range(0, trials, batch):
                size = min(batch, trials - start)
                for fam in fams:
                    asked = []
                    for spec in specs:
                        for _ in range(size):
                            trial = studies[spec.method, fam.name].ask()
                            values = {t.name: _suggest(trial, t) for t in tunables[spec.method].values()}
                            asked.append((spec, trial, values))
                    todo = []
                    for spec, trial, values in asked:
                        old = stored.get((spec.method, fam.name, trial.number))
                        text = json.dumps(values, sort_keys=True)
                        if old is None:
                            todo.append((spec, trial, values))
                        elif old["params"] != text:
                            raise StoreError(
                                f"{str(store.trials_path)!r}: trial {trial.number} of {spec.method} on {fam.name} "
                                f"was drawn as {old['params']}, the sampler now draws {text} (another Optuna "
                                "version?); start over with --fresh or another --out")
                    if todo:
                        rows.update(_evaluate(Path(out), fam.name, robot_lists[fam.name], seed_list, todo,
                                              duration, cluster(), policy, progress))
                    for spec, trial, _ in asked:  # told in trial order
                        studies[spec.method, fam.name].tell(trial, float(rows[spec.method, fam.name,
                                                                              trial.number]["objective"]))
                    computed += len(todo)
                    replayed += len(asked) - len(todo)
                    store.write_trials(pd.DataFrame(list(rows.values())))
            frame = store.trials()
            frame = frame[frame["trial"] < trials]
            doc = _document(frame, specs, fams, settings, tunables, trials)
            store.write_params(params_document(doc))
            status = "completed"
        finally:
            store.end_session({"status": status, "computed": computed, "replayed": replayed})
            store.close()
    return TuneResult(Path(out), frame.reset_index(drop=True), doc, computed, replayed)


def _evaluate(out: Path, family: str, robots: list[str], seeds: list[int], todo: list, duration, client,
              policy, progress: bool) -> dict:
    """The trial rows of ``todo`` [(spec, trial, values)]: one campaign of their runs on ``family``."""
    ids = {f"{spec.method}#{trial.number}": (spec, trial, values) for spec, trial, values in todo}
    trial_specs = [MethodSpec(tid, spec.resolver, {**spec.params, **values}, tid)
                   for tid, (spec, _, values) in ids.items()]
    result = run_campaign(out / "runs" / family, families=[family], robots=robots, seeds=seeds,
                          methods=trial_specs, duration=duration, client=client, report=False,
                          fragile_seeds=0, tolerance=policy, progress=progress)
    rows = {}
    for tid, (spec, trial, values) in ids.items():
        mine = result.runs[result.runs["method"] == tid]
        rows[spec.method, family, trial.number] = {"method": spec.method, "family": family, "trial": trial.number,
                                                   "params": json.dumps(values, sort_keys=True), **score(mine)}
    return rows


def _document(frame: pd.DataFrame, specs, fams, settings: dict, tunables: dict, trials: int) -> dict:
    """params.json's fields: each (method, family)'s best trial (smallest objective, then trial number)."""
    params: dict = {}
    best: dict = {}
    for spec in specs:
        for fam in fams:
            mine = frame[(frame["method"] == spec.method) & (frame["family"] == fam.name)]
            top = mine.sort_values(["objective", "trial"], kind="stable").iloc[0]
            params.setdefault(spec.method, {})[fam.name] = json.loads(top["params"])
            best.setdefault(spec.method, {})[fam.name] = {
                "trial": int(top["trial"]), "objective": float(top["objective"]),
                "success_rate": float(top["success_rate"]),
                "iae_median": None if math.isnan(top["iae_median"]) else float(top["iae_median"])}
    return {"params": params, "best": best, "methods": [s.method for s in specs],
            "resolvers": {s.method: s.resolver for s in specs},
            "tunables": {m: [t.to_json() for t in ts.values()] for m, ts in tunables.items()},
            "training_seeds": settings["training_seeds"], "robots": settings["families"], "trials": trials,
            "batch": settings["batch"], "sampler": settings["sampler"], "objective": OBJECTIVE,
            "duration": settings["duration"], "tolerance": settings["tolerance"]}
