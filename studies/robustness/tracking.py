"""Section 6 of the robustness report: does ``vjwln-robust`` track like ``vjwln`` where ``vjwln`` needs no help?

Runs made in this process (never read from a store), each scenario rebuilt from
its family and seed (:mod:`redres_studies.campaign.families`):

- :func:`tracking_runs`: ``vjwln``, ``vjwln-robust`` (the damping gated: only
  while the undamped step's rates run past the cap ρ) and
  ``vjwln-robust`` with ``gated=False`` (the damping whenever σ_min < ε, the
  form before) on the seeds ``0 … seeds − 1`` of each family of
  :data:`TRACKING_FAMILIES` and :data:`KEEPING_FAMILIES`; per run its outcome,
  IAE and how often each mechanism acted (the damping, its gating, the step
  guard);
- :func:`tracking_table`: over the seeds where ``vjwln`` kept every
  constraint, the ratio (IAE + :data:`IAE_FLOOR`) / (vjwln's IAE +
  :data:`IAE_FLOOR`) (below the floor both track), its median and 90th
  percentile against :data:`RATIO_TARGETS`;
- :func:`keeping_table`: the constraint-keeping rate of each variant per
  family over every seed, against :data:`~.tables.TARGETS`;
- :func:`step_cost`: the per-step cost of both on Table 4's scenario with the
  benchmark's step timer (:func:`redres_studies.bench.timing.time_resolver`),
  the two measured in the same process, interleaved.

Units: IAE in m·s, accelerations in rad/s², step times in µs.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pandas as pd

from redres.metrics import iae, run_metrics

from ..bench.scenarios import SCENARIOS
from ..bench.timing import BenchSettings, time_resolver
from ..campaign.families import get_family
from ..campaign.stats import wilson_interval
from . import runs as rr
from .tables import TARGETS

__all__ = ["TRACKING_FAMILIES", "KEEPING_FAMILIES", "VARIANTS", "IAE_FLOOR", "RATIO_TARGETS", "COST_TARGET",
           "tracking_runs", "tracking_table", "keeping_table", "step_cost"]

#: (family, robot) pairs of the tracking comparison (robot None: the family's only one).
TRACKING_FAMILIES = (("case1", None), ("case1-fast", None), ("urdf", "panda"), ("urdf", "xarm7"),
                     ("urdf", "kinova"))
#: Families whose constraint-keeping is counted besides those.
KEEPING_FAMILIES = (("case1-vel", None), ("dual-arm", None))
#: label → (resolver, parameters) of the compared variants.
VARIANTS = {
    "vjwln": ("vjwln", {}),
    "vjwln-robust": ("vjwln-robust", {}),
    "vjwln-robust, ungated": ("vjwln-robust", {"gated": False}),
}
#: [m·s] added to both IAEs of a ratio: below it both track (the circle's error is round-off and the CLIK lag).
IAE_FLOOR = 1e-4
#: The issue's targets on the ratio: quantile → the largest ratio allowed.
RATIO_TARGETS = {0.5: 1.5, 0.9: 3.0}
#: vjwln-robust's per-step cost on Table 4 at most this times vjwln's.
COST_TARGET = 1.3


def _share(diag: dict, key: str, positive: bool = True) -> float:
    """The fraction of the logged steps whose scalar diagnostic ``key`` is > 0 (NaN when absent)."""
    if key not in diag:
        return math.nan
    a = np.asarray(diag[key], dtype=float)[:-1]  # the last sample has no step
    return float(np.mean(a > 0)) if a.size else math.nan


def tracking_runs(seeds: int, progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Every variant of :data:`VARIANTS` on the seeds 0 … ``seeds`` − 1 of each family; one row per run.

    Columns: family, robot, seed, method, status, kept (completed and every
    margin ≥ −its success tolerance), iae [m·s], damped, spared, guarded (the
    fractions of the steps on which the damping (13) acted, on which the gating
    left it out although σ_min < ε, on which the step guard re-solved),
    max_ddq (largest |q̈_j| [rad/s²]).
    """
    say = progress or (lambda _msg: None)
    rows = []
    for family, robot in (*TRACKING_FAMILIES, *KEEPING_FAMILIES):
        say(f"tracking: {family}{'/' + robot if robot else ''}, {seeds} seeds...")
        fam = get_family(family)
        for seed in range(seeds):
            inst, _ = fam.build(seed, robot)
            for label, (resolver, params) in VARIANTS.items():
                r = rr.run(inst, resolver, params)
                row = {"family": family, "robot": robot or fam.robots[0], "seed": seed, "method": label,
                       "status": r.status, "kept": False, "iae": math.nan, "damped": math.nan,
                       "spared": math.nan, "guarded": math.nan, "max_ddq": math.nan}
                if r.log is not None:
                    d = r.log.diagnostics
                    row.update(kept=bool(run_metrics(r.log)["satisfied"]), iae=iae(r.log),
                               damped=_share(d, "damping"), spared=_share(d, "damping_spared"),
                               guarded=_share(d, "guard_passes"),
                               max_ddq=float(np.nanmax(np.abs(r.log.ddq))) if np.isfinite(r.log.ddq).any()
                               else math.nan)
                rows.append(row)
    return pd.DataFrame(rows)


