"""Statistics of a campaign's runs: per-method summaries, paired comparisons, unsolved scenarios.

Definitions (one row of ``runs.parquet`` is one run):

- a run is a **success** when it completed with every constraint kept
  (``status == "completed"`` and ``satisfied``), a **violation** when it
  completed but left a limit, a **failure** when it did not complete
  (failed, diverged, error); ``unsupported`` runs (the method cannot express
  a constraint of the scenario) are counted apart, as are ``invalid`` runs (a
  set-up refused before the first step) and ``unknown`` ones (completed, but
  ``satisfied`` missing), and the rates are over the runs the method accepted
  (n − n_unsupported − n_not_judged), so they add up to 1;
- a **scenario** is (family, robot, seed); it is **solvable** when at least
  one method of the campaign succeeded on it. The ``solvable_*`` columns
  restrict a method's runs to those scenarios, so that a method is not
  blamed for a scenario no method could do (with one method in the campaign
  they are its successes only: read them beside the others);
- a run is **deployable** when it is a success and its acceleration, jerk
  and torque stay within the robot's limit profile (the ``deployable``
  column, :mod:`redres.deployability`); the deployable rate is over the
  accepted runs, a run without a log counting as not deployable, and only
  for the (family, robot) whose runs carry a verdict (NaN elsewhere);
- confidence intervals are 95 % Wilson score intervals;
- IAE quantiles are over the successful runs (linear interpolation); the
  ``max_violation`` 95th percentile is over every accepted run with a log,
  as an observed value (inverted CDF: a violation that could not be
  measured is inf, and stays so).
"""

from __future__ import annotations

import math
from itertools import combinations
from typing import Literal

import numpy as np
import pandas as pd

from redres.errors import InputError

__all__ = ["NOT_JUDGED", "Z95", "wilson_interval", "outcome", "summarize", "paired_comparison", "unsolved_scenarios",
           "mcnemar_exact", "plant_comparison", "plant_ranking", "SCENARIO", "GROUP", "success_at",
           "success_by_tolerance", "fragile_runs", "code_versions", "column_agreement", "judged", "deployed",
           "variant_comparison"]

#: Two-sided 95 % standard-normal quantile.
Z95 = 1.959963984540054
SCENARIO = ["family", "robot", "seed"]
GROUP = ["family", "robot"]


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``successes / n``.

    Returns (low, high) within [0, 1]; (NaN, NaN) when ``n == 0``.

    Raises
    ------
    InputError
        ``successes`` outside [0, n] or a negative ``n``.
    """
    if n < 0 or not 0 <= successes <= max(n, 0):
        raise InputError(f"wilson_interval needs 0 ≤ successes ≤ n, got successes={successes}, n={n}")
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # exact ends at 0 and n successes (the formula gives them up to rounding)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Two-sided exact McNemar p-value on the discordant pairs (binomial, p = ½)."""
    n = a_only + b_only
    if n == 0:
        return 1.0
    k = min(a_only, b_only)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


#: Outcomes that are no verdict on the method, counted apart from the rates like ``unsupported``:
#: ``invalid`` (a set-up redres refused before the first step) and ``unknown`` (a completed run
#: whose ``satisfied`` is missing).
NOT_JUDGED = ("unsupported", "invalid", "unknown")


def outcome(runs: pd.DataFrame) -> pd.Series:
    """Per run: "success", "violation", "unsupported", "invalid", "unknown" or the status of a failure.

    ``satisfied`` is read as a verdict only when it is a boolean: a missing
    one (NaN, None) makes a completed run "unknown", never a success.
    """
    completed = runs["status"] == "completed"
    verdict = runs["satisfied"] if "satisfied" in runs else pd.Series(np.nan, index=runs.index)
    known = verdict.map(lambda v: isinstance(v, (bool, np.bool_)))
    satisfied = verdict.where(known, False).astype(bool)
    out = runs["status"].astype(str).copy()
    out[completed & known & satisfied] = "success"
    out[completed & known & ~satisfied] = "violation"
    out[completed & ~known] = "unknown"
    return out


def judged(runs: pd.DataFrame) -> bool:
    """True when some run of ``runs`` has a deployable verdict (its robot has a limit profile)."""
    return "deployable" in runs.columns and bool(runs["deployable"].notna().any())


