"""The study harness: identical scenarios for every method, one tidy table.

A :class:`Scenario` builds a fresh, identical set-up for each run (robot,
task, trajectory, constraints, start). A :class:`Study` pairs one scenario
with the methods to compare (:class:`MethodSpec`: a row id, a registry name,
keyword parameters, a column label and reference values to print beside
the results, e.g. a publication's numbers). :func:`run_study`
runs each method, records a failure as a row with its message instead of
stopping, and returns the results as a pandas DataFrame plus the logs.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np
import pandas as pd

from .constraints import Constraint
from .deployability import deployability_metrics
from .errors import (
    InputError,
    PluginError,
    RedresError,
    ResolverUnavailableError,
    UnknownMethodError,
    UnsupportedConstraintError,
    UnsupportedTaskError,
)
from .interrupt import wait_result
from .kinematics import Robot
from .loop import error_location
from .metrics import run_metrics, timing_metrics
from .plants import parse_plant
from .resolver import available_resolvers, make_resolver
from .simulate import SimulationLog, simulate
from .tasks import Task
from .trajectories import Trajectory

__all__ = ["ScenarioInstance", "Scenario", "MethodSpec", "Study", "StudyResult", "run_study", "run_studies",
           "enforceable", "run_method", "versions"]


@dataclass
class ScenarioInstance:
    """Everything one run needs; built anew for every run."""

    robot: Robot
    task: Task
    trajectory: Trajectory
    constraints: list[Constraint]
    q0: np.ndarray
    dq0: np.ndarray | None = None
    dt: float = 1e-3
    duration: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A named recipe for identical runs.

    ``build`` returns a fresh :class:`ScenarioInstance` each call;
    ``settings`` (JSON-able) is recorded with the results.
    """

    name: str
    description: str
    build: Callable[[], ScenarioInstance]
    settings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class MethodSpec:
    """One column of a study.

    ``method`` is the unique row id, ``resolver`` the registry name,
    ``params`` its keyword parameters and ``label`` the column heading.
    ``reference`` maps column names to values written beside the results in
    the study's table, one column each (e.g. ``{"paper_iae": 0.0017,
    "paper_satisfied": False}``); the core gives them no meaning.
    """

    method: str
    resolver: str
    params: dict = field(default_factory=dict)
    label: str = ""
    reference: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """One scenario and the methods compared on it; ``name`` names the output files."""

    name: str
    title: str
    scenario: Scenario
    methods: tuple[MethodSpec, ...]

    def method(self, method_id: str) -> MethodSpec:
        """The spec with row id ``method_id``; lists the study's ids if unknown."""
        for spec in self.methods:
            if spec.method == method_id:
                return spec
        raise UnknownMethodError(method_id, [s.method for s in self.methods])


@dataclass
class StudyResult:
    """A study's results: the tidy table, per-step timing, the logs and the metadata."""

    study: Study
    table: pd.DataFrame  # one row per method, deterministic columns
    timing: pd.DataFrame  # one row per method, per-step compute times [µs]
    logs: dict[str, SimulationLog]
    metadata: dict[str, Any]


