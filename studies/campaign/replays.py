"""Replays of a campaign's worst runs (``redres campaign --replay-worst K``), re-run in the client."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .worker import CampaignContext

__all__ = ["write_replays", "worst_runs"]


def worst_runs(runs: pd.DataFrame, k: int) -> pd.DataFrame:
    """Each method's ``k`` worst runs that made a log: largest max. violation, then largest IAE."""
    ran = runs[runs["n_steps"].fillna(0) > 0].copy()
    ran["_v"] = ran["max_violation"].fillna(-np.inf)
    ran["_i"] = ran["iae"].fillna(-np.inf)
    ran = ran.sort_values(["method", "_v", "_i", "family", "robot", "seed"],
                          ascending=[True, False, False, True, True, True], kind="mergesort")
    return ran.groupby("method", sort=False).head(k).drop(columns=["_v", "_i"])


def write_replays(out: Path, runs: pd.DataFrame, ctx: CampaignContext, k: int) -> list[tuple[dict, Path]]:
    """Replays of each method's ``k`` worst runs of this campaign's plan, re-run in this process."""
    from redres.replay import replay_log

    from .stats import outcome
    from .worker import rerun_log, run_log_path

    written = []
    mine = runs[runs["method"].isin(list(ctx.methods)) & runs["family"].isin(list(ctx.families))]
    for _, under in mine.groupby(["plant", "plant_params"], sort=True):  # each plant's worst runs
        worst = worst_runs(under, k)
        for rec, verdict in zip(worst.to_dict("records"), outcome(worst), strict=True):
            key = (rec["family"], rec["robot"], int(rec["seed"]), rec["method"], rec["plant"], rec["plant_params"])
            log = rerun_log(key, ctx)
            if log is None:
                continue
            name = run_log_path(out, key).stem  # <method>, or <method>@<plant>[-hash]
            path = out / "replays" / name / f"{rec['family']}_{rec['robot']}_{rec['seed']}.html"
            title = f"{key[0]}/{key[1]} · {rec['method']} · seed {key[2]}"  # study · method · seed
            written.append((rec, replay_log(log, path, title=title, verdict=verdict)))
    return written
