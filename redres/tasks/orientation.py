"""Orientation and full-pose tasks of a frame, with their errors on SO(3) and R³ × SO(3).

Frame convention: LOCAL_WORLD_ALIGNED (Pinocchio's name), i.e. velocities of
the frame's origin expressed in world axes, as :class:`Robot` gives them:

- the angular rows of J map q̇ to the frame's angular velocity ω in world
  axes, J̇q̇ is the frame's classical angular acceleration at q̈ = 0;
- the linear rows (pose task) are those of :class:`FramePositionTask`: the
  velocity of the frame origin in the world, J̇q̇ its classical acceleration.

Why this convention: the linear part is then the derivative of the world
position itself (the pose task's position rows are exactly the position
task's, with an error in metres, comparable with the paper's studies), and
the world-axes rotation error below has ω_d − ω as its rate at zero error.
In the WORLD convention the linear part would be the velocity of the point
at the world origin carried by the frame, and in LOCAL both parts would be
in moving tool axes, so the error of a held target would turn with the tool.

Coordinates and errors
----------------------
An orientation is given by its rotation vector r = log(R) (``pin.log3``), so
``x`` (3,) = r of the current frame rotation, ``x_d`` (3,) that of R_d; ``ẋ_d``
is the desired angular velocity ω_d [rad/s] in world axes and ``ẍ_d`` its
derivative ω̇_d [rad/s²] — *not* the derivatives of r. The task error is

    e = log(R_d Rᵀ)   [rad, world axes]: R_d = exp(e) R,

the rotation that carries the current orientation onto the desired one.
The simulator's ė = ω_d − J q̇ = ω_d − ω is the rate of e at e = 0 (exactly
there, to first order in |e| nearby): the standard second-order CLIK for an
orientation (e.g. Siciliano et al., *Robotics*, Sec. 3.7). The pose task
(m = 6, rows [position; orientation]) uses ``e = [p_d − p; log(R_d Rᵀ)]``, an
error on R³ × SO(3). It does not use the screw error ``log6``: its linear
part is the translation seen through the rotation error (V(θ)⁻¹ applied to a
body-frame offset), not p_d − p in metres, which would mix the position IAE
with the orientation error and break the equality with the position task.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..kinematics import Robot
from .base import Task, _frame_name, moved_frame

__all__ = ["FrameOrientationTask", "FramePoseTask", "rotation_error"]

_log3, _exp3 = pin.log3, pin.exp3


def rotation_error(r: np.ndarray, r_d: np.ndarray) -> np.ndarray:
    """``log(exp(r_d) exp(r)ᵀ)`` (3,) [rad]: the world-axes rotation from r to r_d (rotation vectors)."""
    return _log3(_exp3(r_d) @ _exp3(r).T)


class _OneFrameTask(Task):
    """A task on one frame of the robot, given by name."""

    def __init__(self, robot: Robot, frame: str):
        super().__init__(robot)
        self.frame = _frame_name(frame, f"{type(self).__name__}: frame")
        self.frame_id = moved_frame(robot, frame, type(self).__name__)

    def describe(self) -> dict:
        """The base description plus the frame name."""
        return {**super().describe(), "frame": self.frame}


class FrameOrientationTask(_OneFrameTask):
    """World orientation of a frame (m = 3): x = log(R) [rad], J its angular Jacobian (world axes)."""

    dim = 3

    @property
    def row_kinds(self):
        """What each row measures (see :data:`~redres.tasks.ROW_KINDS`)."""
        return ("orientation",) * 3

    def evaluate(self):
        """``(log R (3,) [rad], J_ω (3, n), J̇_ω q̇ (3,) [rad/s²])`` of the frame, world axes."""
        robot = self.robot
        J = robot.frame_jacobian(self.frame_id)[3:]
        drift = robot.frame_drift(self.frame_id).angular
        return _log3(robot.frame_rotation(self.frame_id)), J, drift

    def error(self, x, x_d):
        """``log(R_d Rᵀ)`` (3,) [rad] from the rotation vectors ``x`` (of R) and ``x_d`` (of R_d)."""
        return rotation_error(x, x_d)


class FramePoseTask(_OneFrameTask):
    """World pose of a frame (m = 6): x = [p (3,) [m]; log R (3,) [rad]], J = [J_p; J_ω] (6, n).

    The rows are those of :class:`~redres.tasks.FramePositionTask` followed by
    those of :class:`FrameOrientationTask` on the same frame.
    """

    dim = 6

    def __init__(self, robot: Robot, frame: str):
        super().__init__(robot, frame)
        self._x = np.zeros(6)
        self._e = np.zeros(6)

    @property
    def row_kinds(self):
        """What each row measures (see :data:`~redres.tasks.ROW_KINDS`)."""
        return ("position",) * 3 + ("orientation",) * 3

    def evaluate(self):
        """``(x (6,), J (6, n), J̇q̇ (6,))``: [linear; angular], world-aligned at the frame origin."""
        robot, fid = self.robot, self.frame_id
        x = self._x
        x[:3] = robot.frame_position(fid)
        x[3:] = _log3(robot.frame_rotation(fid))
        return x, robot.frame_jacobian(fid), robot.frame_drift(fid).vector

    def error(self, x, x_d):
        """``[p_d − p; log(R_d Rᵀ)]`` (6,): metres, then radians (world axes)."""
        e = np.empty(6)
        np.subtract(x_d[:3], x[:3], out=e[:3])
        e[3:] = rotation_error(x[3:], x_d[3:])
        return e
