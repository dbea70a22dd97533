"""The committed campaigns are what the current code computes: their first seeds re-run here give the
committed verdicts and IAE.

For every committed campaign whose stamp ``redres freshness`` finds fresh (a stale one is listed as such
in the README, with the code it comes from), the first :data:`SEEDS_PER_FAMILY` seeds of each of its
(family, robot) pairs are run again, every method of the campaign, on this machine. Each re-run must
give the committed verdict (runs the campaign marked fragile excepted: their verdict hangs on round-off)
and an IAE within :data:`IAE_RTOL` of the committed one. A campaign across plants re-runs its seeds under
each of its plants (the plant and its parameters from the rows); a tuned campaign, its methods and their
tuned variants from its own copy of the tune (``tuning/params.json``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from redres_studies.campaign import run_campaign
from redres_studies.campaign.stats import outcome
from redres_studies.freshness import check_freshness

ROOT = Path(__file__).resolve().parents[1]
REPORTS = ROOT / "reports"
SEEDS_PER_FAMILY = 3
IAE_RTOL = 0.05  # relative; the IAE is a sum over thousands of steps: 5 % absorbs BLAS and back-end round-off
IAE_ATOL = 1e-9  # [m·s] two runs that both track to round-off
KEY = ["family", "robot", "seed", "method"]


def _fresh_campaigns() -> list[Path]:
    results, _ = check_freshness(REPORTS, ROOT)
    return sorted(r.stamp.parent for r in results
                  if r.kind == "campaign" and r.fresh and (r.stamp.parent / "runs.parquet").exists())


def disagreements(committed: pd.DataFrame, rerun: pd.DataFrame) -> list[str]:
    """Runs of ``rerun`` whose verdict or IAE differ from ``committed``'s (same KEY, and the same plant
    when the rows name one), one line each."""
    key = KEY + [c for c in ("plant", "plant_params") if c in committed and c in rerun]
    both = committed.assign(outcome=outcome(committed)).merge(
        rerun.assign(outcome=outcome(rerun)), on=key, how="right", suffixes=("_committed", "_rerun"))
    lines = []
    for _, row in both.iterrows():
        where = f"{row['family']}/{row['robot']} seed {row['seed']} {row['method']}" + (
            f" under {row['plant']}" if "plant" in key and row["plant"] != "exact" else "")
        if pd.isna(row["outcome_committed"]):
            lines.append(f"{where}: not in the committed rows")
            continue
        fragile = str(row.get("fragile_committed", False)) == "True"  # a bool, numpy bool or missing
        if row["outcome_committed"] != row["outcome_rerun"] and not fragile:
            lines.append(f"{where}: verdict {row['outcome_rerun']!r}, committed {row['outcome_committed']!r}")
        a, b = float(row["iae_committed"]), float(row["iae_rerun"])
        if np.isnan(a) != np.isnan(b) or not (np.isnan(a) or np.isclose(b, a, rtol=IAE_RTOL, atol=IAE_ATOL)):
            lines.append(f"{where}: IAE {b:.6g} m·s, committed {a:.6g}")
    return lines


def _committed_runs(campaign: Path) -> tuple[pd.DataFrame, dict]:
    runs = pd.read_parquet(campaign / "runs.parquet")
    settings = json.loads((campaign / "campaign.json").read_text(encoding="utf-8"))
    return runs, settings


@pytest.mark.parametrize("campaign", _fresh_campaigns(), ids=lambda p: p.name)
def test_the_first_seeds_of_a_committed_campaign_give_its_verdicts(campaign, tmp_path):
    runs, settings = _committed_runs(campaign)
    seeds = sorted(runs["seed"].unique())[:SEEDS_PER_FAMILY]
    robots = sorted(set(runs["robot"]) - {"paper-arm", "paper-dual-arm"}) or None
    tune = campaign / "tuning" / "params.json"
    params = tune if runs["method"].str.endswith("@tuned").any() else None
    methods = [m for m in settings["method_order"] if m in set(runs["method"]) and not m.endswith("@tuned")]
    plants = None
    if "plant" in runs:
        pairs = runs[["plant", "plant_params"]].drop_duplicates().itertuples(index=False)
        plants = [p if params_text in ("", "{}") else f"{p}:{params_text}" for p, params_text in pairs]
    rerun = run_campaign(tmp_path / campaign.name, families=sorted(runs["family"].unique()), robots=robots,
                         seeds=seeds, methods=methods, workers=2, report=False, plants=plants, params=params).runs
    committed = runs[runs["seed"].isin(seeds)]
    assert len(rerun) == len(committed), "the re-run planned other runs than the committed campaign holds"
    assert not disagreements(committed, rerun), "\n".join(disagreements(committed, rerun))


def test_disagreements_name_a_changed_verdict_and_a_changed_iae():
    committed = pd.DataFrame({"family": ["case1"] * 3, "robot": ["paper-arm"] * 3, "seed": [0, 1, 2],
                              "method": ["ln"] * 3, "status": ["completed"] * 3, "satisfied": [True, True, False],
                              "iae": [1e-3, 2e-3, np.nan], "fragile": [False, False, False]})
    assert disagreements(committed, committed.copy()) == []
    rerun = committed.copy()
    rerun.loc[0, "iae"] = 1.06e-3  # 6 % more
    rerun.loc[1, "satisfied"] = False
    found = disagreements(committed, rerun)
    assert len(found) == 2 and "seed 0 ln: IAE" in found[0] and "seed 1 ln: verdict 'violation'" in found[1]
    rerun.loc[0, "iae"] = 1.04e-3  # within 5 %
    committed.loc[1, "fragile"] = True  # a fragile run's verdict may flip
    assert disagreements(committed, rerun) == []
