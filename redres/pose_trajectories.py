"""Reference trajectories for orientations, poses and task stacks.

An orientation reference gives, at time t, ``x_d`` = the rotation vector
log(R_d) (3,) [rad], ``ẋ_d`` = ω_d (3,) [rad/s] and ``ẍ_d`` = ω̇_d (3,)
[rad/s²], angular velocity and acceleration in world axes (the coordinates
of :class:`~redres.tasks.FrameOrientationTask`). A pose reference stacks a
position reference (3,) and an orientation reference (3,), the rows of
:class:`~redres.tasks.FramePoseTask`.

- :class:`HeldOrientation`: R_d constant (ω_d = ω̇_d = 0);
- :class:`SlerpOrientation`: from R_0 to R_1 along the shortest geodesic,
  ``R_d(t) = exp(s(t) a) R_0`` with a = log(R_1 R_0ᵀ) (world axes) and the
  quintic timing s(t) of :func:`~redres.trajectories.quintic`; then
  ``ω_d = ṡ a`` and ``ω̇_d = s̈ a`` exactly (a fixed axis);
- :class:`StackedTrajectory`: trajectories stacked row-wise (a pose, or a
  :class:`~redres.tasks.TaskStack`); :func:`pose_trajectory` builds the pose one;
- :class:`HeldTrajectory`: any constant reference (a posture held).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .errors import InputError
from .trajectories import Trajectory, quintic
from .validation import as_vector, positive_number

__all__ = ["HeldOrientation", "SlerpOrientation", "HeldTrajectory", "StackedTrajectory", "pose_trajectory",
           "as_rotation"]

#: How far from a rotation (entries of RᵀR − I, and det R − 1) an orientation may be.
ROTATION_TOLERANCE = 1e-9


def as_rotation(value, what: str) -> np.ndarray:
    """A rotation matrix (3, 3) from a matrix or a rotation vector (3,); refused if not a rotation."""
    try:
        arr = np.asarray(value, dtype=float) if not isinstance(value, (str, bytes)) else None
    except (TypeError, ValueError):  # an object, a ragged list: no array of numbers
        arr = None
    if arr is not None and arr.shape == (3,):
        arr = pin.exp3(as_vector(arr, 3, what))
    if arr is None or arr.shape != (3, 3) or not np.isfinite(arr).all():
        raise InputError(f"{what} must be a rotation matrix (3, 3) or a rotation vector (3,), got {value!r}")
    if not (np.allclose(arr.T @ arr, np.eye(3), rtol=0.0, atol=ROTATION_TOLERANCE)
            and abs(np.linalg.det(arr) - 1.0) <= ROTATION_TOLERANCE):
        raise InputError(f"{what} is not a rotation (RᵀR = I and det R = 1 within {ROTATION_TOLERANCE:g}): "
                         f"{arr.tolist()}")
    return arr


class HeldTrajectory(Trajectory):
    """A constant reference ``x_d`` (dim,) with zero rates, over ``duration`` [s]."""

    def __init__(self, x_d, *, duration: float = 10.0):
        self.x_d = as_vector(x_d, None, "held reference x_d")
        self.x_d.setflags(write=False)
        self.dim = self.x_d.size
        self.duration = positive_number(duration, "held reference duration [s]")
        self._zero = np.zeros(self.dim)
        self._zero.setflags(write=False)

    def __call__(self, t):
        """``(x_d, 0, 0)`` at every t (read-only arrays)."""
        return self.x_d, self._zero, self._zero

    def describe(self):
        """The base description plus the held value."""
        return {**super().describe(), "x_d": self.x_d.tolist()}


class HeldOrientation(HeldTrajectory):
    """The orientation ``rotation`` (a matrix or a rotation vector) held: x_d = log(R_d), ω_d = 0."""

    def __init__(self, rotation, *, duration: float = 10.0):
        super().__init__(pin.log3(as_rotation(rotation, "held orientation")), duration=duration)


class SlerpOrientation(Trajectory):
    """From ``start`` to ``end`` (matrices or rotation vectors) along the geodesic, quintic timing.

    ``R_d(t) = exp(s(t) a) R_0``, a = log(R_1 R_0ᵀ), held at R_1 after ``duration``.
    """

    dim = 3

    def __init__(self, start, end, *, duration: float = 10.0):
        self.start = as_rotation(start, "slerp start orientation")
        self.end = as_rotation(end, "slerp end orientation")
        self.duration = positive_number(duration, "slerp duration [s]")
        self.axis = pin.log3(self.end @ self.start.T)  # a (3,) [rad], world axes

    def __call__(self, t):
        """``(log R_d, ω_d, ω̇_d)`` (3,) each at ``t`` [s]."""
        s, ds, dds = quintic(t, self.duration)
        a = self.axis
        return pin.log3(pin.exp3(s * a) @ self.start), ds * a, dds * a

    def describe(self):
        """The base description plus both orientations (rotation vectors)."""
        return {**super().describe(), "start": pin.log3(self.start).tolist(), "end": pin.log3(self.end).tolist()}


class StackedTrajectory(Trajectory):
    """Several trajectories stacked row-wise, in the order of the task rows they feed.

    The duration is the longest part's (a shorter one is held at its end,
    as every redres trajectory is after its duration).
    """

    def __init__(self, parts: Sequence[Trajectory]):
        if isinstance(parts, Trajectory) or not isinstance(parts, Sequence) or len(parts) == 0:
            raise InputError(f"StackedTrajectory needs a non-empty list of trajectories, got {parts!r}")
        for i, part in enumerate(parts):
            if not isinstance(part, Trajectory):
                raise InputError(f"StackedTrajectory: part {i + 1} must be a redres Trajectory, got {part!r}")
        self.parts = tuple(parts)
        self.dim = sum(p.dim for p in parts)
        self.duration = max(p.duration for p in parts)
        self._rows, start = [], 0
        for p in parts:
            self._rows.append(slice(start, start + p.dim))
            start += p.dim

    def __call__(self, t):
        """The parts' ``(x_d, ẋ_d, ẍ_d)`` stacked, each (dim,) (fresh arrays)."""
        out = np.empty((3, self.dim))
        for part, rows in zip(self.parts, self._rows, strict=True):
            x, dx, ddx = part(t)
            out[0, rows], out[1, rows], out[2, rows] = x, dx, ddx
        return out[0], out[1], out[2]

    def describe(self):
        """The base description plus each part's."""
        return {**super().describe(), "parts": [p.describe() for p in self.parts]}


def pose_trajectory(position: Trajectory, orientation: Trajectory) -> StackedTrajectory:
    """The reference of a :class:`~redres.tasks.FramePoseTask`: a position (3) then an orientation (3)."""
    for what, part in (("position", position), ("orientation", orientation)):
        if not isinstance(part, Trajectory) or part.dim != 3:
            raise InputError(f"pose_trajectory: the {what} part must be a Trajectory of dimension 3, got {part!r}")
    return StackedTrajectory([position, orientation])
