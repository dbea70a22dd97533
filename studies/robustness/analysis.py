"""Why the proposed scheme leaves its limits off the paper's path: reusable analysis.

Used by the generated robustness report (``redres robustness``,
:mod:`.report`) to classify the failing runs of a campaign. Everything here reads a
:class:`~redres.simulate.SimulationLog` only (the diagnostics ``sigma_min``,
``weights``, ``dv_virtual``, ``guard_passes``, ``damping`` of ``vjwln`` and
``vjwln-robust``), so it works on any family and any stored run.

- :func:`classify_run`: for one run, where the first violation happened, the
  σ_min of J_v W⁻¹ J_vᵀ up to then, the rows whose weight had fallen below
  0.1, and the verdict: ``hypothesis-lost`` (σ_min fell below the damping
  threshold before the first crossing: Theorem 1 does not apply),
  ``healthy-violation`` (σ_min stayed above it: a defect of the
  implementation or of the discretization), ``kept`` or ``failed``; and
  whether the first crossing came while σ_min was still above the threshold
  (``healthy_crossing``: also in runs that fail later).
- :func:`discrete_rate_bound`: the largest |ν_i| for which the discrete step
  cannot cross a threshold, πα/(2 dt).
- :func:`direction_mismatch`: for r > n, how often the WLN's desired rate of a
  row (which the weights (43) read) and the rate the command realizes have
  opposite signs.
- :func:`task_events`: the steps where ``vjwln-robust`` gives up part of the
  task, grouped into events that name the binding rows and σ_min.

The three failing runs it is shown on are in :mod:`.reproducers`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from redres.simulate import SimulationLog
from redres.tolerance import SUCCESS_TOLERANCE
from redres.vjwln import BINDING_WEIGHT
from redres.vjwln_robust import discrete_rate_bound

__all__ = [
    "RunClass",
    "classify_run",
    "discrete_rate_bound",
    "direction_mismatch",
    "TaskEvent",
    "task_events",
]

@dataclass
class RunClass:
    """What :func:`classify_run` finds in one run (indices are samples of the log)."""

    verdict: str  # "kept", "hypothesis-lost", "healthy-violation", "failed"
    status: str
    first_violation: int | None  # first sample with a margin below −its tolerance
    first_virtual_crossing: int | None  # first sample with v outside [lower, upper] (34)
    first_low_sigma: int | None  # first sample with σ_min below the threshold
    sigma_before: float  # min σ_min over the samples up to the first crossing (nan if none)
    sigma_min: float  # the smallest σ_min of the run (redres.columns' name)
    violated_rows: list[str] = field(default_factory=list)
    low_weight_rows: list[str] = field(default_factory=list)  # w < 0.1 where σ_min fell (or at the crossing)
    max_violation: float = 0.0
    healthy_crossing: bool = False  # the first crossing came while σ_min was still above the threshold

    @property
    def min_sigma(self) -> float:
        """The earlier name of :attr:`sigma_min`."""
        return self.sigma_min

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _first(mask: np.ndarray) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def classify_run(log: SimulationLog, threshold: float) -> RunClass:
    """Classify one vjwln run against Theorem 1.

    Parameters
    ----------
    log : the run's log; needs the diagnostics ``sigma_min`` and ``weights``.
    threshold : the damping threshold ε the run used (σ_min below it = the
        hypothesis of Theorem 1 is lost), in the units of σ_min.

    Returns
    -------
    RunClass. The crossing that decides the verdict is the earlier of the
    first virtual-variable crossing (34) and the first violation of a margin:
    the virtual variable crosses first when the box itself is kept for a while
    longer (Proposition 1's row is stricter than the box).

    Raises
    ------
    KeyError if the log has no ``sigma_min`` or ``weights`` diagnostics.
    """
    sigma = log.diagnostics["sigma_min"]
    weights = log.diagnostics["weights"]
    margins = log.margins
    tol = SUCCESS_TOLERANCE.rows(log.constraint_families)  # the one success policy (redres.tolerance)
    violated = (margins < -tol) if margins.size else np.zeros((len(log.t), 0), bool)
    k_violation = _first(np.asarray(violated.any(axis=1)))
    v = log.c + log.tau
    k_virtual = _first(((v < log.lower - tol) | (v > log.upper + tol)).any(axis=1))
    k_low = _first(sigma < threshold)
    finite = np.isfinite(sigma)
    min_sigma = float(sigma[finite].min()) if finite.any() else float("nan")
    crossings = [k for k in (k_violation, k_virtual) if k is not None]
    k_cross = min(crossings) if crossings else None
    sigma_before = float("nan")
    if k_cross is not None:
        seg = sigma[: k_cross + 1]
        seg = seg[np.isfinite(seg)]
        sigma_before = float(seg.min()) if seg.size else float("nan")
    k_rows = k_low if k_low is not None else k_cross
    low_rows: list[str] = []
    if k_rows is not None:
        k_rows = min(k_rows, len(weights) - 1)
        while k_rows > 0 and not np.isfinite(weights[k_rows]).all():  # the last sample has no command
            k_rows -= 1
        low_rows = [log.constraint_names[i] for i in np.flatnonzero(weights[k_rows] < BINDING_WEIGHT)]
    names = [log.constraint_names[i] for i in np.flatnonzero(violated.any(axis=0))]
    max_violation = float(max(0.0, -np.nanmin(margins))) if margins.size else 0.0
    if log.status != "completed":
        verdict = "failed"
    elif k_violation is None:
        verdict = "kept"
    elif k_low is not None and k_cross is not None and k_low <= k_cross:
        verdict = "hypothesis-lost"
    else:
        verdict = "healthy-violation"
    healthy_crossing = k_cross is not None and not (k_low is not None and k_low <= k_cross)
    return RunClass(verdict, log.status, k_violation, k_virtual, k_low, sigma_before, min_sigma,
                    names, low_rows, max_violation, healthy_crossing)


def direction_mismatch(log: SimulationLog, row: str, window: tuple[int, int] | None = None) -> dict:
    """How the direction the weights read compares with the realized rate of ``row``.

    The weights (43) read the sign of the WLN's desired virtual rate
    (``dv_virtual``, = w ν); for r > n the command realizes
    ``T_c T_c^# (…)`` instead. The realized rate is the difference quotient of
    v = c + τ. Returns the fraction of samples (in ``window``, default the
    whole run) where the two have opposite signs while the row's weight is
    above 0.9 (read as free), and the medians of both rates there.
    """
    i = log.constraint_names.index(row)
    v = (log.c + log.tau)[:, i]
    realized = np.diff(v) / np.diff(log.t)
    desired = log.diagnostics["dv_virtual"][:-1, i]
    w = log.diagnostics["weights"][:-1, i]
    lo, hi = window if window is not None else (0, realized.size)
    sl = slice(lo, hi)
    opposite = (np.sign(desired[sl]) != np.sign(realized[sl])) & (w[sl] > 0.9)
    return {
        "fraction_opposite_while_free": float(opposite.mean()) if opposite.size else float("nan"),
        "median_desired": float(np.median(desired[sl][opposite])) if opposite.any() else float("nan"),
        "median_realized": float(np.median(realized[sl][opposite])) if opposite.any() else float("nan"),
    }


@dataclass
class TaskEvent:
    """A stretch of steps where the tracking gives way (damping active)."""

    start: float  # [s]
    end: float  # [s]
    sigma_min: float  # the smallest σ_min of the stretch
    max_residual: float  # max of the diagnostic task_residual [task units/s²]
    binding: list[str]  # rows with w < 0.1 at some step of the stretch
    frozen_steps: int  # steps where the guard had to freeze a row

    def __str__(self) -> str:
        return (f"t = {self.start:.3f}–{self.end:.3f} s: tracking gives way (σ_min ≥ {self.sigma_min:.2g}, "
                f"residual ≤ {self.max_residual:.3g}); binding rows: {', '.join(self.binding) or 'none'}"
                + (f"; {self.frozen_steps} steps froze a row" if self.frozen_steps else ""))

    @property
    def min_sigma(self) -> float:
        """The earlier name of :attr:`sigma_min`."""
        return self.sigma_min


def task_events(log: SimulationLog, min_residual: float = 1e-9) -> list[TaskEvent]:
    """Group the steps where the step gave up part of the CLIK reference into events.

    A step belongs to an event when ``damping`` > 0 or ``task_residual`` >
    ``min_residual``; consecutive steps form one event.
    """
    d = log.diagnostics
    n = len(log.t) - 1
    damping = np.nan_to_num(d.get("damping", np.zeros(n + 1))[:n])
    residual = np.nan_to_num(d.get("task_residual", np.zeros(n + 1))[:n])
    active = (damping > 0) | (residual > min_residual)
    if not active.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], active.astype(int), [0]))))
    guard = np.nan_to_num(d.get("guard_passes", np.zeros(n + 1))[:n])
    weights = d["weights"][:n]
    events = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        low = (weights[a:b] < BINDING_WEIGHT).any(axis=0)
        events.append(TaskEvent(float(log.t[a]), float(log.t[b - 1]), float(np.nanmin(d["sigma_min"][a:b])),
                                float(residual[a:b].max()), [log.constraint_names[i] for i in np.flatnonzero(low)],
                                int((guard[a:b] > 3).sum())))
    return events
