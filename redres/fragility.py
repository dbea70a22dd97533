"""Fragile verdicts: runs whose verdict round-off could flip, re-run from perturbed starts.

A run's *verdict* is ``success`` (completed, every row kept under the success
tolerance), ``violation`` (completed, a row beyond it) or its status when it
did not complete (``failed``, ``diverged``, ...). Round-off decides some of
them: the same run on another machine (another BLAS, another summation
order) gives another verdict. :func:`fragility_reasons` names what makes a
run suspect:

- ``sigma_min``: the smallest ``sigma_min`` diagnostic below
  :data:`SIGMA_FRAGILE` (the task is near a singularity, where the command's
  direction is decided by the last digits);
- ``margin``: a row's worst margin within :data:`MARGIN_MULTIPLE` tolerances
  of the threshold −tol (a verdict decided by how close a bound was touched);
- ``diverged``: the run diverged.

:func:`check_fragile` re-runs a suspect run :data:`FRAGILE_SEEDS` times, each
time from a start moved by at most :data:`PERTURBATION` rad per joint
(uniform, seeded: the same perturbations everywhere), and calls the run
*fragile* when a perturbed verdict differs from its own. A run that is not
suspect is never re-run.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .metrics import _worst_margins, violated_rows
from .simulate import SimulationLog
from .study import MethodSpec, ScenarioInstance, run_method
from .tolerance import SUCCESS_TOLERANCE, TolerancePolicy

__all__ = ["SIGMA_FRAGILE", "MARGIN_MULTIPLE", "PERTURBATION", "FRAGILE_SEEDS", "FragilityCheck", "verdict",
           "fragility_reasons", "perturbed_build", "check_fragile"]

#: σ_min below this [units of σ_min] makes a run suspect (vjwln's default damping threshold ε).
SIGMA_FRAGILE = 1e-6
#: A worst margin within this many tolerances of −tol makes a run suspect.
MARGIN_MULTIPLE = 10.0
#: Largest change of each joint of the start [rad] in a perturbed re-run.
PERTURBATION = 1e-9
#: Perturbed re-runs of a suspect run.
FRAGILE_SEEDS = 3


def verdict(log: SimulationLog | None, status: str, tolerance: TolerancePolicy = SUCCESS_TOLERANCE) -> str:
    """``success``, ``violation`` or the status of a run that did not complete."""
    if status != "completed" or log is None:
        return status
    return "violation" if violated_rows(log, tolerance) else "success"


def fragility_reasons(log: SimulationLog | None, status: str,
                      tolerance: TolerancePolicy = SUCCESS_TOLERANCE) -> list[str]:
    """What makes the run's verdict suspect (see the module docstring); [] for a clear one."""
    reasons = []
    if log is not None:
        sigma = log.diagnostics.get("sigma_min")
        if sigma is not None and np.isfinite(sigma).any() and np.nanmin(sigma) < SIGMA_FRAGILE:
            reasons.append("sigma_min")
        if log.margins.size:
            worst = _worst_margins(log)
            tol = tolerance.rows(log.constraint_families)
            near = np.abs(worst + tol) <= MARGIN_MULTIPLE * np.maximum(tol, np.finfo(float).tiny)
            if near.any():
                reasons.append("margin")
    if status == "diverged":
        reasons.append("diverged")
    return reasons


def perturbed_build(build: Callable[[], ScenarioInstance], seed: int,
                    size: float = PERTURBATION) -> Callable[[], ScenarioInstance]:
    """``build`` with its start q0 moved by a uniform draw in [−size, size] per joint.

    The move is made on the configuration manifold (``pinocchio.integrate``), from ``default_rng(seed)``.
    """

    def build_perturbed() -> ScenarioInstance:
        inst = build()
        model = inst.robot.model
        dq = np.random.default_rng(seed).uniform(-size, size, model.nv)
        return dataclasses.replace(inst, q0=pin.integrate(model, np.asarray(inst.q0, dtype=float), dq))

    return build_perturbed


@dataclass(frozen=True)
class FragilityCheck:
    """The outcome of :func:`check_fragile`.

    ``fragile``, the run's own ``verdict``, the perturbed re-runs' ``verdicts``
    (empty when the run was not suspect) and the ``reasons`` it was suspect.
    """

    fragile: bool
    verdict: str
    verdicts: tuple[str, ...] = ()
    reasons: tuple[str, ...] = ()
    #: the re-runs' simulated steps and the wall time [s] of their closed loops (SimulationLog.loop_s)
    rerun_steps: int = 0
    rerun_loop_s: float = 0.0


def check_fragile(build: Callable[[], ScenarioInstance], spec: MethodSpec, log: SimulationLog | None,
                  status: str, tolerance: TolerancePolicy = SUCCESS_TOLERANCE, *,
                  seeds: int = FRAGILE_SEEDS, size: float = PERTURBATION,
                  force: bool = False, plant: Callable[[], Any] | None = None) -> FragilityCheck:
    """Re-run a suspect run (or any, with ``force``) from ``seeds`` perturbed starts.

    ``log``/``status`` are the run's own (from :func:`redres.study.run_method` on ``build``).
    ``plant``: makes the run's plant (:mod:`redres.plants`) afresh for each re-run (None: ``exact``).
    The run is fragile when any perturbed verdict differs from its own.
    """
    own = verdict(log, status, tolerance)
    reasons = tuple(fragility_reasons(log, status, tolerance))
    if not (reasons or force) or seeds < 1 or status in ("unsupported", "unavailable", "error"):
        return FragilityCheck(False, own, (), reasons)
    verdicts = []
    steps, loop_s = 0, 0.0
    for seed in range(seeds):
        other, other_status, _ = run_method(perturbed_build(build, seed, size), spec,
                                            None if plant is None else plant())
        verdicts.append(verdict(other, other_status, tolerance))
        if other is not None:
            steps += other.n_steps
            loop_s += other.loop_s if math.isfinite(other.loop_s) else 0.0
    return FragilityCheck(any(v != own for v in verdicts), own, tuple(verdicts), reasons, steps, loop_s)
