"""Ratios between two rows of the bench measured side by side, so a drift of the machine's speed cancels.

The bench times each (method, scenario) once, at its own moment of a run
that lasts minutes. On a shared machine the speed drifts over that time,
and a ratio of two rows timed minutes apart carries the drift: in one
committed run, ``ln``'s closed loop on Table 3 (7 rows) took longer than on
Table 4 (14 rows). A ratio the issues set a target on between two
rows (two scenarios, or a method and another, Pink included) is measured
here in ``rounds``: each round times both sides back to back,
in alternating order, and the ratio is the median of the rounds' ratios.
Each side is timed as in :func:`~redres_studies.bench.timing.time_resolver`
(the whole run's blocks; "loop": a fresh closed loop, "step": a replay of
the inputs of a recording run), with its own scenario, constraint set and
resolver made once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from redres.constraints import ConstraintSet
from redres.errors import RedresError
from redres.resolver import Problem, make_resolver
from redres.simulate import simulate

from .scenarios import SCENARIOS, VARIANTS
from .timing import BenchSettings, _replay_inputs, _time_loop, _time_replay

__all__ = ["Side", "PINK_STEP", "COMPARISONS", "paired_ratios", "ratio_between"]


@dataclass(frozen=True)
class Side:
    """One side of a comparison: ``method`` on ``scenario``, its ``kind`` of timing ("loop" or "step")."""

    method: str
    scenario: str
    kind: str

    @property
    def label(self) -> str:
        return f"{self.method} {self.kind} on {self.scenario}"


#: Pink's step on Table 4: the denominator of every "against Pink" target.
PINK_STEP = Side("pink", "table4", "step")

#: (numerator, denominator) of each ratio the issues set a target on between two bench rows.
COMPARISONS: tuple[tuple[Side, Side], ...] = (
    *((Side(method, "table4", "step"), PINK_STEP)
      for method in ("vjwln", "ln", "hqp", "hqp-constraints-first", "sns", "gpm", "dls")),
    (Side("vjwln", "table4", "loop"), PINK_STEP),
    (Side("ln", "table4", "loop"), PINK_STEP),
    (Side("vjwln", "table4", "loop"), Side("pink", "table4", "loop")),
    (Side("vjwln", "table5", "loop"), Side("vjwln", "table4", "loop")),
    (Side("ln", "table5", "loop"), Side("ln", "table4", "loop")),
    (Side("vjwln", "case3", "loop"), Side("vjwln", "table4", "loop")),
    (Side("ln", "case3", "loop"), Side("ln", "table4", "loop")),
    (Side("vjwln-robust", "table4", "step"), Side("vjwln", "table4", "step")),
    (Side("vjwln", "table4-acc", "step"), Side("vjwln", "table4", "step")),
)


class _Timer:
    """What one side needs, made once: the scenario, its bound constraint set, the resolver and (steps) the inputs."""

    def __init__(self, side: Side, settings: BenchSettings):
        self.side = side
        inst = self.inst = SCENARIOS[side.scenario].build()
        duration = inst.trajectory.duration if inst.duration is None else inst.duration
        W, K = settings.warmup, settings.block_steps
        B = settings.blocks_for(int(round(duration / inst.dt)))
        self.W, self.B, self.K = W, B, K
        self.cs = ConstraintSet(inst.constraints).bind(inst.robot)
        name, params = VARIANTS.get(side.method, (side.method, None))  # e.g. hqp-constraints-first
        self.resolver = make_resolver(name, **(params or {}))
        self.inputs = None
        if side.kind == "step":
            steps = W + B * K
            log = simulate(inst.robot, inst.task, inst.trajectory, self.resolver, inst.q0, constraints=self.cs,
                           dq0=inst.dq0, dt=inst.dt, duration=steps * inst.dt)
            if log.status != "completed":
                raise RedresError(f"the recording run ended early: {log.error}")
            self.inputs = _replay_inputs(inst, self.cs, log.q[:steps], log.dq[:steps], log.t[:steps])

    def median_us(self) -> float:
        """The median µs per step over this side's blocks, timed now."""
        if self.inputs is None:
            return _time_loop(self.resolver, self.inst, self.cs, self.W, self.B, self.K)["median"]
        problem = Problem(self.inst.robot, self.inst.task, self.cs, self.inst.dt)
        return _time_replay(self.resolver, problem, self.inputs, self.W, self.B, self.K)["median"]


def paired_ratios(settings: BenchSettings, rounds: int | None = None,
                  comparisons: tuple[tuple[Side, Side], ...] = COMPARISONS) -> pd.DataFrame:
    """The ratio of each comparison, numerator over denominator, timed side by side in ``rounds`` rounds.

    ``rounds`` defaults to ``settings.paired_rounds``; each side is timed with ``settings``' blocks.

    Returns one row per comparison: ``numerator``, ``denominator`` (labels),
    ``ratio`` (the median of the rounds' ratios), ``ratio_min``,
    ``ratio_max``, ``numerator_us`` and ``denominator_us`` (medians over the
    rounds of each side's median µs per step), ``rounds`` and ``message``
    (why a side could not be timed: its ratio is then NaN). Round i times the
    numerator first when i is even, the denominator first when odd.
    """
    rounds = settings.paired_rounds if rounds is None else rounds
    timers: dict[Side, _Timer | str] = {}
    for pair in comparisons:
        for side in pair:
            if side not in timers:
                try:
                    timers[side] = _Timer(side, settings)
                except Exception as exc:  # unsupported, unavailable or failing: the bench's rows say which
                    timers[side] = f"{side.label}: {type(exc).__name__}: {exc}"
    rows = []
    for num, den in comparisons:
        a, b = timers[num], timers[den]
        times = np.full((rounds, 2), np.nan)
        message = "; ".join(t for t in (a, b) if isinstance(t, str))
        if isinstance(a, _Timer) and isinstance(b, _Timer):
            for i in range(rounds):
                first, second = (a, b) if i % 2 == 0 else (b, a)
                t_first, t_second = first.median_us(), second.median_us()
                times[i] = (t_first, t_second) if i % 2 == 0 else (t_second, t_first)
        ratios = times[:, 0] / times[:, 1]
        rows.append({"numerator": num.label, "denominator": den.label, "ratio": float(np.median(ratios)),
                     "ratio_min": float(np.min(ratios)), "ratio_max": float(np.max(ratios)),
                     "numerator_us": float(np.median(times[:, 0])), "denominator_us": float(np.median(times[:, 1])),
                     "rounds": rounds, "message": message})
    return pd.DataFrame(rows)


def ratio_between(df: pd.DataFrame, paired: pd.DataFrame | None, num: Side, den: Side) -> float:
    """``num / den``: the paired rounds' ratio when ``paired`` measured it, else the ratio of the two rows of ``df``.

    ``df`` holds the bench's rows (``bench.csv``); NaN when a side was not measured.
    """
    if paired is not None and len(paired):
        sel = paired[(paired["numerator"] == num.label) & (paired["denominator"] == den.label)]
        if len(sel) and np.isfinite(sel["ratio"].iloc[0]):
            return float(sel["ratio"].iloc[0])
    column = {"loop": "loop_us_median", "step": "us_per_step_median"}

    def median(side: Side) -> float:
        sel = df[(df["method"] == side.method) & (df["scenario"] == side.scenario) & (df["status"] == "completed")]
        return float(sel[column[side.kind]].iloc[0]) if len(sel) and column[side.kind] in sel else np.nan

    return median(num) / median(den)
