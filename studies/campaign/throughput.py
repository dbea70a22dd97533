"""Campaign throughput: the same small campaign on 1, 2, … local workers.

:func:`measure_throughput` is meant for ``redres bench``: for each worker
count it starts a local cluster, warms every worker (imports, a scenario
build, a few steps of every method: the compiled kernels' load) so that
start-up is not measured, runs a fixed campaign into a fresh
temporary directory and reports the wall time of the Dask phase, the compute
time spent inside the runs, the scheduling overhead
(the gaps between consecutive tasks of a worker, over the time spent in
runs), the idle fraction ``1 − compute / (wall × workers)`` and the speed-up
over the first count.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from dataclasses import replace

import pandas as pd

from .client import dask_client
from .runner import run_campaign

__all__ = ["measure_throughput"]


def _warm(family: str, methods: Sequence[str]) -> bool:
    """A few steps of every method on seed 0: imports, the scenario's build and the compiled kernels' load."""
    from redres.study import run_method

    from .families import get_family
    from .methods import resolve_methods

    fam = get_family(family)
    for spec in resolve_methods(list(methods)):
        run_method(lambda: replace(fam.build(0)[0], duration=0.02), spec)
    return True


def measure_throughput(workers: Sequence[int] = (1, 2), *, family: str = "case1", seeds: int = 16,
                       methods: Sequence[str] = ("ln", "vjwln"), duration: float = 2.0,
                       batch_size: int | None = None) -> pd.DataFrame:
    """One row per worker count: ``workers``, ``runs``, ``tasks``, ``wall_s``, ``compute_s``,
    ``loop_s`` (the runs' closed loops, their fragility re-runs' included: the simulation itself),
    ``overhead`` (scheduling: the gaps between a worker's tasks over the time in runs),
    ``idle_fraction`` (1 − compute / (wall × workers): adds the last tasks' imbalance),
    ``wall_per_loop`` (wall × workers / loop_s: everything a campaign spends per second of simulation),
    ``runs_per_s``, ``speedup`` (wall time of the first count / this one's).

    The default campaign (16 seeds of ``case1`` × ln, vjwln, 2 s each) takes
    several seconds per worker count on a 2-core machine.
    """
    rows = []
    for k in workers:
        with dask_client(workers=k) as client, tempfile.TemporaryDirectory(prefix="redres-throughput-") as out:
            client.run(_warm, family, list(methods))
            result = run_campaign(out, families=[family], seeds=seeds, methods=list(methods), duration=duration,
                                  client=client, batch_size=batch_size, report=False)
            t = result.timing
            runs = result.runs
            loops = float(runs["loop_s"].sum() + runs["rerun_loop_s"].sum())  # the closed loops' own time
            rows.append({"workers": k, "runs": result.computed, "tasks": t["tasks"], "wall_s": t["wall_s"],
                         "compute_s": t["compute_s"], "loop_s": loops, "overhead": t["overhead"],
                         "idle_fraction": t["idle_fraction"], "wall_per_loop": t["wall_s"] * k / loops,
                         "runs_per_s": result.computed / t["wall_s"]})
    frame = pd.DataFrame(rows)
    frame["speedup"] = frame["wall_s"].iloc[0] / frame["wall_s"]
    return frame
