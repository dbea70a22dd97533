"""Wall time of whole studies and of the real commands (the full benchmark only)."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import numpy as np
import pandas as pd

from redres.errors import RedresError

from .. import paper

__all__ = ["study_cost", "command_cost", "distance_cost", "DISTANCE_PAIRS"]


def study_cost(progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Wall time of ``run_study`` for every method of table3–table5 (no reports written)."""
    from redres.study import run_study

    rows = []
    for name in ("table3", "table4", "table5"):
        study = paper.STUDIES[name]
        for spec in study.methods:
            start = time.perf_counter()
            try:
                result = run_study(study, [spec.method])
                status = str(result.table["status"].iloc[0])
                n_steps = int(result.table["n_steps"].iloc[0])
            except RedresError as exc:
                status, n_steps = f"error: {exc}", 0
            wall = time.perf_counter() - start
            rows.append({"study": name, "method": spec.method, "status": status, "wall_s": wall,
                         "n_steps": n_steps, "us_per_step": wall / n_steps * 1e6 if n_steps else np.nan})
            if progress:
                progress(f"study cost {name}/{spec.method}: {status} {wall:.1f} s")
    return pd.DataFrame(rows)


def command_cost(progress: Callable[[str], None] | None = None) -> dict[str, float]:
    """Wall time [s] of the real commands, each run as its own process writing into a temporary
    directory: ``redres reproduce --study table3 --method ln vjwln`` and ``redres reproduce``.

    Raises
    ------
    RedresError
        A command exited with a non-zero status (its last error lines quoted).
    """
    out = {}
    for key, args in (("table3 ln+vjwln", ["--study", "table3", "--method", "ln", "vjwln"]),
                      ("all", [])):
        with tempfile.TemporaryDirectory() as tmp:
            command = [sys.executable, "-m", "redres.cli", "reproduce", *args, "--out", tmp]
            start = time.perf_counter()
            done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            out[key] = time.perf_counter() - start
        if done.returncode != 0:
            tail = " | ".join(done.stderr.strip().splitlines()[-3:])
            raise RedresError(f"`{' '.join(command[1:])}` exited with status {done.returncode}: {tail}")
        if progress:
            progress(f"redres reproduce {' '.join(args)}: {out[key]:.1f} s")
    return out


#: Candidate pairs of the distance-row measurement (:func:`distance_cost`).
DISTANCE_PAIRS = (5, 20, 40)


def distance_cost(pairs: tuple[int, ...] = DISTANCE_PAIRS) -> pd.DataFrame:
    """One distance row (Case III's collision avoidance) beside the vjwln step on Table 4, per pair count.

    :func:`redres_studies.paper.distance_cost.distance_row_cost` for each count of
    candidate pairs: one row per count with ``pairs``, ``distance_row_us``,
    ``vjwln_table4_us`` (medians, interleaved) and their ``ratio``.
    """
    from ..paper.distance_cost import distance_row_cost

    return pd.DataFrame([{"pairs": p, **distance_row_cost(pairs=p)} for p in pairs])
