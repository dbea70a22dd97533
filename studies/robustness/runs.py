"""The in-process runs behind the robustness report (``redres robustness``).

Everything the report states about single runs is computed here, from runs made
now, never from stored numbers:

- :func:`rerun_campaign` rebuilds scenarios of a campaign from their family and
  seed (:mod:`redres_studies.campaign.families`), runs ``vjwln`` as it was before
  the step guard and the realized direction (:data:`OLD_VJWLN`), keeps the runs
  that failed or left a limit and classifies them and the current ``vjwln`` on
  the same scenarios with :func:`~redres_studies.robustness.classify_run`;
- :func:`dual_arm_direction` runs the dual-arm reproducer (r = 15 > n = 14) with
  the old and the realized direction and with the sphere alone (r = 1);
- :func:`reproducer_runs` runs the three reproducers with the old ``vjwln``,
  ``vjwln`` and ``vjwln-robust`` (the logs the figures are drawn from).

Units: rad, rad/s, m, s; σ_min in the task's units² (J_v W⁻¹ J_vᵀ).
"""

from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pandas as pd

from redres.errors import RedresError
from redres.resolver import make_resolver
from redres.simulate import SimulationLog, simulate
from redres.study import ScenarioInstance
from redres.tolerance import SUCCESS_TOLERANCE
from redres.vjwln import projection_weights

from ..campaign.families import get_family
from ..campaign.stats import outcome
from . import analysis as rb
from . import reproducers as rp

__all__ = ["OLD_VJWLN", "METHODS", "Run", "run", "rerun_campaign", "dual_arm_direction", "reproducer_runs",
           "REPRODUCERS", "SPHERE"]

#: ``vjwln`` as it was before the fixes: no step guard, the direction of (43) from ν only.
OLD_VJWLN = {"step_guard": False, "realized_direction": False}
#: The three variants compared: label → (resolver, parameters).
METHODS = {
    "vjwln (old)": ("vjwln", OLD_VJWLN),
    "vjwln": ("vjwln", {}),
    "vjwln-robust": ("vjwln-robust", {}),
}
#: The families whose failures are rerun, in report order.
RERUN_FAMILIES = ("case1", "case1-vel", "dual-arm", "urdf")
SPHERE = "sphere[A_tool]"
#: The reproducers of :mod:`redres_studies.robustness`: name → (builder, title).
REPRODUCERS = {
    "case1": (rp.reproducer_case1, "Case I, limits (48): the hypothesis of Theorem 1 lost"),
    "discretization": (rp.reproducer_discretization, "Case I with (49): a crossing with a healthy σ_min"),
    "dual_arm": (rp.reproducer_dual_arm, "dual arm, r = 15 > n = 14: the sphere left"),
}


@dataclass
class Run:
    """One run made here: its log (None if it never started), status and damping threshold ε."""

    log: SimulationLog | None
    status: str
    message: str
    threshold: float

    def classify(self) -> rb.RunClass | None:
        return None if self.log is None else rb.classify_run(self.log, self.threshold)


def run(inst: ScenarioInstance, method: str, params: dict | None = None) -> Run:
    """Run one of :data:`METHODS` (``params`` override its parameters) on ``inst``.

    ε is the threshold the resolver used (``vjwln-robust`` scales it to the task
    at the first step). A run the simulator stops (failed, diverged) is a log
    with that status; a redres error before the first step is a run without log.
    """
    resolver, base = METHODS[method]
    made = make_resolver(resolver, **{**base, **(params or {})})
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)  # a diverging run says so in its status
        try:
            log = simulate(inst.robot, inst.task, inst.trajectory, made, inst.q0, constraints=inst.constraints,
                           dq0=inst.dq0, dt=inst.dt, duration=inst.duration)
        except RedresError as exc:
            return Run(None, "failed", f"{type(exc).__name__}: {exc}", float("nan"))
    eps = getattr(made, "_eps", None)  # set by reset(); rescaled by vjwln-robust's first step
    return Run(log, log.status, log.error or "", float(eps) if eps is not None else float("nan"))


