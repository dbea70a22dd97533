"""Metrics of one run, computed from its :class:`~redres.simulate.SimulationLog` only.

A margin is a row's signed distance to violating the constraint the user
asked for (:meth:`Constraint.margin <redres.constraints.Constraint.margin>`:
``q − q_min`` and ``q_max − q`` for a position limit, not the virtual
variable; ``radius − ‖δ‖`` for a sphere), in the row's units (rad, rad/s,
m); a row is violated at a sample when its margin is below −tol *or NaN* (a
margin that cannot be evaluated is never counted as kept), tol being the row's
success tolerance under a :class:`~redres.tolerance.TolerancePolicy` (default
:data:`~redres.tolerance.SUCCESS_TOLERANCE`, 1e-9 in every unit): the only
success threshold of redres. Only the samples the simulator recorded count: a run that
failed at sample k has k + 1 of them.

Task errors: ``iae`` and ``max_error`` measure the position error [m] of the
main task (all rows of a position task; the position rows of a pose; level 1
of a stack), ``iae_orientation`` [rad·s] and ``max_error_orientation`` [rad]
its orientation error, reported only when it has orientation rows.

:func:`run_metrics` gives the columns of the study tables (``redres
reproduce``); :func:`campaign_metrics` the extra columns of a campaign's
``runs.parquet`` (kept apart so that the study CSVs keep their columns).
"""

from __future__ import annotations

import numpy as np

from .columns import with_role
from .run_log import SimulationLog
from .tolerance import DEFAULT_TOLERANCE, SUCCESS_TOLERANCE, TolerancePolicy

__all__ = [
    "SATISFIED_TOL",
    "TASK_SCALE_KEYS",
    "iae",
    "iae_orientation",
    "orientation_metrics",
    "max_violation_by_family",
    "violated_rows",
    "run_metrics",
    "campaign_metrics",
    "timing_metrics",
]

#: The default success tolerance (1e-9 in every unit; :mod:`redres.tolerance` defines the
#: policy, per constraint family). The raw ``max_violation`` is reported beside it.
SATISFIED_TOL = DEFAULT_TOLERANCE

#: Diagnostics read as "the fraction of the task kept" (1 = full task), in
#: order of preference: the diagnostics registered with role ``"task_scale"``
#: in :mod:`redres.columns` (``task_scale``, the name for new methods;
#: ``scale``, SNS's task scale s; ``velocity_scale``, GWLN's κ with its velocity box).
TASK_SCALE_KEYS = with_role("task_scale")


def _integral(e: np.ndarray, t: np.ndarray) -> float:
    if e.size < 2:
        return 0.0
    return float(np.trapezoid(e, t))


def iae(log: SimulationLog) -> float:
    """Integral of the position error ‖x_d − x‖ over the run [m·s] (trapezoidal rule on the samples).

    The paper calls it IAE and quotes it in metres; redres labels it m·s everywhere. For a pose task it covers
    the position rows only (:attr:`SimulationLog.error_norm`); for a task
    stack, those of its first level. NaN when the main task has no position row.
    """
    return _integral(log.error_norm, log.t)


def iae_orientation(log: SimulationLog) -> float:
    """Integral of the orientation error ‖log(R_d Rᵀ)‖ over the run [rad·s]; NaN without orientation rows."""
    return _integral(log.orientation_error_norm, log.t)


def orientation_metrics(log: SimulationLog) -> dict:
    """The orientation columns of a run: ``iae_orientation`` [rad·s], ``max_error_orientation`` [rad].

    Only for a run whose main task has orientation rows; an empty dict
    otherwise (the columns of position-only studies are unchanged).
    """
    if not log.has_orientation:
        return {}
    e = log.orientation_error_norm
    return {"iae_orientation": iae_orientation(log),
            "max_error_orientation": float(np.nanmax(e)) if log.t.size else np.nan}


def _recorded_margins(log: SimulationLog) -> np.ndarray:
    """Margins (k, r) of the samples the simulator recorded (q is written at each)."""
    if log.margins.size == 0:
        return log.margins
    if log.q.size == 0:
        return log.margins
    recorded = ~np.isnan(log.q).all(axis=1)
    return log.margins[recorded]


def _worst_margins(log: SimulationLog) -> np.ndarray:
    """Smallest margin per row (r,); −inf for a row with a NaN margin at any sample."""
    margins = _recorded_margins(log)
    if margins.shape[0] == 0:
        return np.zeros(margins.shape[1])
    worst = margins.min(axis=0)  # NaN propagates: a NaN sample makes the row NaN
    return np.where(np.isnan(worst), -np.inf, worst)


