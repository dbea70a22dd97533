"""Replays of a campaign's worst runs (``redres campaign --replay-worst K``), re-run in the client."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .worker import CampaignContext

__all__ = ["write_replays"]


def write_replays(out: Path, runs: pd.DataFrame, ctx: CampaignContext, k: int) -> list[tuple[dict, Path]]:
    """Replays of each method's ``k`` worst runs of this campaign's plan, re-run in this process."""
    from redres.replay import replay_log

    from .report import worst_runs
    from .worker import rerun_log, run_log_path

    written = []
    mine = runs[runs["method"].isin(list(ctx.methods)) & runs["family"].isin(list(ctx.families))]
    for _, under in mine.groupby(["plant", "plant_params"], sort=True):  # each plant's worst runs
        for rec in worst_runs(under, k).to_dict("records"):
            key = (rec["family"], rec["robot"], int(rec["seed"]), rec["method"], rec["plant"], rec["plant_params"])
            log = rerun_log(key, ctx)
            if log is None:
                continue
            name = run_log_path(out, key).stem  # <method>, or <method>@<plant>[-hash]
            path = out / "replays" / name / f"{rec['family']}_{rec['robot']}_{rec['seed']}.html"
            written.append((rec, replay_log(log, path, title=f"{rec['method']}: {key[0]} / {key[1]} / seed {key[2]}")))
    return written