def deployed(runs: pd.DataFrame) -> pd.Series:
    """Per run: True when it is deployable (a missing verdict, e.g. no log, is False)."""
    if "deployable" not in runs.columns:
        return pd.Series(False, index=runs.index)
    return runs["deployable"].eq(True).fillna(False).astype(bool)


def _deployable_columns(accepted: pd.DataFrame, verdict: bool) -> dict:
    """n_deployable, deployable_rate and its Wilson interval over the accepted runs (NaN without verdict)."""
    if not verdict:
        return {"n_deployable": math.nan, "deployable_rate": math.nan,
                "deployable_ci_low": math.nan, "deployable_ci_high": math.nan}
    k, m = int(deployed(accepted).sum()), len(accepted)
    low, high = wilson_interval(k, m)
    return {"n_deployable": k, "deployable_rate": k / m if m else math.nan,
            "deployable_ci_low": low, "deployable_ci_high": high}


def _solvable(runs: pd.DataFrame, result: pd.Series) -> pd.Series:
    solved = result.eq("success").groupby([runs[c] for c in SCENARIO]).transform("any")
    return solved.astype(bool)


def _method_order(runs: pd.DataFrame, order) -> list[str]:
    present = list(dict.fromkeys(runs["method"]))
    order = [m for m in (order or []) if m in present]
    return order + sorted(m for m in present if m not in order)


def _quantile(values: pd.Series, q: float, method: Literal["linear", "inverted_cdf"] = "linear") -> float:
    present = values.to_numpy(dtype=float)
    present = present[~np.isnan(present)]  # NaN: no value for that run
    return float(np.quantile(present, q, method=method)) if present.size else math.nan


def summarize(runs: pd.DataFrame, method_order=None) -> pd.DataFrame:
    """One row per (family, robot, method); see the module docstring for the definitions."""
    if runs.empty:
        return pd.DataFrame()
    result = outcome(runs)
    solvable = _solvable(runs, result)
    rows = []
    methods = _method_order(runs, method_order)
    for (family, robot), group in runs.groupby(GROUP, sort=True):
        verdict = judged(group)
        for method in methods:
            mine = group[group["method"] == method]
            if mine.empty:
                continue
            res = result.loc[mine.index]
            accepted = mine[~res.isin(NOT_JUDGED)]
            m = len(accepted)
            k = int((res == "success").sum())
            violations = int((res == "violation").sum())
            low, high = wilson_interval(k, m)
            solv = accepted[solvable.loc[accepted.index]]
            ks = int((result.loc[solv.index] == "success").sum())
            s_low, s_high = wilson_interval(ks, len(solv))
            ok = accepted[res.loc[accepted.index] == "success"]
            fragile = _fragile(accepted)
            rows.append({
                "family": family, "robot": robot, "method": method,
                "n": len(mine), "n_unsupported": int((res == "unsupported").sum()),
                "n_not_judged": int(res.isin(("invalid", "unknown")).sum()), "n_success": k,
                # fragile runs are counted apart: the successes whose verdict a perturbation flips,
                # and every fragile run (NaN: the rows were computed before fragility was checked)
                "n_success_fragile": int((fragile & (res.loc[accepted.index] == "success")).sum())
                if "fragile" in accepted else math.nan,
                "n_fragile": int(fragile.sum()) if "fragile" in accepted else math.nan,
                "success_rate": k / m if m else math.nan, "success_ci_low": low, "success_ci_high": high,
                **_deployable_columns(accepted, verdict),
                "violation_rate": violations / m if m else math.nan,
                "failure_rate": (m - k - violations) / m if m else math.nan,
                "n_solvable": len(solv),
                "solvable_success_rate": ks / len(solv) if len(solv) else math.nan,
                "solvable_ci_low": s_low, "solvable_ci_high": s_high,
                "iae_median": _quantile(ok["iae"], 0.5), "iae_p90": _quantile(ok["iae"], 0.9),
                **({"iae_orientation_median": _quantile(ok["iae_orientation"], 0.5)}
                   if "iae_orientation" in ok else {}),
                "max_violation_p95": _quantile(accepted["max_violation"], 0.95, "inverted_cdf"),
                "us_per_step_median": _quantile(accepted["us_per_step_median"], 0.5)
                if "us_per_step_median" in accepted else math.nan,
            })
    return pd.DataFrame(rows)


