"""A stack of tasks: ordered priority levels, each one or several weighted tasks.

A :class:`TaskStack` is itself a :class:`Task` whose rows are those of its
tasks, level after level (level 1, the highest priority, first): ``x``, ``J``,
``J̇q̇`` and the error ``e`` are the tasks' stacked in that order, and
:attr:`TaskStack.levels` says which rows belong to which level and with which
weight. The trajectory of a stack is the tasks' trajectories stacked in the
same order (:class:`redres.pose_trajectories.StackedTrajectory`).

Within a level the tasks are combined by weights: a resolver minimizes
Σ_i w_i ‖J_i q̈ − b_i‖², i.e. it scales task i's rows by √w_i (weights only
matter when the level cannot be met exactly). Between levels the order is
strict for resolvers that declare ``task_stacks = "priority"``, and only a
weighting for those that declare ``"weights"`` (see
:class:`redres.resolver.RedundancyResolver`). A stack with one level and unit
weights is a plain concatenation of tasks, which every resolver accepts.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from .base import Task

__all__ = ["TaskStack", "StackLevel", "check_trajectory_rows"]


@dataclass(frozen=True)
class StackLevel:
    """One priority level: its tasks, their weights (> 0) and its rows of the stack (a slice)."""

    tasks: tuple[Task, ...]
    weights: tuple[float, ...]
    rows: slice


def _weighted(item, where: str) -> tuple[Task, float]:
    if isinstance(item, Task):
        return item, 1.0
    if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], Task):
        w = item[1]
        value = float(w) if isinstance(w, numbers.Real) and not isinstance(w, bool) else math.nan
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"TaskStack: {where}: the weight of {type(item[0]).__name__} must be a positive "
                             f"finite number, got {w!r}")
        return item[0], value
    raise InputError(f"TaskStack: {where} must be a Task or a (Task, weight) pair, got {item!r}")


class TaskStack(Task):
    """Priority levels of tasks on one robot (highest priority first).

    Parameters
    ----------
    levels : a sequence of levels; a level is a :class:`Task`, a
        ``(Task, weight)`` pair, or a sequence of those (several tasks at
        the same priority).

    Raises
    ------
    InputError
        For an empty stack or level, a weight that is not positive and
        finite, a task on another robot than the first task's, a nested
        TaskStack, or an item that is not a task.
    """

    def __init__(self, levels: Sequence):
        if isinstance(levels, (Task, str, bytes)) or not isinstance(levels, Sequence) or len(levels) == 0:
            raise InputError(f"TaskStack needs a non-empty list of levels, got {levels!r}")
        parsed: list[list[tuple[Task, float]]] = []
        for k, level in enumerate(levels):
            where = f"level {k + 1}"
            items: list
            if isinstance(level, Task) or (isinstance(level, tuple) and len(level) == 2
                                           and isinstance(level[0], Task)):
                items = [level]
            elif isinstance(level, Sequence) and not isinstance(level, (str, bytes)) and len(level) > 0:
                items = list(level)
            else:
                raise InputError(f"TaskStack: {where} must be a task or a non-empty list of tasks, got {level!r}")
            parsed.append([_weighted(item, f"{where}, item {i + 1}") for i, item in enumerate(items)])
        robot = parsed[0][0][0].robot
        start = 0
        built: list[StackLevel] = []
        tasks: list[Task] = []
        task_rows: list[slice] = []
        weights: list[float] = []
        for k, items in enumerate(parsed):
            first = start
            for task, w in items:
                if isinstance(task, TaskStack):
                    raise InputError(f"TaskStack: level {k + 1} holds a TaskStack; give its levels instead")
                if task.robot is not robot:
                    raise InputError(f"TaskStack: every task must be on the same Robot; level {k + 1}'s "
                                     f"{type(task).__name__} is on {task.robot.name!r}, the first on {robot.name!r}")
                tasks.append(task)
                task_rows.append(slice(start, start + task.dim))
                weights.extend([w] * task.dim)
                start += task.dim
            built.append(StackLevel(tuple(t for t, _ in items), tuple(w for _, w in items), slice(first, start)))
        super().__init__(robot)
        self.levels: tuple[StackLevel, ...] = tuple(built)
        self.tasks: tuple[Task, ...] = tuple(tasks)
        self.task_rows: tuple[slice, ...] = tuple(task_rows)
        self.dim = start
        self.row_weights = np.array(weights)
        self.row_weights.setflags(write=False)
        #: one level with unit weights: a plain concatenation of tasks
        self.is_flat = len(built) == 1 and bool(np.all(self.row_weights == 1.0))
        self._vector_error = all(type(t).error is Task.error for t in tasks)
        n = robot.n
        self._x, self._J, self._drift, self._e = np.zeros(start), np.zeros((start, n)), np.zeros(start), np.zeros(start)

    @property
    def row_kinds(self):
        """What each row measures (see :data:`~redres.tasks.ROW_KINDS`)."""
        return tuple(kind for task in self.tasks for kind in task.row_kinds)

    @property
    def primary_dim(self) -> int:
        """The rows of level 1."""
        return self.levels[0].rows.stop

    @property
    def row_levels(self) -> tuple[int, ...]:
        """The level (0 = highest priority) of each row."""
        return tuple(k for k, level in enumerate(self.levels) for _ in range(level.rows.stop - level.rows.start))

    def evaluate(self):
        """The tasks' ``(x, J, J̇q̇)`` stacked level after level: (m,), (m, n), (m,)."""
        x, J, drift = self._x, self._J, self._drift
        for task, rows in zip(self.tasks, self.task_rows, strict=True):
            x[rows], J[rows], drift[rows] = task.evaluate()
        return x, J, drift

    def error(self, x, x_d):
        """Each task's own error on its rows (m,)."""
        if self._vector_error:
            return x_d - x
        e = self._e
        for task, rows in zip(self.tasks, self.task_rows, strict=True):
            e[rows] = task.error(x[rows], x_d[rows])
        return e

    def describe(self) -> dict:
        """The stack's levels: each task's description with its weight."""
        return {**super().describe(),
                "levels": [[{**t.describe(), "weight": w} for t, w in zip(lv.tasks, lv.weights, strict=True)]
                           for lv in self.levels]}


