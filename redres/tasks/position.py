"""Position tasks: a frame's world position and one frame's position relative to another.

Both are vector-valued: their error is ``x_d − x`` (the base class's) in metres.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import Robot
from .base import Task, _frame_name, skew

__all__ = ["FramePositionTask", "RelativePositionTask"]


def _cross(a: list[float], b: list[float]) -> list[float]:
    """The cross product a × b of two 3-vectors given as lists of floats."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


class FramePositionTask(Task):
    """World position of a frame: ``x = p(q)`` (m = 3), ``J`` its linear Jacobian."""

    dim = 3

    def __init__(self, robot: Robot, frame: str):
        super().__init__(robot)
        self.frame = _frame_name(frame, "FramePositionTask: frame")
        self.frame_id = robot.frame_id(frame)

    def evaluate(self):
        """``(p (3,) [m], J_p (3, n), J̇_p q̇ (3,) [m/s²])`` of the frame, world-aligned."""
        robot = self.robot
        J = robot.frame_jacobian(self.frame_id)[:3]
        drift = robot.frame_drift(self.frame_id).linear
        return robot.frame_position(self.frame_id), J, drift

    def describe(self) -> dict:
        """The base description plus the frame name."""
        return {**super().describe(), "frame": self.frame}


class RelativePositionTask(Task):
    """Position of frame B relative to frame A, expressed in A: ``p = R_Aᵀ (p_B − p_A)``.

    Expressed in A's frame, as the paper's Case II needs (its relative start
    ``[0, −0.5, 0]`` holds in A's frame, not in the world frame). With
    ``d = p_B − p_A`` and ω_A the angular velocity of A:

    - ``J = R_Aᵀ (J_pB − J_pA + S(d) J_ωA)``
    - ``J̇q̇ = R_Aᵀ (d̈₀ − α₀ × d − 2 ω × ḋ + ω × (ω × d))`` with the drift
      accelerations ``d̈₀ = a_B − a_A`` and ``α₀`` of A at q̈ = 0.

    For the dual arm (A's joints first) the columns of ``J`` are
    ``R_Aᵀ[−J_pA + S(d) J_ωA, J_pB]``.
    """

    dim = 3

    def __init__(self, robot: Robot, frame_a: str, frame_b: str):
        super().__init__(robot)
        self.frame_a = _frame_name(frame_a, "RelativePositionTask: frame_a")
        self.frame_b = _frame_name(frame_b, "RelativePositionTask: frame_b")
        self.id_a = robot.frame_id(frame_a)
        self.id_b = robot.frame_id(frame_b)

    def evaluate(self):
        """``(x (3,) [m], J (3, n), J̇q̇ (3,) [m/s²])`` of B relative to A, in A's frame."""
        robot = self.robot
        placement_a = robot.data.oMf[self.id_a]  # (Robot.frame_rotation / frame_position in one read)
        R = placement_a.rotation
        d = robot.frame_position(self.id_b) - placement_a.translation
        Ja = robot.frame_jacobian(self.id_a)
        Jb = robot.frame_jacobian(self.id_b)
        Sd = skew(d)
        x = R.T @ d
        J = R.T @ (Jb[:3] - Ja[:3] + Sd @ Ja[3:])
        va, vb = robot.frame_velocity(self.id_a), robot.frame_velocity(self.id_b)
        aa, ab = robot.frame_drift(self.id_a), robot.frame_drift(self.id_b)
        # −α₀ × d = d × α₀;  −2ω × ḋ + ω × (ω × d) = −ω × (2ḋ − ω × d): 3-vector
        # arithmetic on Python floats (a dozen numpy calls on 3-vectors cost more)
        w, alpha, dl = va.angular.tolist(), aa.angular.tolist(), d.tolist()
        ddot, acc = (vb.linear - va.linear).tolist(), (ab.linear - aa.linear).tolist()
        wd = _cross(w, dl)
        turn = _cross(w, [2.0 * ddot[i] - wd[i] for i in range(3)])
        spin = _cross(dl, alpha)
        drift = R.T @ np.array([acc[i] + spin[i] - turn[i] for i in range(3)])
        return x, J, drift

    def describe(self) -> dict:
        """The base description plus the two frame names."""
        return {**super().describe(), "frame_a": self.frame_a, "frame_b": self.frame_b}
