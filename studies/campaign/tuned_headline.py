"""The headline of a tuned campaign: does the ranking of the defaults survive tuning?

A tuned campaign (``redres campaign --params``) runs each method ``M`` with
its defaults and as ``M@tuned`` on the same held-out seeds. Both sides are
ranked the way :func:`~.stats.plant_ranking` ranks methods under a plant: by
the rate of kept runs over the runs accepted (families pooled, or one family),
ties broken by the smaller median IAE of the kept runs. The two orders are
compared by Kendall's τ (``scipy.stats.kendalltau``; 1: the same order) and by
each method's move. Only methods present on both sides are ranked.
"""

from __future__ import annotations

import pandas as pd
from scipy.stats import kendalltau

from .cells import fmt
from .stats import plant_ranking
from .tuned import TUNED

__all__ = ["SIDES", "ranking_by_side", "ranking_lines"]

#: The two sides compared: the defaults and the tuned variants.
SIDES = ("default", "tuned")


def _sides(runs: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """``runs`` of the methods with a tuned variant, labelled by side (``plant_label`` reused), and those methods."""
    methods = runs["method"].astype(str)
    tuned = sorted(m.removesuffix(TUNED) for m in methods.unique() if m.endswith(TUNED))
    both = [m for m in tuned if m in set(methods)]
    base = methods.str.removesuffix(TUNED)
    keep = base.isin(both)
    labelled = runs[keep].assign(method=base[keep],
                                 plant_label=methods[keep].map(lambda m: SIDES[m.endswith(TUNED)]))
    return labelled, both


def ranking_by_side(runs: pd.DataFrame, order: list[str]) -> tuple[pd.DataFrame, float]:
    """The ranking table (rank, default, tuned: cells ``method k/m``) and Kendall's τ between the two orders."""
    labelled, both = _sides(runs)
    if not both:
        return pd.DataFrame(), float("nan")
    table = plant_ranking(labelled, list(SIDES), [m for m in order if m in both] or both)
    ranks = {side: [cell.split(" ")[0] for cell in table[side] if cell] for side in SIDES}
    common = [m for m in ranks["default"] if m in ranks["tuned"]]
    if len(common) < 2:
        return table, float("nan")
    tau = kendalltau([ranks["default"].index(m) for m in common], [ranks["tuned"].index(m) for m in common])
    return table, float(tau.statistic)


def ranking_lines(runs: pd.DataFrame, order: list[str]) -> list[str]:
    """The headline's lines: the pooled ranking of both sides, whether it survived, and τ per family."""
    from .cells import md

    table, tau = ranking_by_side(runs, order)
    if table.empty:
        return []
    default = [c.split(" ")[0] for c in table["default"] if c]
    tuned = [c.split(" ")[0] for c in table["tuned"] if c]
    if default == tuned:
        verdict = "The ranking of the defaults survives tuning: the same order on the held-out seeds."
    else:
        moved = [f"`{m}` {default.index(m) + 1} → {tuned.index(m) + 1}" for m in default
                 if m in tuned and default.index(m) != tuned.index(m)]
        verdict = (f"The ranking of the defaults does not survive tuning unchanged (Kendall's τ {fmt(tau)}); "
                   f"{'the first method is the same' if default[:1] == tuned[:1] else 'the first method changes'}"
                   f". Moves (default rank → tuned rank): {', '.join(moved)}.")
    lines = ["Ranking of the methods with their defaults and tuned, on the same held-out seeds (families "
             "pooled; by kept runs over accepted runs, ties by the smaller median IAE; cells `method kept/accepted`):",
             "", md(table), "", verdict, ""]
    per_family = []
    for family, group in runs.groupby("family", sort=True):
        _, t = ranking_by_side(group, order)
        per_family.append(f"`{family}` {fmt(t)}")
    return lines + [f"Kendall's τ between the two orders per family: {', '.join(per_family)}.", ""]
