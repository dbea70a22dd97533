"""Cost of one distance row beside the ``vjwln`` step on Table 4, measured in one process.

The issue's speed target: evaluating one :class:`~redres.constraints.DistanceConstraint`
row with 20 candidate pairs (coal's distances, the witness points, the
gradient and the drift) costs at most the ``vjwln`` step on Table 4's
scenario. :func:`distance_row_cost` times both, interleaved (so that a load
on the machine weighs on both alike), and returns their medians and ratio.
"""

from __future__ import annotations

import time

import numpy as np

from redres.collision import Obstacle, add_obstacles, capsule_geometry, link_pairs
from redres.constraints import ConstraintSet, DistanceConstraint
from redres.resolver import Problem, StepInput, make_resolver
from redres.robots import paper_arm

from . import scenarios as paper

__all__ = ["distance_row_cost"]


def _vjwln_step():
    inst = paper.case_one(True)
    robot, task = inst.robot, inst.task
    cs = ConstraintSet(inst.constraints).bind(robot)
    res = make_resolver("vjwln")
    res.reset(Problem(robot, task, cs, inst.dt))
    q, dq = inst.q0 + 0.01, np.full(robot.n, 0.05)
    robot.update(q, dq)
    cs.evaluate(q, dq, 0.1)
    x, J, drift = (np.array(a) for a in task.evaluate())
    s = StepInput(0.1, q, dq, x, J, drift, *inst.trajectory(0.1), cs)
    return lambda: res.step(s)


def _distance_row(pairs: int):
    robot = paper_arm()
    balls = [Obstacle(f"ball{i}", "sphere", (0.05,), (0.475 + 0.1 * i, 0.41, 0.38 - 0.05 * i))
             for i in range(-(-pairs // 4))]
    geometry = add_obstacles(capsule_geometry(robot), balls)
    candidates = link_pairs(geometry, "joint", [b.name for b in balls])[:pairs]
    block = DistanceConstraint(geometry, candidates, 0.03, activation=10.0)  # every pair within activation
    block.bind(robot)
    q, dq = paper.Q0_CASE_I + 0.01, np.full(robot.n, 0.05)
    robot.update(q, dq)
    return lambda: block.evaluate(robot, q, dq, 0.1)


def distance_row_cost(pairs: int = 20, repeat: int = 200, rounds: int = 30) -> dict[str, float]:
    """Median µs of one distance row over ``pairs`` candidate pairs and of the vjwln step on Table 4.

    Returns
    -------
    ``{"distance_row_us", "vjwln_table4_us", "ratio"}`` (ratio: the first over the second).
    """
    fns = {"distance_row_us": _distance_row(pairs), "vjwln_table4_us": _vjwln_step()}
    times: dict[str, list[float]] = {k: [] for k in fns}
    clock = time.perf_counter
    for _ in range(rounds):
        for key, fn in fns.items():
            start = clock()
            for _ in range(repeat):
                fn()
            times[key].append((clock() - start) / repeat * 1e6)
    out = {k: float(np.median(v)) for k, v in times.items()}
    out["ratio"] = out["distance_row_us"] / out["vjwln_table4_us"]
    return out
