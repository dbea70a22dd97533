"""Where a closed-loop step spends its time: each part timed separately, cProfile inside ``step``."""

from __future__ import annotations

import cProfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from redres.constraints import ConstraintSet
from redres.loop import LoopObserver, run_loop
from redres.resolver import Command, Problem, StepInput, make_resolver
from redres.study import ScenarioInstance

from .. import paper
from .kernels import kernel_costs
from .timing import frozen_input

__all__ = ["PART_NAMES", "loop_parts", "profile_vjwln"]

PART_NAMES = ("kinematics (Robot.update)", "task map", "trajectory", "constraint evaluation", "resolver step")


class _PartRecorder(LoopObserver):
    """Keeps the loop's resolver time per sample, moves the part timers to the next row and
    records a frozen copy of every input the resolver saw (for replaying under cProfile)."""

    def __init__(self, times: np.ndarray, row: list[int]):
        self.times, self.row = times, row
        self.inputs: list[StepInput] = []

    def on_step(self, k: int, command: Command, wall: float) -> None:
        self.times[k, 4] = wall
        self.row[0] = k + 1

    def on_sample(self, k: int, s: StepInput) -> None:
        if k < self.times.shape[0] - 1:
            self.inputs.append(frozen_input(s))


def _timed(fn: Callable, times: np.ndarray, row: list[int], col: int) -> Callable:
    clock = time.perf_counter

    def timed(*args):
        start = clock()
        out = fn(*args)
        times[row[0], col] = clock() - start
        return out

    return timed


def loop_parts(inst: ScenarioInstance, method: str,
               steps: int) -> tuple[dict[str, float], list[StepInput], Problem]:
    """Median µs of each part of a closed-loop step of ``method`` on ``inst``, timed separately.

    The loop is :func:`redres.loop.run_loop`; this run's own robot, task,
    trajectory and constraint set get timing wrappers (a clock read before and
    after each call, about a µs per part), the resolver is timed by the loop.
    Also returns the (frozen) inputs the resolver saw and the problem, for replaying.
    """
    robot, task, dt = inst.robot, inst.task, inst.dt
    cs = ConstraintSet(inst.constraints).bind(robot)
    resolver = make_resolver(method)
    times = np.zeros((steps + 1, len(PART_NAMES)))
    row = [0]
    robot.update = _timed(robot.update, times, row, 0)  # type: ignore[method-assign]
    task.evaluate = _timed(task.evaluate, times, row, 1)  # type: ignore[method-assign]
    trajectory = _timed(inst.trajectory, times, row, 2)
    cs.evaluate = _timed(cs.evaluate, times, row, 3)  # type: ignore[method-assign]
    recorder = _PartRecorder(times, row)
    run_loop(robot, task, trajectory, resolver, cs, robot.as_configuration(inst.q0, "q0"), np.zeros(robot.n), dt, steps,
             observers=(recorder,))
    warm = min(50, steps // 5)
    parts = dict(zip(PART_NAMES, np.median(times[warm:steps], axis=0) * 1e6, strict=True))
    return parts, recorder.inputs, Problem(robot, task, cs, dt)


def profile_vjwln(steps: int) -> dict:
    """Where a closed-loop step of ``vjwln`` on Table 4's scenario spends its time.

    Returns ``parts`` (median µs of each part of the loop, timed separately
    each step; ``parts_table5`` the same on Table 5's dual arm),
    ``categories`` (cProfile shares inside ``step``), ``top`` (the heaviest
    functions by own time) and ``kernels`` (single numpy calls at these sizes).
    """
    inst = paper.case_one(True)
    parts, inputs, problem = loop_parts(inst, "vjwln", steps)
    parts5 = loop_parts(paper.case_two(), "vjwln", steps)[0]
    robot, task = inst.robot, inst.task
    cs = problem.constraints
    resolver = make_resolver("vjwln")
    resolver.reset(problem)
    profiler = cProfile.Profile()
    profiler.enable()
    for s in inputs:
        resolver.step(s)
    profiler.create_stats()  # disables it; per function: (primitive calls, calls, own time, cumulative, callers)
    total = 0.0
    cats = {"compiled kernels (redres.numerics.kernels, numba; their LAPACK calls included)": 0.0,
            "LAPACK (redres.numerics.lapack, numpy.linalg)": 0.0, "other numpy (ufuncs, concatenate, einsum...)": 0.0,
            "vjwln.py lines (Python and inline operators @ * + on arrays)": 0.0,
            "other Python (redres helpers, builtins)": 0.0}
    top = []
    for (filename, line, func), (_cc, nc, tt, _ct, _callers) in profiler.stats.items():
        total += tt
        label = f"{Path(filename).name}:{line}({func})" if filename != "~" else func
        top.append((tt, nc, label))
        if filename.endswith("kernels.py") or "numba" in filename:
            cats["compiled kernels (redres.numerics.kernels, numba; their LAPACK calls included)"] += tt
        elif "linalg" in filename or filename.endswith("lapack.py") or \
                func.startswith("<built-in method numpy.linalg") or ("_umath_linalg" in func):
            cats["LAPACK (redres.numerics.lapack, numpy.linalg)"] += tt
        elif "numpy" in filename or "numpy" in func or func.startswith("<method") and "ndarray" in func or \
                func in ("<built-in method numpy.core._multiarray_umath.implement_array_function>",):
            cats["other numpy (ufuncs, concatenate, einsum...)"] += tt
        elif filename.endswith("vjwln.py"):
            cats["vjwln.py lines (Python and inline operators @ * + on arrays)"] += tt
        else:
            cats["other Python (redres helpers, builtins)"] += tt
    top.sort(reverse=True)
    per_step = total / len(inputs) * 1e6
    return {
        "kernels": kernel_costs(robot.n, task.dim),
        "parts": parts,
        "parts_table5": parts5,
        "categories": {k: (v / total if total else np.nan) for k, v in cats.items()},
        "profiled_us_per_step": per_step,
        "top": [(label, nc / len(inputs), tt / len(inputs) * 1e6) for tt, nc, label in top[:12]],
        "n_dof": robot.n, "n_constraints": cs.size, "steps": steps,
    }
