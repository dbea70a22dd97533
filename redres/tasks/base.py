"""The :class:`Task` interface: ``x(q)``, ``J(q)``, the drift ``J̇q̇`` and the task's own error.

A task reads the kinematics that :meth:`Robot.update` computed; it never
runs forward kinematics itself. ``evaluate`` returns views into buffers the
task owns, overwritten at the next call.

Conventions shared by every task:

- ``J`` maps q̇ to the task *velocity* (m,), ``J̇q̇`` is its drift at q̈ = 0;
- ``x`` (m,) is a coordinate of the task's value; for a position it is the
  point itself, for an orientation a rotation vector (see
  :mod:`redres.tasks.orientation`), so ``ẋ`` is not always the velocity;
- the trajectory gives ``x_d`` in the same coordinates and ``ẋ_d``, ``ẍ_d``
  in the velocity space of J;
- :meth:`Task.error` is the task-defined error ``e`` (m,): ``x_d − x`` for a
  point, the logarithm of the rotation error for an orientation. The
  simulator passes ``e`` and ``ė = ẋ_d − J q̇`` to the resolvers.
- :attr:`Task.row_kinds` says what each row measures ("position" [m],
  "orientation" [rad], "joint" [rad]), so that metrics can report
  position and orientation errors apart.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..errors import InputError
from ..kinematics import Robot

__all__ = ["Task", "skew", "ROW_KINDS", "moved_frame"]

#: The kinds of task rows and their units.
ROW_KINDS = {"position": "m", "orientation": "rad", "joint": "rad"}


def _frame_name(frame, what: str) -> str:
    if not isinstance(frame, str):
        raise InputError(f"{what} must be a frame name (str), got {frame!r}")
    return frame


def moved_frame(robot, frame: str, what: str) -> int:
    """The Pinocchio id of ``frame``; :class:`InputError` if no joint moves it (e.g. ``universe``).

    A task on such a frame has J ≡ 0: it cannot be tracked, and a resolver
    would either fail in a factorization or command nothing.
    """
    fid = robot.frame_id(frame)
    if robot.model.frames[fid].parentJoint == 0:
        raise InputError(f"{what}: frame {frame!r} is fixed to the world (no joint moves it), so a task on it "
                         "cannot be tracked; expected a frame on a moving link, e.g. the tool frame")
    return fid


def skew(v: np.ndarray) -> np.ndarray:
    """S(v) with S(v) w = v × w."""
    x, y, z = v.tolist()  # Python floats: the 3×3 array is built without numpy scalars
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))


class Task(ABC):
    """An m-dimensional task ``x = fk(q)`` on a :class:`Robot`."""

    #: task dimension m
    dim: int

    def __init__(self, robot: Robot):
        if not isinstance(robot, Robot):
            raise InputError(f"{type(self).__name__} needs a redres Robot, got {type(robot).__name__}")
        self.robot = robot

    @abstractmethod
    def evaluate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x (m,), J (m, n), J̇q̇ (m,))`` at the state of the last ``robot.update``.

        The arrays may be the task's own buffers (or views of Pinocchio's
        data), overwritten by the next ``robot.update`` or ``evaluate``: a
        caller that keeps them across steps copies them (the closed loop does).
        """

    def error(self, x: np.ndarray, x_d: np.ndarray) -> np.ndarray:
        """The task error ``e`` (m,) between the value ``x`` of the last evaluate and ``x_d``.

        Default ``x_d − x`` (a task whose coordinates form a vector space);
        tasks on SO(3) or SE(3) override it. At ``x = x_d`` it is zero and its
        rate along a motion is ``ẋ_d − J q̇`` there.
        """
        return x_d - x

    @property
    def row_kinds(self) -> tuple[str, ...]:
        """What each of the m rows measures (a key of :data:`ROW_KINDS`); default "position"."""
        return ("position",) * self.dim

    @property
    def primary_dim(self) -> int:
        """Rows 0..primary_dim − 1 are the main (highest-priority) task: all of them but in a stack.

        The simulator's divergence bound on ‖e‖ and the tracking metrics read these rows.
        """
        return self.dim

    def value(self, q: np.ndarray) -> np.ndarray:
        """``x(q)`` alone (updates the robot; a convenience outside loops)."""
        self.robot.update(self.robot.as_configuration(q, "q"), np.zeros(self.robot.n))
        return self.evaluate()[0].copy()

    def describe(self) -> dict:
        """The task's type and dimension as plain data (for run records)."""
        return {"task": type(self).__name__, "dim": self.dim}
