"""Desired task trajectories ``t ↦ (x_d, ẋ_d, ẍ_d)``."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .errors import InputError, ShapeError
from .numerics.loop_terms import quintic_circle_into
from .validation import (
    MAX_ROWS,
    as_vector,
    check_callable,
    check_finite,
    positive_integer,
    positive_number,
    real_number,
)

__all__ = ["Trajectory", "QuinticCircle", "CallableTrajectory", "quintic", "AXES_TOLERANCE"]

#: How far from orthonormal the axes of a :class:`QuinticCircle` may be (entries of UᵀU − I).
AXES_TOLERANCE = 1e-9


def quintic(t: float, duration: float) -> tuple[float, float, float]:
    """Quintic timing law s(t) on [0, T]: ``(s, ṡ, s̈)`` at time ``t`` [s].

    ``s = 10τ³ − 15τ⁴ + 6τ⁵`` with ``τ = t/T`` clamped to [0, 1]: zero velocity
    and acceleration at both ends.
    """
    tau = min(max(t / duration, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / duration
    dds = 60 * tau * (1 - 3 * tau + 2 * tau**2) / duration**2
    return s, ds, dds


class Trajectory:
    """A desired trajectory of dimension ``dim`` over ``duration`` seconds."""

    dim: int
    duration: float

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(x_d, ẋ_d, ẍ_d)``, each (dim,), at time ``t`` [s]."""
        raise NotImplementedError

    def describe(self) -> dict:
        """The trajectory's type and duration as plain data (for run records)."""
        return {"trajectory": type(self).__name__, "duration": self.duration}


class QuinticCircle(Trajectory):
    """A full circle of ``radius`` about ``center``, timed by :func:`quintic`.

    The circle lies in the plane spanned by the orthonormal ``axes`` (u, w):
    ``x = center + radius (cos θ u + sin θ w)``, θ from ``start_angle`` through
    ``turns·2π`` (counter-clockwise about u × w for positive turns).

    Raises :class:`~redres.errors.InputError` for a radius or duration that is
    not a positive finite number, a NaN/inf/zero ``turns`` or a NaN/inf
    ``start_angle``, and axes that are not orthonormal (within
    :data:`AXES_TOLERANCE`) or hold NaN.
    """

    def __init__(self, center, radius: float, *, duration: float = 10.0,
                 start_angle: float = np.pi / 2, turns: float = 1.0,
                 axes=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))):
        self.center = as_vector(center, None, "circle centre")
        self.dim = self.center.size
        radius = positive_number(radius, "circle radius")
        duration = positive_number(duration, "circle duration [s]")
        start_angle = real_number(start_angle, "circle start_angle [rad]")
        turns = real_number(turns, "circle turns")
        if turns == 0.0:
            raise InputError("circle turns must be nonzero (a signed number of turns), got 0")
        if isinstance(axes, (str, bytes)) or np.ndim(axes) < 1 or len(axes) != 2:
            raise InputError(f"circle axes must be two vectors (u, w), got {axes!r}")
        self.u = as_vector(axes[0], self.dim, "circle axis u")
        self.w = as_vector(axes[1], self.dim, "circle axis w")
        gram = np.array([[self.u @ self.u, self.u @ self.w], [self.w @ self.u, self.w @ self.w]])
        if not np.allclose(gram, np.eye(2), rtol=0.0, atol=AXES_TOLERANCE):
            raise InputError(
                f"circle axes must be orthonormal (|u| = |w| = 1, u·w = 0 within {AXES_TOLERANCE:g}), "
                f"got |u| = {np.sqrt(gram[0, 0]):.6g}, |w| = {np.sqrt(gram[1, 1]):.6g}, u·w = {gram[0, 1]:.6g}"
            )
        self.radius, self.duration = radius, duration
        self.start_angle, self.turns = start_angle, turns
        self._sweep = 2 * np.pi * self.turns
        self._basis = np.array([self.center, self.u, self.w])  # (3, dim): the rows the kernel reads

    @classmethod
    def through(cls, start, radius: float, **kwargs) -> QuinticCircle:
        """The circle whose point at ``start_angle`` is ``start``."""
        start = as_vector(start, None, "circle start")
        radius = positive_number(radius, "circle radius")
        angle = real_number(kwargs.get("start_angle", np.pi / 2), "circle start_angle [rad]")
        axes = kwargs.get("axes", ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
        if isinstance(axes, (str, bytes)) or np.ndim(axes) < 1 or len(axes) != 2:
            raise InputError(f"circle axes must be two vectors (u, w), got {axes!r}")
        u = as_vector(axes[0], start.size, "circle axis u")
        w = as_vector(axes[1], start.size, "circle axis w")
        offset = radius * (np.cos(angle) * u + np.sin(angle) * w)
        return cls(start - offset, radius, **kwargs)

    def __call__(self, t):
        """``(x_d, ẋ_d, ẍ_d)`` (dim,) on the circle at ``t`` [s] (held at the end point after ``duration``).

        x_d = c + r (cos θ u + sin θ w), ẋ_d = r θ̇ (−sin θ u + cos θ w),
        ẍ_d = r (θ̈ (−sin θ u + cos θ w) − θ̇² (cos θ u + sin θ w)), θ = start_angle + sweep·s(t)
        with :func:`quintic`'s s; one compiled pass
        (:func:`redres.numerics.loop_terms.quintic_circle_into`) into a fresh (3, dim) array.
        """
        out = np.empty((3, self.dim))
        quintic_circle_into(float(t), self.duration, self.start_angle, self._sweep, self.radius, self._basis, out)
        return out[0], out[1], out[2]

    def describe(self):
        """The base description plus centre, radius [m], start angle [rad] and turns."""
        return {
            **super().describe(),
            "center": self.center.tolist(),
            "radius": self.radius,
            "start_angle": self.start_angle,
            "turns": self.turns,
        }


class CallableTrajectory(Trajectory):
    """A user trajectory: ``fn(t) -> (x_d, ẋ_d, ẍ_d)``, each of shape (dim,)."""

    def __init__(self, fn: Callable[[float], tuple], dim: int, duration: float):
        self.fn = check_callable(fn, "trajectory fn")
        self.dim = positive_integer(dim, "trajectory dim", maximum=MAX_ROWS)
        self.duration = positive_number(duration, "trajectory duration [s]")

    def __call__(self, t):
        """The user's ``(x_d, ẋ_d, ẍ_d)`` at ``t`` [s], each checked to be finite with shape (dim,)."""
        try:
            out = self.fn(t)
            parts = tuple(np.asarray(p, dtype=float) for p in out)
        except Exception as exc:
            raise InputError(f"the trajectory callable raised {type(exc).__name__} at t={t}: {exc}") from exc
        if len(parts) != 3:
            raise ShapeError(f"the trajectory must return (x_d, dx_d, ddx_d), got {len(parts)} items")
        for name, p in zip(("x_d", "dx_d", "ddx_d"), parts, strict=True):
            if p.shape != (self.dim,):
                raise ShapeError(f"trajectory {name} at t={t} must have shape ({self.dim},), got {p.shape}")
            check_finite(p, f"trajectory {name} at t={t}")
        return parts