def max_violation_by_family(log: SimulationLog) -> dict[str, float]:
    """Largest violation (≥ 0, in the constraint's units) per constraint family.

    A NaN margin counts as a violation of unknown size: ``inf``.
    """
    out: dict[str, float] = {}
    if log.margins.size == 0:
        return out
    for family, value in zip(log.constraint_families, _worst_margins(log), strict=True):
        out[family] = max(out.get(family, 0.0), float(max(0.0, -value)))
    return out


def violated_rows(log: SimulationLog, tolerance: TolerancePolicy = SUCCESS_TOLERANCE) -> list[str]:
    """Names of the constraint rows with a sample beyond a limit by more than the row's tolerance (or NaN)."""
    if log.margins.size == 0:
        return []
    worst = _worst_margins(log)
    tol = tolerance.rows(log.constraint_families)
    return [name for name, value, t in zip(log.constraint_names, worst, tol, strict=True) if value < -t]


def _diagnostic_min(log: SimulationLog, key: str) -> float:
    values = log.diagnostics.get(key)
    if values is None or not np.isfinite(values).any():
        return np.nan
    return float(np.nanmin(values))


def run_metrics(log: SimulationLog, tolerance: TolerancePolicy = SUCCESS_TOLERANCE) -> dict:
    """The deterministic metrics of a run (no timings): IAE, violations, σ_min, steps.

    ``satisfied`` is True only for a completed run with no row violated beyond
    ``tolerance``.
    """
    by_family = max_violation_by_family(log)
    violated = violated_rows(log, tolerance)
    return {
        "status": log.status,
        "iae": iae(log),
        "satisfied": log.status == "completed" and not violated,
        "max_violation": max(by_family.values(), default=0.0),
        **{f"max_violation_{family}": value for family, value in by_family.items()},
        "violated": " ".join(violated),
        "sigma_min": _diagnostic_min(log, "sigma_min"),
        "max_error": float(np.nanmax(log.error_norm)) if log.t.size and log.error_norm.size
        and not np.isnan(log.error_norm).all() else np.nan,
        **orientation_metrics(log),
        "n_steps": log.n_steps,
        "failed_step": log.failed_step,
        "error": log.error or "",
    }


def campaign_metrics(log: SimulationLog, tolerance: TolerancePolicy = SUCCESS_TOLERANCE) -> dict:
    """The campaign's extra per-run metrics (deterministic, no timings).

    Returns
    -------
    dict with
        ``time_violated`` [s]: time during which at least one margin was below
        minus its row's tolerance, or NaN (samples × dt);
        ``n_violated_rows``: number of constraint rows violated at least once
        (also as ``violated_rows``, its earlier name: not :func:`violated_rows`'s list);
        ``sigma_min``: the smallest ``sigma_min`` diagnostic (NaN if none; also
        as ``min_sigma``, its earlier campaign name);
        ``min_task_scale``: the smallest task scale the method logged (the
        first of :data:`TASK_SCALE_KEYS` it logs; NaN if it scales no task);
        ``success_tolerance``: ``tolerance``'s label (the policy the verdict used).
    """
    margins = _recorded_margins(log)
    if margins.size:
        bad = (np.isnan(margins) | (margins < -tolerance.rows(log.constraint_families))).any(axis=1)
        dt = float(log.settings.get("dt", log.t[1] - log.t[0] if log.t.size > 1 else 0.0))
        time_violated = float(bad.sum()) * dt
    else:
        time_violated = 0.0
    n_violated, sigma = len(violated_rows(log, tolerance)), _diagnostic_min(log, "sigma_min")
    scale_key = next((key for key in with_role("task_scale") if key in log.diagnostics), None)
    return {
        "time_violated": time_violated,
        "n_violated_rows": n_violated,
        "violated_rows": n_violated,
        "sigma_min": sigma,
        "min_sigma": sigma,
        "min_task_scale": np.nan if scale_key is None else _diagnostic_min(log, scale_key),
        "success_tolerance": tolerance.label(),
    }


def timing_metrics(log: SimulationLog) -> dict:
    """Per-step compute time of the resolver [µs]: median and 95th percentile."""
    times = log.step_time[np.isfinite(log.step_time)] * 1e6
    if times.size == 0:
        return {"us_per_step_median": np.nan, "us_per_step_p95": np.nan}
    return {
        "us_per_step_median": float(np.median(times)),
        "us_per_step_p95": float(np.percentile(times, 95)),
    }