def _fragile(runs: pd.DataFrame) -> pd.Series:
    """The ``fragile`` column as booleans (False where it is missing)."""
    if "fragile" not in runs:
        return pd.Series(False, index=runs.index)
    return runs["fragile"].fillna(False).astype(bool)


def success_at(runs: pd.DataFrame, tol: float) -> pd.Series:
    """Per run: completed with every constraint family's max. violation ≤ ``tol`` (one tolerance
    in every unit), i.e. the verdict at that tolerance, from the stored columns alone."""
    completed = runs["status"] == "completed"
    violation = runs["max_violation"].astype(float).fillna(np.inf)
    return completed & (violation <= tol)


def success_by_tolerance(runs: pd.DataFrame, tolerances, method_order=None,
                         by: list[str] | None = None) -> pd.DataFrame:
    """Success rate over the accepted runs at each tolerance: one row per method (and per ``by``
    group), one column per tolerance (``f"{tol:g}"``)."""
    if runs.empty:
        return pd.DataFrame()
    accepted = runs[outcome(runs) != "unsupported"]
    keys = (by or []) + ["method"]
    rows = []
    methods = _method_order(runs, method_order)
    for group, sub in accepted.groupby(keys, sort=True) if by else accepted.groupby("method"):
        names = group if isinstance(group, tuple) else (group,)
        rows.append({**dict(zip(keys, names, strict=True)),
                     "n": len(sub), **{f"{t:g}": float(success_at(sub, t).mean()) for t in tolerances}})
    frame = pd.DataFrame(rows)
    if frame.empty:
        return frame
    frame["_order"] = frame["method"].map({m: i for i, m in enumerate(methods)})
    return frame.sort_values([*(by or []), "_order"]).drop(columns="_order").reset_index(drop=True)