def _safe_seeds(runs: pd.DataFrame) -> set[int]:
    """The seeds of ``runs`` (one family and robot) on which vjwln kept every constraint."""
    return set(runs.loc[(runs["method"] == "vjwln") & runs["kept"], "seed"])


def _ratio(runs: pd.DataFrame, label: str) -> pd.Series:
    """(IAE of ``label`` + floor) / (vjwln's + floor) per seed where vjwln kept every constraint."""
    key = ["family", "robot", "seed"]
    base = runs[(runs["method"] == "vjwln") & runs["kept"]].set_index(key)["iae"]
    other = runs[runs["method"] == label].set_index(key)["iae"].reindex(base.index)
    return (other + IAE_FLOOR) / (base + IAE_FLOOR)


def tracking_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per family and robot: the IAE ratios to vjwln over the seeds vjwln kept, the verdicts, the mechanisms."""
    out = []
    tracked = {(f, r or get_family(f).robots[0]) for f, r in TRACKING_FAMILIES}
    for (family, robot), g in runs.groupby(["family", "robot"], sort=False):
        if (family, robot) not in tracked:
            continue
        row: dict = {"family": family, "robot": robot, "seeds": int(g["seed"].nunique()),
                     "vjwln kept": int((g["method"].eq("vjwln") & g["kept"]).sum())}
        for label in VARIANTS:
            if label == "vjwln":
                continue
            ratio = _ratio(g, label).dropna()
            q = {p: float(np.quantile(ratio, p)) if len(ratio) else math.nan for p in RATIO_TARGETS}
            row.update({f"{label}: ratio median": q[0.5], f"{label}: ratio p90": q[0.9],
                        f"{label}: worst ratio": float(ratio.max()) if len(ratio) else math.nan})
            if label == "vjwln-robust":
                met = all(q[p] <= t for p, t in RATIO_TARGETS.items())
                row["verdict"] = "no data" if not len(ratio) else ("met" if met else "NOT met")
        safe = _safe_seeds(g)
        for label, key, what in (("vjwln-robust, ungated", "damped", "seeds it damped"),
                                 ("vjwln-robust", "damped", "seeds it damped"),
                                 ("vjwln-robust", "spared", "seeds the gating spared")):
            mine = g[(g["method"] == label) & g["seed"].isin(safe)]
            row[f"{label}: {what}"] = int((mine[key] > 0).sum())
        out.append(row)
    return pd.DataFrame(out)


def keeping_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per family, robot and variant: kept / runs (95 % Wilson interval), diverged, the issue's target, the damping.

    ``vjwln``'s λ > 0 is the paper's round-off guard (σ_min < 1e-6), the others' the damping (13) they use.
    """
    out = []
    for (family, robot, method), g in runs.groupby(["family", "robot", "method"], sort=False):
        kept, n = int(g["kept"].sum()), len(g)
        lo, hi = wilson_interval(kept, n)
        target = TARGETS.get(family)
        row = {"family": family, "robot": robot, "method": method, "runs": n, "kept": kept, "rate [95 % CI]":
               f"{kept / n:.1%} [{lo:.1%}, {hi:.1%}]", "diverged": int((g["status"] == "diverged").sum()),
               "failed": int(g["status"].isin(["failed", "error"]).sum()),
               "required": "—" if target is None else f"≥ {target:.0%}",
               "steps with λ > 0 (median share)": float(g["damped"].median()),
               "largest |q̈| [rad/s²]": float(g["max_ddq"].max())}
        out.append(row)
    return pd.DataFrame(out)


def step_cost(repeats: int = 3, progress: Callable[[str], None] | None = None) -> dict:
    """Median µs per step of vjwln and vjwln-robust on Table 4's scenario, interleaved ``repeats`` times.

    The benchmark's replay timer (the resolver alone on the recorded inputs of
    the whole run; :func:`~redres_studies.bench.timing.time_resolver`); each
    method's figure is the median of its repeats. Returns ``{"vjwln": µs,
    "vjwln-robust": µs, "ratio": robust / vjwln}``.
    """
    settings = BenchSettings(warmup=200, blocks=None, block_steps=50, study_cost=False, profile_steps=0,
                             call_repeats=1)
    times: dict[str, list[float]] = {"vjwln": [], "vjwln-robust": []}
    for k in range(repeats):
        for method in times:
            (progress or (lambda _msg: None))(f"step cost on table4: {method}, repeat {k + 1}/{repeats}...")
            times[method].append(time_resolver(method, SCENARIOS["table4"], settings)["us_per_step_median"])
    out = {m: float(np.median(t)) for m, t in times.items()}
    out["ratio"] = out["vjwln-robust"] / out["vjwln"]
    return out