def versions() -> dict[str, str]:
    """Versions of redres and of the numerical stack, recorded with every result."""
    out = {"python": platform.python_version()}
    for dist in ("redres", "pin", "numpy", "qpsolvers", "proxsuite", "osqp", "pin-pink", "cvxpy", "pandas"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def enforceable(constraints: Sequence[Constraint], resolver) -> tuple[list[Constraint], list[str]]:
    """The blocks a run keeps, and the names of the optional ones ``resolver`` cannot express.

    A family marks a block optional (``block.optional = True``) when a method
    that cannot express it is still worth comparing without it (the
    datasheet's limits of ``urdf-deploy``, which the deployability verdict
    judges anyway): the run goes on without the block, and the campaign's
    row names it in ``unenforced``. Any other block a method cannot express
    refuses the run (``unsupported``).
    """
    kept, dropped = [], []
    for block in constraints:
        if getattr(block, "optional", False) and not resolver.supports(block):
            dropped.append(block.name)
        else:
            kept.append(block)
    return kept, dropped


def run_method(build: Callable[[], ScenarioInstance], spec: MethodSpec,
               plant=None) -> tuple[SimulationLog | None, str, str]:
    """Run one method on a freshly built scenario instance.

    Parameters
    ----------
    build : callable returning a :class:`ScenarioInstance` (called once, here).
    spec : the method to run.
    plant : the plant to run against: a :class:`~redres.plants.Plant`, ``NAME[:JSON]`` or None (``exact``).

    Returns
    -------
    (log, status, message): the log (None when there is none), the status
    and a message ("" when the run completed). Every exception is a status:
    "completed"; "invalid" (a set-up redres refuses before the first step,
    :class:`~redres.errors.InputError`: parameters or scenario input of the
    wrong shape or value; never the method's failure); "failed" (any other
    redres error: a back-end failure the method reports, a non-finite term,
    an infeasible start; the log stops there when the run had started);
    "diverged" (see :class:`redres.loop.DivergenceBounds`);
    "unsupported" (the method cannot express a constraint or take the task); "unavailable"
    (its plugin cannot be loaded); "error" (any other exception, e.g. a
    plugin's KeyError, ValueError or LinAlgError, or a bad return value:
    the message names the type, the message and the file:line it came from).
    """
    try:
        resolver = make_resolver(spec.resolver, **spec.params)
        inst = build()
        log = simulate(
            inst.robot,
            inst.task,
            inst.trajectory,
            resolver,
            inst.q0,
            constraints=enforceable(inst.constraints, resolver)[0],
            dq0=inst.dq0,
            dt=inst.dt,
            duration=inst.duration,
            plant=plant,
        )
        return log, log.status, log.error or ""
    except (UnsupportedConstraintError, UnsupportedTaskError) as exc:
        return None, "unsupported", f"{type(exc).__name__}: {exc}"
    except ResolverUnavailableError as exc:
        return None, "unavailable", f"{type(exc).__name__}: {exc}"
    except PluginError as exc:
        return None, "error", f"{type(exc).__name__}: {exc}"
    except InputError as exc:  # raised before the first step: the set-up, not the method, is at fault
        return None, "invalid", f"{type(exc).__name__}: {exc}"
    except RedresError as exc:
        return None, "failed", f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a bug outside the loop (a plugin's constructor, the scenario builder)
        return None, "error", f"{type(exc).__name__}: {exc} (at {error_location(exc)})"


def run_study(
    study: Study,
    methods: Sequence[str] | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    executor: Any = None,
    plant: str | None = None,
) -> StudyResult:
    """Run ``study`` for every method (or only the ids in ``methods``).

    Whatever happens to a method is a row, never an exception that loses the
    rows already run: ``status`` "unavailable" (not installed), or one of
    :func:`run_method`'s statuses, with its message in ``error``.

    Parameters
    ----------
    study : the scenario and the methods.
    methods : method ids to run (default: all of the study's).
    progress : called with one line per finished method.
    executor : optional; anything with ``submit(fn, *args) -> future`` whose
        futures have ``result()`` (a ``distributed.Client``, a
        ``concurrent.futures`` executor). The methods then run there, in
        parallel; the rows are the same and in the same order. Without one
        (the default) every run happens in this process, which resolvers
        registered at run time with :func:`redres.resolver.register` need.
    plant : ``NAME[:JSON]`` of the plant every method runs against (:mod:`redres.plants`;
        default ``exact``), checked before any run.
    """
    return next(run_studies([(study, methods)], progress=progress, executor=executor, plant=plant))


def run_studies(
    jobs: Sequence[tuple[Study, Sequence[str] | None]],
    *,
    progress: Callable[[str], None] | None = None,
    executor: Any = None,
    plant: str | None = None,
) -> Iterator[StudyResult]:
    """:func:`run_study` for several (study, method ids) at once, yielding the results in order.

    The method ids are checked (:class:`~redres.errors.UnknownMethodError`)
    and, with an ``executor``, every run of every study is submitted when
    this is called, so the workers never wait for the caller (e.g. writing
    one study's reports while the next ones run). Without one, each study
    runs in this process when the iterator reaches it.
    """
    installed = set(available_resolvers())
    parse_plant(plant)  # its parameters checked before anything runs; each run builds its own
    # every method id checked (UnknownMethodError) before anything is submitted
    chosen = [(study, list(study.methods) if methods is None else [study.method(m) for m in methods])
              for study, methods in jobs]
    for study, specs in chosen:  # a table of no methods would be a table of no columns
        if not specs:
            raise InputError(f"study {study.name!r}: no methods to run (the study has {len(study.methods)} and "
                             f"{'none was' if study.methods else 'none is'} asked for); give at least one")
    pending = [{spec.method: executor.submit(run_method, study.scenario.build, spec, plant)
                for spec in specs if executor is not None and spec.resolver in installed}
               for study, specs in chosen]
    return (_collect(study, specs, futures, installed, progress, plant)
            for (study, specs), futures in zip(chosen, pending, strict=True))


def _collect(study: Study, specs: list[MethodSpec], pending: dict[str, Any], installed: set[str],
             progress: Callable[[str], None] | None, plant: str | None = None) -> StudyResult:
    """The study's result from its submitted runs (``pending``: method id → future) or runs made here."""
    rows, timing_rows, logs = [], [], {}
    robot = None  # the scenario's robot, built once when a run needs its limit profile
    for spec in specs:
        base = {
            "study": study.name,
            "method": spec.method,
            "resolver": spec.resolver,
            "label": spec.label,
        }
        if spec.resolver not in installed:
            result: SimulationLog | str = f"resolver {spec.resolver!r} is not installed"
            status = "unavailable"
        else:
            future = pending.get(spec.method)
            log, status, message = wait_result(future) if future else run_method(study.scenario.build, spec, plant)
            result = message if log is None else log
        if isinstance(result, str):
            metrics = {"status": status, "iae": np.nan, "satisfied": False, "max_violation": np.nan,
                       "error": result, "n_steps": 0}
            timing = {"us_per_step_median": np.nan, "us_per_step_p95": np.nan}
        else:
            logs[spec.method] = result
            metrics = run_metrics(result)
            timing = timing_metrics(result)
            robot = robot or study.scenario.build().robot
            if robot.limits is not None:  # acc/jerk/torque ratios, deployable (the paper's arms have none)
                metrics.update(deployability_metrics(robot, result.t, result.q, result.dq, result.ddq,
                                                     bool(metrics["satisfied"])))
        params = json.dumps(spec.params, sort_keys=True)
        rows.append({**base, **metrics, **spec.reference, "params": params})
        timing_rows.append({**base, **timing, "n_steps": metrics.get("n_steps", 0)})
        if progress:
            shown = f"IAE {metrics['iae']:.4g} m·s, satisfied: {metrics['satisfied']}" \
                if metrics["status"] == "completed" else metrics.get("error", "")
            progress(f"{study.name}: {spec.method:<22} {metrics['status']:<11} {shown}")
    table = pd.DataFrame(rows)
    reference = list(dict.fromkeys(k for spec in specs for k in spec.reference))
    orientation = ["iae_orientation"] if "iae_orientation" in table.columns else []  # pose tasks only
    first = ["study", "method", "resolver", "label", "status", "iae", *orientation, "satisfied", "max_violation",
             *reference]
    table = table[first + [c for c in table.columns if c not in first]]
    meta = {
        "study": study.name,
        "title": study.title,
        "scenario": study.scenario.name,
        "scenario_settings": study.scenario.settings,
        "methods": {s.method: {"resolver": s.resolver, "params": s.params} for s in specs},
        "resolver_settings": {m: log.settings for m, log in logs.items()},
        "versions": versions(),
        "cpu": platform.processor() or platform.machine(),
    }
    return StudyResult(study, table, pd.DataFrame(timing_rows), logs, meta)