def fragile_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs marked fragile: key, own verdict, perturbed verdicts, reasons."""
    if "fragile" not in runs:
        return pd.DataFrame(columns=[*SCENARIO, "method", "outcome", "fragile_verdicts", "fragile_reasons"])
    frame = runs.assign(outcome=outcome(runs))[_fragile(runs)]
    return frame[[*SCENARIO, "method", "outcome", "fragile_verdicts", "fragile_reasons"]].reset_index(drop=True)


def code_versions(runs: pd.DataFrame) -> pd.Series:
    """Rows per ``code_hash`` (``"not recorded"`` for rows computed before rows carried it)."""
    if "code_hash" not in runs:
        return pd.Series({"not recorded": len(runs)}, dtype=int)
    codes = runs["code_hash"].fillna("").astype(str).replace("", "not recorded")
    return codes.value_counts(sort=True)


def column_agreement(a: pd.DataFrame, b: pd.DataFrame, key=("family", "robot", "seed", "method")) -> pd.DataFrame:
    """How two computations of the same runs agree, per column shared by both: rows compared,
    rows bit-identical (NaN = NaN), largest relative difference of the numeric ones."""
    key = list(key)
    left, right = a.set_index(key).sort_index(), b.set_index(key).sort_index()
    common = left.index.intersection(right.index)
    left, right = left.loc[common], right.loc[common]
    rows = []
    for column in [c for c in left.columns if c in right.columns]:
        x, y = left[column], right[column]
        same = (x == y) | (x.isna() & y.isna())
        rel = math.nan
        if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y) \
                and not pd.api.types.is_bool_dtype(x):
            xv, yv = x.to_numpy(dtype=float), y.to_numpy(dtype=float)
            finite = np.isfinite(xv) & np.isfinite(yv)
            scale = np.maximum(np.abs(xv), np.abs(yv))[finite]
            diff = np.abs(xv - yv)[finite]
            rel = float(np.max(np.where(scale > 0, diff / np.where(scale > 0, scale, 1.0), 0.0))) \
                if diff.size else 0.0
        rows.append({"column": column, "rows": len(common), "identical": int(same.sum()),
                     "max_rel_diff": rel})
    return pd.DataFrame(rows)


def _paired_cells(ga: pd.DataFrame, gb: pd.DataFrame) -> tuple[pd.Index, dict]:
    """The seeds both sides judged (neither ``unsupported``, ``invalid`` nor ``unknown``) and the
    paired cells on them: counts of success on one side only, on both, on neither, McNemar's exact
    p-value, and the median IAE of each side over the seeds both succeeded on.

    ``ga``, ``gb``: one side's rows each, indexed by seed, with an ``outcome`` column.
    """
    seeds = ga.index.intersection(gb.index)
    seeds = seeds[~ga.loc[seeds, "outcome"].isin(NOT_JUDGED).to_numpy()
                  & ~gb.loc[seeds, "outcome"].isin(NOT_JUDGED).to_numpy()]
    sa = ga.loc[seeds, "outcome"].eq("success").to_numpy()
    sb = gb.loc[seeds, "outcome"].eq("success").to_numpy()
    both = seeds[sa & sb]
    a_only, b_only = int((sa & ~sb).sum()), int((~sa & sb).sum())
    return seeds, {"n_pairs": len(seeds), "a_only": a_only, "b_only": b_only, "both": len(both),
                   "neither": int((~sa & ~sb).sum()), "mcnemar_p": mcnemar_exact(a_only, b_only),
                   "iae_median_a": _quantile(ga.loc[both, "iae"], 0.5),
                   "iae_median_b": _quantile(gb.loc[both, "iae"], 0.5)}


def paired_comparison(runs: pd.DataFrame, method_order=None) -> pd.DataFrame:
    """For each pair of methods (A before B) and each (family, robot), on the seeds both ran
    (and both accepted): on how many A succeeded where B did not (``a_only``), the
    reverse (``b_only``), both, neither, the exact McNemar p-value, and the median
    IAE of each over the seeds where both succeeded. Where the runs carry a deployable verdict,
    the same counts for it (``deploy_a_only``, ``deploy_b_only``, ``deploy_both``,
    ``deploy_neither``, ``deploy_mcnemar_p``; NaN elsewhere)."""
    if runs.empty:
        return pd.DataFrame()
    frame = runs.assign(outcome=outcome(runs), _deployed=deployed(runs))
    methods = _method_order(runs, method_order)
    rows = []
    for (family, robot), group in frame.groupby(GROUP, sort=True):
        verdict = judged(group)
        by_method = {m: g.set_index("seed") for m, g in group.groupby("method")}
        present = [m for m in methods if m in by_method]
        for a, b in combinations(present, 2):
            ga, gb = by_method[a], by_method[b]
            seeds, cells = _paired_cells(ga, gb)
            deploy: dict = dict.fromkeys(("deploy_a_only", "deploy_b_only", "deploy_both", "deploy_neither",
                                          "deploy_mcnemar_p"), math.nan)
            if verdict:
                da = ga.loc[seeds, "_deployed"].to_numpy(dtype=bool)
                db = gb.loc[seeds, "_deployed"].to_numpy(dtype=bool)
                d_a, d_b = int((da & ~db).sum()), int((~da & db).sum())
                deploy = {"deploy_a_only": d_a, "deploy_b_only": d_b, "deploy_both": int((da & db).sum()),
                          "deploy_neither": int((~da & ~db).sum()), "deploy_mcnemar_p": mcnemar_exact(d_a, d_b)}
            rows.append({"family": family, "robot": robot, "method_a": a, "method_b": b, **cells, **deploy})
    return pd.DataFrame(rows)


def unsolved_scenarios(runs: pd.DataFrame, method_order=None) -> pd.DataFrame:
    """The scenarios (family, robot, seed) no method succeeded on, with each method's outcome."""
    if runs.empty:
        return pd.DataFrame()
    result = outcome(runs)
    frame = runs.assign(outcome=result)[~_solvable(runs, result)]
    methods = _method_order(runs, method_order)
    rows = []
    for (family, robot, seed), group in frame.groupby(SCENARIO, sort=True):
        got = dict(zip(group["method"], group["outcome"], strict=True))
        first = group.iloc[0]
        rows.append({
            "family": family, "robot": robot, "seed": int(seed),
            "radius": first.get("radius", math.nan), "duration": first.get("duration", math.nan),
            "outcomes": "; ".join(f"{m}: {got[m]}" for m in methods if m in got),
        })
    return pd.DataFrame(rows)


