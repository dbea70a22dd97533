"""Viability of joint position limits: a joint can still stop before its limit braking at a_max.

A joint at q moving at q̇ toward its upper limit needs the distance q̇²/(2a)
to stop at the deceleration a; it can stop in time while

    q̇ ≤ √(2a (q_max − q))      and, toward the lower limit,     q̇ ≥ −√(2a (q − q_min)).

These are mixed state constraints c(q, q̇) ≥ 0 of the paper's general form
(34) (Del Prete, "Joint Position and Velocity Bounds in Discrete-Time
Acceleration/Torque Control of Robot Manipulators", IEEE RA-L 3(1), 2018,
calls a state that satisfies them viable). :class:`ViabilityLimits` states
them as 2·s rows, τ = 0:

- row i (upper): ``v = q̇_i − √(2a_i (q_max,i − q_i)) ≤ 0``,
- row s + i (lower): ``v = q̇_i + √(2a_i (q_i − q_min,i)) ≥ 0``,

with ``A = ∂c/∂q̇`` the joint selection and ``k_c = (∂c/∂q) q̇``:
``a_i q̇_i / √(2a_i (q_max,i − q_i))`` for the upper rows and
``a_i q̇_i / √(2a_i (q_i − q_min,i))`` for the lower ones. That derivative is
unbounded at the limit itself (a joint at rest there): the distance under
the square root is floored at :data:`DISTANCE_FLOOR` so the terms stay finite.

Methods that bound q̈ directly (SNS, the hierarchical QP) translate this
kind into the discrete-time box of :func:`redres.command_bounds.viable_box`.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..kinematics import Robot
from .base import Constraint, ConstraintKind, ConstraintTerms, thresholds
from .joints import _check_joints, _joint_indices

__all__ = ["ViabilityLimits", "DISTANCE_FLOOR"]

#: The smallest distance to a limit [rad] under the square roots of the terms (their derivative is 1/√d).
DISTANCE_FLOOR = 1e-12


class ViabilityLimits(Constraint):
    """The braking-distance rows of the joints' position limits (module docstring).

    Parameters
    ----------
    q_min, q_max : scalars or (size,) [rad], finite.
    ddq_max : scalar or (size,) > 0 [rad/s²], the deceleration a joint can brake with.
    joints : indices or names of the limited joints (default: all, in order).
    name : the block's name.
    """

    family = "position"
    kind = ConstraintKind.JOINT_VIABILITY
    constant_gradient = True

    def __init__(self, q_min, q_max, ddq_max, *, joints=None, name="viability"):
        if not isinstance(name, str):
            raise InputError(f"a constraint name must be a string, got {name!r}")
        self.name = name
        self._joints = _check_joints(joints, name)
        self._raw = (q_min, q_max, ddq_max)
        thresholds(q_min, q_max, np.size(q_min) if np.ndim(q_min) else 1, name)  # bad types refused now

    def bind(self, robot: Robot) -> None:
        """Resolve the joints, check the limits (finite positions, a > 0) and build the constant A (2s, n)."""
        super().bind(robot)
        self.index = _joint_indices(self._joints, robot.n, robot, self.name)
        s = self.index.size
        q_min, q_max, a = (np.broadcast_to(np.asarray(v, dtype=float), (s,)).copy() if np.ndim(v) == 0
                           else np.asarray(v, dtype=float) for v in self._raw)
        if q_min.shape != (s,) or q_max.shape != (s,) or a.shape != (s,):
            raise InputError(f"{self.name}: q_min, q_max and ddq_max need one entry per limited joint ({s})")
        self.bounds = thresholds(q_min, q_max, s, self.name)
        if not (np.isfinite(q_min).all() and np.isfinite(q_max).all()):
            raise InputError(f"{self.name}: viability needs finite position limits, got [{q_min}, {q_max}]")
        if not (np.isfinite(a).all() and (a > 0).all()):
            raise InputError(f"{self.name}: ddq_max must be finite and > 0 [rad/s^2], got {a}")
        self.ddq_max = a
        self.size = 2 * s
        self.q_index = robot.q_index[self.index]
        self.lower = np.concatenate([np.full(s, -np.inf), np.zeros(s)])
        self.upper = np.concatenate([np.zeros(s), np.full(s, np.inf)])
        self.A = np.zeros((2 * s, robot.n))
        self.A[np.arange(s), self.index] = 1.0
        self.A[s + np.arange(s), self.index] = 1.0
        self._joint_names = [robot.joint_names[i] for i in self.index]

    def row_names(self) -> list[str]:
        """``name[joint:upper]`` for the first s rows, ``name[joint:lower]`` for the others."""
        names = getattr(self, "_joint_names", [])
        return [f"{self.name}[{j}:upper]" for j in names] + [f"{self.name}[{j}:lower]" for j in names]

    def _speeds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The stopping speeds √(2a d) toward each limit and their distances d (floored): 4 × (s,)."""
        qs = q[self.q_index]
        d_hi = np.maximum(self.bounds[1] - qs, DISTANCE_FLOOR)
        d_lo = np.maximum(qs - self.bounds[0], DISTANCE_FLOOR)
        a2 = 2.0 * self.ddq_max
        return np.sqrt(a2 * d_hi), np.sqrt(a2 * d_lo), d_hi, d_lo

    def evaluate(self, robot, q, dq, t) -> ConstraintTerms:
        """Terms of the module docstring's rows at (q, q̇)."""
        s_hi, s_lo, _, _ = self._speeds(q)
        dqs = dq[self.index]
        c = np.concatenate([dqs - s_hi, dqs + s_lo])
        kc = np.concatenate([self.ddq_max * dqs / s_hi, self.ddq_max * dqs / s_lo])
        zeros = np.zeros(self.size)
        return ConstraintTerms(c, self.A, kc, zeros, zeros)

    def dc_dq(self, robot, q, dq, t) -> np.ndarray:
        """∂c/∂q (2s, n): ``a/√(2a d)`` at each limited joint's column, both halves."""
        s_hi, s_lo, _, _ = self._speeds(q)
        out = np.zeros((self.size, robot.n))
        half = self.index.size
        out[np.arange(half), self.index] = self.ddq_max / s_hi
        out[half + np.arange(half), self.index] = self.ddq_max / s_lo
        return out

    def margin(self, robot, q, dq, t) -> np.ndarray:
        """How much faster each joint could move and still stop in time (2s,) [rad/s]: −v upper, v lower.

        Beyond a limit (d < 0) the stopping speed is 0, so any speed toward it is a violation.
        """
        qs = q[self.q_index]
        a2 = 2.0 * self.ddq_max
        dqs = dq[self.index]
        s_hi = np.sqrt(a2 * np.maximum(self.bounds[1] - qs, 0.0))
        s_lo = np.sqrt(a2 * np.maximum(qs - self.bounds[0], 0.0))
        return np.concatenate([s_hi - dqs, dqs + s_lo])

    def describe(self) -> dict:
        """The base description plus the position limits and the braking accelerations."""
        lo, hi = self.bounds
        return {**super().describe(), "lower": lo.tolist(), "upper": hi.tolist(),
                "ddq_max": self.ddq_max.tolist()}
