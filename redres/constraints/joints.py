"""Joint boxes: :class:`JointPositionLimits` (48) and :class:`JointVelocityLimits` (49).

Rows are joint selections, so ``A`` is constant (methods may cache T_c). A box
over n joints is one block of n rows; ``joints`` selects a subset by index or
name. ``bounds`` keeps the raw limits (rad, rad/s); ``lower``/``upper`` are the
thresholds of the virtual variable (scaled by the Proposition-1 gain for
positions).
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np

from ..errors import InputError, ShapeError
from ..kinematics import Robot
from ..validation import array_ndim
from .base import Constraint, ConstraintKind, ConstraintTerms, proposition1_gain, thresholds

__all__ = ["JointPositionLimits", "JointVelocityLimits"]


def _check_joints(joints, owner: str):
    """``joints`` as a list of ints / names (or None), refusing a bare string or number."""
    if joints is None:
        return None
    if isinstance(joints, (str, bytes)) or array_ndim(joints, f"{owner}: joints") != 1 or len(joints) == 0:
        raise InputError(f"{owner}: joints must be a non-empty list of joint indices or names, got {joints!r}")
    out = list(joints)
    for j in out:
        ok = isinstance(j, str) or (isinstance(j, numbers.Integral) and not isinstance(j, (bool, np.bool_)))
        if not ok:
            raise InputError(f"{owner}: joints must be integer indices or joint names, got {j!r}")
    return out


def _joint_indices(joints, n: int, robot: Robot | None, owner: str) -> np.ndarray:
    if joints is None:
        return np.arange(n)
    names = robot.joint_names if robot is not None else []
    out = []
    for j in joints:
        if isinstance(j, str):
            if j not in names:
                raise InputError(f"{owner}: unknown joint {j!r} (available: {names})")
            out.append(names.index(j))
        else:
            if not 0 <= int(j) < n:
                raise InputError(f"{owner}: joint index {j} is outside 0..{n - 1}")
            out.append(int(j))
    return np.array(out, dtype=int)


class _JointBox(Constraint):
    """Shared part of the joint boxes: rows are joint selections (constant A)."""

    constant_gradient = True

    def __init__(self, lower, upper, joints: Sequence[int | str] | None, name: str):
        if not isinstance(name, str):
            raise InputError(f"a constraint name must be a string, got {name!r}")
        self.name = name
        self._lower_raw, self._upper_raw = lower, upper
        self._joints = _check_joints(joints, name)
        if self._joints is not None:
            self.size = len(self._joints)
        elif array_ndim(lower, f"{name}: lower") or array_ndim(upper, f"{name}: upper"):
            self.size = max(np.size(lower), np.size(upper))
        else:  # two scalars: one box per joint, sized when bound to a robot
            self.size = None  # type: ignore[assignment]  # set by bind()
            thresholds(lower, upper, 1, name)  # refuse bad types now, not at bind
        if self.size is not None:
            self._set_thresholds()

    def _set_thresholds(self) -> None:
        self.bounds = thresholds(self._lower_raw, self._upper_raw, self.size, self.name)
        self.lower, self.upper = self._scaled_bounds()

    def _scaled_bounds(self):
        return self.bounds

    def bind(self, robot: Robot) -> None:
        super().bind(robot)
        if hasattr(self, "_unselected"):  # bound before: start from the rows as given
            self.size, self.bounds = self._unselected
            self.lower, self.upper = self._scaled_bounds()
        if self._joints is None and np.ndim(self._lower_raw) == 0 and np.ndim(self._upper_raw) == 0:
            self.size = robot.n  # two scalars: one box per joint
            self._set_thresholds()
        if self._joints is None and self.size != robot.n:
            raise ShapeError(
                f"{self.name}: {self.size} limits given for a robot with {robot.n} joints"
            )
        self.index = _joint_indices(self._joints, robot.n, robot, self.name)
        self._select(robot)
        self.q_index = robot.q_index[self.index]  # where the limited joints' positions are in q
        self.A = np.zeros((self.size, robot.n))
        self.A[np.arange(self.size), self.index] = 1.0
        self._zeros = np.zeros(self.size)
        self._joint_names = [robot.joint_names[i] for i in self.index]

    def _select(self, robot: Robot) -> None:
        """Hook: adjust the rows to ``robot`` (position limits drop continuous joints)."""

    def row_names(self) -> list[str]:
        names = getattr(self, "_joint_names", None) or [str(i) for i in range(self.size)]
        return [f"{self.name}[{j}]" for j in names]

    def dc_dq(self, robot, q, dq, t):
        return np.zeros((self.size, robot.n))

    def describe(self) -> dict:
        lo, hi = self.bounds
        return {**super().describe(), "lower": lo.tolist(), "upper": hi.tolist()}


class JointPositionLimits(_JointBox):
    """``q_min ≤ q ≤ q_max`` through Proposition 1 with gain ``k`` (48).

    Virtual joint ``v = q̇ + k q`` with thresholds ``k q_min``, ``k q_max``:
    ``c = q̇``, ``τ = k q``, ``τ̇ = k q̇``, ``A`` = joint selection, ``k_c = 0``.

    Parameters
    ----------
    q_min, q_max : scalars or (size,) [rad], ±inf for no limit.
    gain : k > 0 [1/s].
    joints : indices or names of the limited joints (default: all, in order).
        A continuous joint has no position limit: selecting one raises
        :class:`~redres.errors.InputError` at bind; with the default, its
        entries must be ±inf and its row is left out.
    name : the block's name (unique within a set).

    Raises
    ------
    InputError, ThresholdError
        For a bad gain, non-numeric or NaN bounds, or q_min > q_max.
    """

    family = "position"
    kind = ConstraintKind.JOINT_POSITION

    def __init__(self, q_min, q_max, *, gain: float = 1.0, joints=None, name="position"):
        self.gain = proposition1_gain(gain, name)
        super().__init__(q_min, q_max, joints, name)

    def _scaled_bounds(self):
        return self.gain * self.bounds[0], self.gain * self.bounds[1]

    def _select(self, robot: Robot) -> None:
        """Leave out continuous joints, which have no position limit.

        Naming one in ``joints`` is an error; over all joints (``joints=None``)
        its row must be unbounded (±inf) and is dropped.
        """
        if not robot.continuous.any():
            return
        names = robot.joint_names
        continuous = robot.continuous[self.index]
        self._unselected = self.size, self.bounds
        lo, hi = self.bounds
        for row in np.flatnonzero(continuous):
            joint = names[self.index[row]]
            if self._joints is not None:
                raise InputError(f"{self.name}: joint {joint!r} is continuous and has no position limit; "
                                 f"expected only joints with limits (continuous: {robot.continuous_joints})")
            if np.isfinite(lo[row]) or np.isfinite(hi[row]):
                raise InputError(f"{self.name}: joint {joint!r} is continuous and has no position limit, got "
                                 f"[{lo[row]}, {hi[row]}]; expected -inf and inf (as robot.position_limits() gives)")
        keep = ~continuous
        self.index, self.size = self.index[keep], int(keep.sum())
        self.bounds = lo[keep], hi[keep]
        self.lower, self.upper = self._scaled_bounds()

    def joint_selection(self):
        """``(index, q_index, k)``: the rows of (48) are a joint selection with gain k."""
        return self.index, self.q_index, self.gain

    def evaluate(self, robot, q, dq, t):
        """Terms of (48) at (q, q̇), s the limited joints: ``c = q̇_s``, ``τ = k q_s``, ``τ̇ = k q̇_s``."""
        dqs = dq[self.index]
        return ConstraintTerms(dqs, self.A, self._zeros, self.gain * q[self.q_index], self.gain * dqs)

    def margin(self, robot, q, dq, t):
        """``q − q_min`` and ``q_max − q`` per limited joint, the smaller (size,) [rad]."""
        qs = q[self.q_index]
        return np.minimum(qs - self.bounds[0], self.bounds[1] - qs)

    def describe(self):
        """The base description plus the Proposition-1 gain k."""
        return {**super().describe(), "gain": self.gain}


class JointVelocityLimits(_JointBox):
    """``q̇_min ≤ q̇ ≤ q̇_max`` (49): ``c = q̇``, ``τ = 0``, ``k_c = k_t = 0``.

    ``dq_min``, ``dq_max``: scalars or (size,) [rad/s]; ``joints`` and ``name``
    as for :class:`JointPositionLimits`.
    """

    family = "velocity"
    kind = ConstraintKind.JOINT_VELOCITY

    def __init__(self, dq_min, dq_max, *, joints=None, name="velocity"):
        super().__init__(dq_min, dq_max, joints, name)

    def joint_selection(self):
        """``(index, q_index, 0)``: the rows of (49) are a joint selection without gain."""
        return self.index, self.q_index, 0.0

    def evaluate(self, robot, q, dq, t):
        """Terms of (49) at q̇, s the limited joints: ``c = q̇_s``, ``τ = τ̇ = k_c = 0``."""
        z = self._zeros
        return ConstraintTerms(dq[self.index], self.A, z, z, z)

    def margin(self, robot, q, dq, t):
        """``q̇ − q̇_min`` and ``q̇_max − q̇`` per limited joint, the smaller (size,) [rad/s]."""
        dqs = dq[self.index]
        return np.minimum(dqs - self.bounds[0], self.bounds[1] - dqs)
