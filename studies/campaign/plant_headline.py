"""The headline of a campaign under several plants: which conclusions of the first plant survive the others.

The first plant of a campaign (``exact`` in the committed one) is the
reference. Its conclusions are of two kinds, each checked again on the same
seeds under every other plant:

- *kept every run*: a method that completed every run it accepted with
  every constraint kept. The claim holds under another plant when the
  method again keeps every run it accepts there;
- *the lower IAE* (each pair of :data:`~.headline.HEADLINE_PAIRS`, per
  family and robot): over the seeds where both methods succeeded, the
  method that had the lower IAE on more seeds, when the two-sided sign test
  on those wins is below :data:`SIGNIFICANT`. It holds under another plant
  when the same method wins more seeds there with the sign test again below
  :data:`SIGNIFICANT`; a pair with no significant difference under the
  reference is listed as such, and checked for a significant one elsewhere.

Verdicts are on the plant's true state (what a run kept is what the robot
did, not what its sensors said).
"""

from __future__ import annotations

import pandas as pd

from .cells import fmt
from .stats import NOT_JUDGED, mcnemar_exact, outcome

__all__ = ["SIGNIFICANT", "kept_by_plant", "surviving_claims"]

#: The sign-test level below which a paired IAE difference counts as a conclusion.
SIGNIFICANT = 0.05


def _kept(runs: pd.DataFrame) -> tuple[int, int]:
    """(kept, accepted) runs of ``runs``."""
    result = outcome(runs)
    accepted = ~result.isin(NOT_JUDGED)
    return int((accepted & result.eq("success")).sum()), int(accepted.sum())


def kept_by_plant(runs: pd.DataFrame, plants: list[str], order: list[str]) -> pd.DataFrame:
    """Per method (rows, in ``order``) under each plant: ``kept / accepted``, the median IAE of its kept
    runs [m·s] and the median max. violation of its completed runs that violated (in the unit of the
    worst row: rad, rad/s, m, N·m), which tells a lost run's overshoot of a hair from a real excursion
    (``runs`` with a ``plant_label`` column; families pooled)."""
    rows = []
    for method in order:
        mine = runs[runs["method"] == method]
        if mine.empty:
            continue
        row = {"method": f"`{method}`"}
        for plant in plants:
            under = mine[mine["plant_label"] == plant]
            kept, accepted = _kept(under)
            result = outcome(under)
            iae = under.loc[result.eq("success"), "iae"].astype(float)
            worst = under.loc[result.eq("violation"), "max_violation"].astype(float)
            row[f"kept / accepted, {plant}"] = f"{kept} / {accepted}"
            row[f"median IAE, {plant}"] = fmt(float(iae.median()) if len(iae) else float("nan"))
            row[f"violated by (median), {plant}"] = fmt(float(worst.median()) if len(worst) else float("nan"))
        rows.append(row)
    return pd.DataFrame(rows)


def _wins(runs: pd.DataFrame, a: str, b: str) -> tuple[int, int] | None:
    """Seeds where ``a`` / ``b`` had the lower IAE, over the seeds both succeeded; None: one accepted none."""
    result = outcome(runs)
    iae = {}
    for method in (a, b):
        mine = runs["method"] == method
        if not mine.any() or result[mine].isin(NOT_JUDGED).all():
            return None
        iae[method] = runs[mine & result.eq("success")].set_index("seed")["iae"].astype(float)
    both = iae[a].index.intersection(iae[b].index)
    ia, ib = iae[a].loc[both], iae[b].loc[both]
    return int((ia < ib).sum()), int((ib < ia).sum())


def _direction(wins: tuple[int, int] | None, a: str, b: str) -> tuple[str | None, str]:
    """The winner (None: no significant difference, or nothing to pair) and the cell that says so."""
    if wins is None:
        return None, "not accepted"
    p = mcnemar_exact(*wins)
    cell = f"{wins[0]}–{wins[1]} seeds, p {fmt(p)}"
    if p < SIGNIFICANT:
        return (a if wins[0] > wins[1] else b), cell
    return None, cell


def surviving_claims(runs: pd.DataFrame, plants: list[str], order: list[str],
                     pairs: tuple[tuple[str, str], ...]) -> pd.DataFrame:
    """The reference plant's conclusions (module docstring), one row each, and a cell per plant:
    ``holds`` or ``does not hold``, with the counts behind it; ``runs`` with a ``plant_label`` column."""
    reference, others = plants[0], plants[1:]
    rows = []
    for method in order:
        mine = runs[runs["method"] == method]
        kept, accepted = _kept(mine[mine["plant_label"] == reference])
        if accepted == 0 or kept < accepted:
            continue
        row = {"conclusion under " + reference: f"`{method}` keeps every run it accepts",
               reference: f"holds ({kept} / {accepted})"}
        for plant in others:
            k, n = _kept(mine[mine["plant_label"] == plant])
            row[plant] = (f"holds ({k} / {n})" if n and k == n else
                          f"does not hold: {n - k} of {n} lost" if n else "not accepted")
        rows.append(row)
    for a, b in pairs:
        if not {a, b} <= set(runs["method"]):
            continue
        for (family, robot), group in runs.groupby(["family", "robot"], sort=True):
            winner, cell = _direction(_wins(group[group["plant_label"] == reference], a, b), a, b)
            if cell == "not accepted":
                continue
            loser = b if winner == a else a
            claim = (f"`{winner}` has a lower IAE than `{loser}` on most seeds, {family} / {robot}" if winner else
                     f"no significant IAE difference between `{a}` and `{b}`, {family} / {robot}")
            row = {"conclusion under " + reference: claim, reference: f"holds ({cell})"}
            for plant in others:
                found, there = _direction(_wins(group[group["plant_label"] == plant], a, b), a, b)
                row[plant] = there if there == "not accepted" else (
                    f"{'holds' if found == winner else 'does not hold'} ({there})")
            rows.append(row)
    return pd.DataFrame(rows)