def _scenarios(runs: pd.DataFrame, limit: int) -> tuple[list[tuple[str, str, int]], int]:
    """The first ``limit`` scenarios (family, robot, seed) by seed, families interleaved."""
    keys = runs[runs["family"].isin(RERUN_FAMILIES)][["family", "robot", "seed"]].drop_duplicates()
    order = {f: i for i, f in enumerate(RERUN_FAMILIES)}
    keys = keys.assign(_o=keys["family"].map(order)).sort_values(["seed", "_o", "robot"])
    rows = [(f, r, int(s)) for f, r, s in keys[["family", "robot", "seed"]].itertuples(index=False)]
    return rows[:limit], len(rows)


def _recorded(runs: pd.DataFrame, method: str, column: str | None = None) -> dict:
    """(family, robot, seed) → the campaign's outcome of ``method`` (and ``column``)."""
    mine = runs[runs["method"] == method]
    if mine.empty:
        return {}
    keys = zip(mine["family"], mine["robot"], mine["seed"].astype(int), strict=True)
    values = outcome(mine) if column is None else zip(outcome(mine), mine[column], strict=True)
    return dict(zip(keys, values, strict=True))


def rerun_campaign(runs: pd.DataFrame, limit: int = 40) -> tuple[pd.DataFrame, dict]:
    """Old ``vjwln`` on the first ``limit`` scenarios of ``runs``; classify its bad runs.

    Parameters
    ----------
    runs : a campaign's ``runs.parquet`` rows (its scenarios: family, robot, seed).
    limit : at most this many scenarios are rerun (the first by seed, families
        interleaved); the current ``vjwln`` then runs on those that failed or
        violated with the old one.

    Returns
    -------
    (table, facts): one row per scenario where the old ``vjwln`` did not keep
    every limit (its classification, then the current ``vjwln``'s), and the
    counts: ``screened``, ``available`` (scenarios of the campaign in those
    families), ``campaign_vjwln`` (the campaign's own outcome of ``vjwln`` on
    the screened scenarios, when it has such rows), ``sns_iae_median`` (the
    campaign's median IAE of ``sns`` over its successes in those families: the
    table's ``campaign_sns_iae`` tells whether ``sns`` too lost the circle).
    """
    keys, available = _scenarios(runs, limit)
    recorded, sns = _recorded(runs, "vjwln"), _recorded(runs, "sns", "iae")
    rows = []
    for family, robot, seed in keys:
        inst = get_family(family).build(seed, robot)[0]
        old = run(inst, "vjwln (old)")
        c_old = old.classify()
        if c_old is not None and c_old.verdict == "kept":
            continue
        new = run(get_family(family).build(seed, robot)[0], "vjwln")
        c_new = new.classify()
        rows.append({
            "family": family, "robot": robot, "seed": seed,
            "old_status": old.status, "old_verdict": c_old.verdict if c_old else old.status,
            "old_sigma_lost": bool(c_old and c_old.first_low_sigma is not None),
            "old_healthy_crossing": bool(c_old and c_old.healthy_crossing),
            "old_sigma_before": c_old.sigma_before if c_old else np.nan,
            "old_low_rows": " ".join(c_old.low_weight_rows) if c_old else "",
            "old_max_violation": c_old.max_violation if c_old else np.nan,
            "new_status": new.status, "new_verdict": c_new.verdict if c_new else new.status,
            "new_max_violation": c_new.max_violation if c_new else np.nan,
            "campaign_vjwln": recorded.get((family, robot, seed), ""),
            "campaign_sns": sns.get((family, robot, seed), ("", np.nan))[0],
            "campaign_sns_iae": sns.get((family, robot, seed), ("", np.nan))[1],
        })
    facts = {"screened": len(keys), "available": available,
             "campaign_vjwln": Counter(recorded[k] for k in keys if k in recorded),
             "sns_iae_median": float(np.nanmedian([v[1] for k, v in sns.items() if v[0] == "success"
                                                   and k[0] in RERUN_FAMILIES] or [np.nan]))}
    return pd.DataFrame(rows), facts