def plant_comparison(runs: pd.DataFrame, plant_order: list[str], method_order=None) -> pd.DataFrame:
    """Each method's outcome under the first plant (A) against each other plant (B), seed by seed.

    ``runs`` has a ``plant_label`` column. Per (family, robot, method, plant B), on
    the seeds the method ran (and accepted) under both: ``kept_a_lost_b`` (success
    under A, not under B), ``kept_b_lost_a``, both, neither, the exact McNemar
    p-value, and the median IAE under each over the seeds kept under both.
    """
    if runs.empty or len(plant_order) < 2:
        return pd.DataFrame()
    frame = runs.assign(outcome=outcome(runs))
    reference, others = plant_order[0], plant_order[1:]
    rows = []
    for (family, robot), group in frame.groupby(GROUP, sort=True):
        for method in _method_order(group, method_order):
            mine = group[group["method"] == method]
            by_plant = {p: g.set_index("seed") for p, g in mine.groupby("plant_label")}
            if reference not in by_plant:
                continue
            ga = by_plant[reference]
            for other in (p for p in others if p in by_plant):
                _, cells = _paired_cells(ga, by_plant[other])
                cells["kept_a_lost_b"], cells["kept_b_lost_a"] = cells.pop("a_only"), cells.pop("b_only")
                rows.append({"family": family, "robot": robot, "method": method, "plant_a": reference,
                             "plant_b": other, **cells})
    return pd.DataFrame(rows)


def plant_ranking(runs: pd.DataFrame, plant_order: list[str], method_order=None) -> pd.DataFrame:
    """The methods ranked under each plant: one column per plant, row i the i-th best.

    Over every run of the campaign under that plant (families pooled) a
    method's rate is its successes over the runs it accepted; ties are broken
    by the median IAE of the successful runs (smaller first), then by name.
    Cells read ``method k/m``.
    """
    if runs.empty:
        return pd.DataFrame()
    result = outcome(runs)
    columns: dict[str, list[str]] = {}
    for plant in plant_order:
        mine = runs[runs["plant_label"] == plant]
        scored = []
        for method in _method_order(mine, method_order):
            res = result.loc[mine.index[mine["method"] == method]]
            accepted = res[res != "unsupported"]
            if accepted.empty:
                continue
            k = int((accepted == "success").sum())
            iae = _quantile(mine.loc[accepted.index[accepted == "success"], "iae"], 0.5)
            scored.append((-k / len(accepted), math.inf if math.isnan(iae) else iae, method,
                           f"{method} {k}/{len(accepted)}"))
        columns[plant] = [cell for *_, cell in sorted(scored)]
    depth = max((len(c) for c in columns.values()), default=0)
    return pd.DataFrame({"rank": range(1, depth + 1),
                         **{p: c + [""] * (depth - len(c)) for p, c in columns.items()}})


def variant_comparison(runs: pd.DataFrame, variants: dict[str, str], by=GROUP) -> pd.DataFrame:
    """Each method A against its variant B (``variants``: {A: B}, e.g. ``sns`` and ``sns@tuned``), seed by seed.

    Per ``by`` group (default (family, robot)) and pair, on the seeds both ran and accepted: the
    paired cells of :func:`paired_comparison` (``a_only``, ``b_only``, ``both``, ``neither``,
    ``mcnemar_p``, ``iae_median_a``/``_b`` over the seeds both succeeded on) and each side's
    success rate on those seeds with its Wilson interval (``success_a``, ``ci_a_low``, ...).
    """
    if runs.empty:
        return pd.DataFrame()
    frame = runs.assign(outcome=outcome(runs))
    rows = []
    for keys, group in frame.groupby(list(by), sort=True):
        by_method = {m: g.set_index("seed") for m, g in group.groupby("method")}
        for a, b in variants.items():
            if a not in by_method or b not in by_method:
                continue
            _, cells = _paired_cells(by_method[a], by_method[b])
            n = cells["n_pairs"]
            sides = {}
            for side, k in (("a", cells["a_only"] + cells["both"]), ("b", cells["b_only"] + cells["both"])):
                low, high = wilson_interval(k, n)
                sides.update({f"success_{side}": k / n if n else math.nan, f"ci_{side}_low": low,
                              f"ci_{side}_high": high})
            rows.append({**dict(zip(by, keys, strict=True)), "method_a": a, "method_b": b, **cells, **sides})
    return pd.DataFrame(rows)