def _part_rows(trajectory, start: int = 0) -> tuple[set[int], list[tuple[slice, Any]]]:
    """The row boundaries of a (nested) stacked trajectory and its leaf parts with their rows."""
    from ..pose_trajectories import StackedTrajectory

    if not isinstance(trajectory, StackedTrajectory):
        return {start, start + trajectory.dim}, [(slice(start, start + trajectory.dim), trajectory)]
    cuts, leaves = {start}, []
    for part in trajectory.parts:
        c, lv = _part_rows(part, start)
        cuts |= c
        leaves += lv
        start += part.dim
    return cuts, leaves


def check_trajectory_rows(task: Task, trajectory) -> None:
    """Raise :class:`InputError` when a stacked trajectory's parts do not line up with the task's rows.

    A :class:`~redres.pose_trajectories.StackedTrajectory` feeds its parts to
    the task's rows in order: for a :class:`TaskStack` no part may straddle
    two of its tasks (parts in another order or size than the levels), and
    for any task an orientation part (:class:`~redres.pose_trajectories.HeldOrientation`,
    :class:`~redres.pose_trajectories.SlerpOrientation`) must feed orientation
    rows. Other trajectories are left alone (their dimension is checked by
    the simulator).
    """
    from ..pose_trajectories import HeldOrientation, SlerpOrientation, StackedTrajectory

    if not isinstance(trajectory, StackedTrajectory) or trajectory.dim != task.dim:
        return
    cuts, leaves = _part_rows(trajectory)
    sizes = [lv.dim for _, lv in leaves]
    if isinstance(task, TaskStack):
        for t, rows in zip(task.tasks, task.task_rows, strict=True):
            if rows.start not in cuts or rows.stop not in cuts:
                raise InputError(
                    f"the stacked trajectory's parts (sizes {sizes}) do not line up with the stack's tasks "
                    f"(sizes {[x.dim for x in task.tasks]}, level after level): the rows {rows.start}…"
                    f"{rows.stop - 1} of {type(t).__name__} are fed by parts that straddle another task; "
                    "give the parts in the order and sizes of the tasks")
    kinds = task.row_kinds
    for rows, part in leaves:
        if isinstance(part, (HeldOrientation, SlerpOrientation)) \
                and any(k != "orientation" for k in kinds[rows]):
            raise InputError(
                f"the stacked trajectory's part {type(part).__name__} (an orientation) feeds the task rows "
                f"{rows.start}…{rows.stop - 1}, which measure {sorted(set(kinds[rows]))}; give the parts in "
                "the order of the task's rows")