def _sphere_margin(log: SimulationLog) -> float:
    """The smallest margin of the sphere row over the run [m] (negative: outside)."""
    i = log.constraint_names.index(SPHERE)
    return float(np.nanmin(log.margins[:, i]))


def _box_margin(log: SimulationLog) -> float:
    """The smallest margin of the joint boxes over the run [rad]."""
    rows = [i for i, name in enumerate(log.constraint_names) if name != SPHERE]
    return float(np.nanmin(log.margins[:, rows])) if rows else float("nan")


def dual_arm_direction(old: Run | None = None, new: Run | None = None, window: int = 150) -> dict:
    """The r > n finding on :func:`~redres_studies.robustness.reproducer_dual_arm`.

    Parameters
    ----------
    old, new : runs of the old ``vjwln`` and of ``vjwln`` on the reproducer
        (made here when not given).
    window : samples before the old run's first crossing of the sphere's virtual
        variable in which the directions are compared.

    Returns
    -------
    dict: for each of ``old``, ``realized only`` (``vjwln`` without the step guard,
    to isolate the direction), ``new`` and ``sphere alone`` (r = 1, the old
    ``vjwln``): the run, its smallest sphere and box margins, σ_min; and for the
    old run the window, :func:`direction_mismatch` there, the sphere's median
    weight there and W_p (46) of that weight.
    """
    old = old or run(rp.reproducer_dual_arm(), "vjwln (old)")
    new = new or run(rp.reproducer_dual_arm(), "vjwln")
    realized = run(rp.reproducer_dual_arm(), "vjwln", {"step_guard": False})
    alone = run(rp.reproducer_dual_arm(limits=False), "vjwln (old)")
    out: dict = {"runs": {}}
    for label, r in (("vjwln (old)", old), ("realized direction only", realized), ("vjwln", new),
                     ("sphere alone (r = 1), vjwln (old)", alone)):
        if r.log is None:
            out["runs"][label] = {"status": r.status}
            continue
        sigma = r.log.diagnostics["sigma_min"]
        out["runs"][label] = {"status": r.status, "sphere_margin": _sphere_margin(r.log),
                              "box_margin": _box_margin(r.log), "sigma_min": float(np.nanmin(sigma)),
                              "r": len(r.log.constraint_names), "n": r.log.q.shape[1]}
    log = old.log
    if log is None:
        return out
    i = log.constraint_names.index(SPHERE)
    v = (log.c + log.tau)[:, i]
    tol = SUCCESS_TOLERANCE.of(log.constraint_families[i])
    crossed = np.flatnonzero((v < log.lower[i] - tol) | (v > log.upper[i] + tol))
    outside = np.flatnonzero(log.margins[:, i] < -tol)
    end = int(crossed[0]) if crossed.size else len(log.t) - 1
    lo = max(0, end - window)
    weights = log.diagnostics["weights"][lo:end, i]
    w_med = float(np.nanmedian(weights)) if weights.size else float("nan")
    out.update({
        "window": (float(log.t[lo]), float(log.t[end])), "virtual_crossing": float(log.t[crossed[0]])
        if crossed.size else None, "margin_crossing": float(log.t[outside[0]]) if outside.size else None,
        "mismatch": rb.direction_mismatch(log, SPHERE, (lo, end)), "sphere_weight": w_med,
        "sphere_min_weight": float(np.nanmin(weights)) if weights.size else float("nan"),
        "wp": float(projection_weights(np.array([w_med]))[0]) if np.isfinite(w_med) else float("nan"),
    })
    return out


def reproducer_runs() -> dict[str, dict[str, Run]]:
    """Every reproducer of :data:`REPRODUCERS` with every method of :data:`METHODS`."""
    return {name: {method: run(build(), method) for method in METHODS}
            for name, (build, _title) in REPRODUCERS.items()}
