"""The deployability part of a campaign's report: which methods' motions the robot accepts.

Only for the (family, robot) whose runs carry a ``deployable`` verdict (their
robot has a limit profile, :mod:`redres.limits`): :func:`deployability_table`
(the deployable rate beside the success rate, then over the successful runs
how many went past each limit and the largest ratio), :func:`deployability_text`
(``deployability.md``, which the README quotes) and CAMPAIGN.md's section
(:func:`deploy_lines`, with the paired comparison of deployable runs).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from redres.deployability import RATIOS, VERDICT_TOLERANCES

from .cells import fmt, md, pair_matrix, rate_cell
from .families import DATASHEET_BLOCKS
from .stats import NOT_JUDGED, judged, outcome

__all__ = ["deployability_table", "deployability_text", "deploy_lines"]


def _deploy_pair_matrix(paired: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Cell (A, B): seeds where A's run was deployable and B's was not."""
    return pair_matrix(paired.assign(a_only=paired["deploy_a_only"].astype(int),
                                      b_only=paired["deploy_b_only"].astype(int)), order)


def _enforced(mine: pd.DataFrame) -> list[str] | None:
    """The datasheet blocks a method's runs enforced (None: the family has no optional datasheet blocks)."""
    if "unenforced" not in mine or mine["unenforced"].isna().all():
        return None
    dropped = set(" ".join(mine["unenforced"].dropna().astype(str)).split())
    return [name for name in DATASHEET_BLOCKS if name not in dropped]


def deployability_table(runs: pd.DataFrame, summary: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Per (family, robot) with a verdict and method that accepted runs: the deployable rate beside
    the success rate, then, over the successful runs, how many went past each limit and the
    largest ratio of each.

    Where the family gives the datasheet's limits as optional constraints (``urdf-deploy``), the
    columns ``enforces`` (the limits the method took: acc, viability, jerk, torque) and ``past an
    enforced limit`` (its accepted runs beyond a limit it enforces, by more than the verdict's
    tolerance: a fault of the method's translation or of its back-end's tolerance if not 0) come first."""
    rows = []
    for (family, robot), group in runs.groupby(["family", "robot"], sort=True):
        if not judged(group):
            continue
        result = outcome(group)
        sub = summary[(summary["family"] == family) & (summary["robot"] == robot)].set_index("method")
        for method in order:
            mine = group[(group["method"] == method) & ~result.isin(NOT_JUDGED)]
            if method not in sub.index or mine.empty:
                continue
            ok = mine[result.loc[mine.index] == "success"]
            rec = sub.loc[method]
            row = {"family": family, "robot": robot, "method": method, "n": len(mine)}
            enforced = _enforced(mine)
            if enforced is not None:
                row["enforces"] = ", ".join(name.removeprefix("datasheet-") for name in enforced) or "—"
                past = np.zeros(len(mine), bool)
                for name in enforced:
                    ratio = DATASHEET_BLOCKS[name]
                    if ratio is not None and ratio in mine:
                        past |= mine[ratio].to_numpy(dtype=float) > 1.0 + VERDICT_TOLERANCES[ratio]
                row["past an enforced limit"] = int(past.sum())
            row |= {"n_deployable": int(rec["n_deployable"]),
                    "deployable [95 % CI]": rate_cell(rec["deployable_rate"], rec["deployable_ci_low"],
                                                      rec["deployable_ci_high"]),
                    "success [95 % CI]": rate_cell(rec["success_rate"], rec["success_ci_low"],
                                                   rec["success_ci_high"])}
            for ratio in RATIOS:
                values = ok[ratio].to_numpy(dtype=float) if ratio in ok else np.full(len(ok), np.nan)
                tol = VERDICT_TOLERANCES.get(ratio, 0.0)
                row[f"successes past {RATIOS[ratio].replace('_', ' ')}"] = int((values > 1.0 + tol).sum())
                row[f"max {ratio}"] = fmt(float(np.nanmax(values)) if np.isfinite(values).any() else np.nan)
            rows.append(row)
    return pd.DataFrame(rows)


def _names(methods: list[str]) -> str:
    return ", ".join(f"`{m}`" for m in methods) or "—"


def deployability_text(table: pd.DataFrame, commit: str | None = None) -> str:
    """``deployability.md``: per (family, robot), which methods had every accepted run deployable,
    some, or none, then :func:`deployability_table` (generated; the README quotes it)."""
    lines = []
    for (family, robot), sub in table.groupby(["family", "robot"], sort=False):
        counts = [(rec["method"], rec["n"], rec["n_deployable"]) for rec in sub.to_dict("records") if rec["n"]]
        every = [m for m, n, k in counts if k == n]
        some = [m for m, n, k in counts if 0 < k < n]
        none = [m for m, n, k in counts if k == 0]
        lines.append(f"On `{family}` / {robot}, the methods whose every accepted run was deployable: "
                     f"{_names(every)}; some of them: {_names(some)}; none: {_names(none)}.")
        if "past an enforced limit" in sub:
            past = [rec["method"] for rec in sub.to_dict("records") if rec["past an enforced limit"] > 0]
            lines.append(f"Methods with runs past a limit they enforce: {_names(past)}."
                         if past else "No method went past a limit it enforces.")
    head = [f"Computed by code {commit}."] if commit else []
    return " ".join(head + lines) + "\n\n" + md(table.drop(columns=["n_deployable"])) + "\n"


def deploy_lines(runs, summary, paired, order) -> list[str]:
    table = deployability_table(runs, summary, order)
    if table.empty:
        return []
    tolerances = ", ".join(f"`{k}` ≤ 1 + {v:g}" for k, v in VERDICT_TOLERANCES.items())
    lines = ["## Deployability", "",
             "A run is deployable when it succeeded (completed, every constraint kept) and its motion stays "
             f"within the robot's limit profile: {tolerances}, where the profile has the limit. The ratios "
             "are the largest over joints and steps of |q̈|/a_max, |jerk|/j_max, |τ|/τ_max and |τ̇|/τ̇_max "
             "(jerk and τ̇ from consecutive commands; τ by RNEA on the logged q, q̇, q̈); `tau_rate_ratio` is "
             "reported but not part of the verdict. Rates over the runs a method accepted, with 95 % Wilson "
             "intervals; 'successes past' counts the successful runs beyond each limit, 'max' is the largest "
             "ratio over the successful runs.", "",
             md(table.drop(columns=["n_deployable"])), ""]
    sub = paired
    if len(sub) and "deploy_a_only" in sub:
        for (family, robot), pairs in sub[sub["deploy_a_only"].notna()].groupby(["family", "robot"], sort=True):
            lines += [f"### Paired comparison of deployable runs: {family} / {robot}", "",
                      "Cell (A, B): seeds on which A's run was deployable and B's was not (McNemar p-values "
                      "in `paired.csv`, `deploy_mcnemar_p`).", "", md(_deploy_pair_matrix(pairs, order)), ""]
    return lines
