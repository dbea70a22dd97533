"""Method-neutral inequality constraints in the paper's general form (34).

Each constraint block holds ``size`` scalar constraints

    lower ≤ v = c(q, q̇) + τ(q, t) ≤ upper,                    (34)–(35)

a two-sided box being *one* row with two thresholds (the paper's τ_c; ±inf
for a one-sided constraint). ``v`` is the paper's virtual joint variable.
Along a motion its rate is affine in the joint accelerations,

    v̇ = ∂c/∂q̇ · q̈ + ∂c/∂q · q̇ + τ̇ = A q̈ + k_c + k_t,       (36)–(38)

so every block exposes ``c``, ``A = ∂c/∂q̇`` (the rows of T_c), the product
``k_c = (∂c/∂q) q̇``, ``τ`` and ``τ̇`` (:class:`ConstraintTerms`), the full
``∂c/∂q`` on demand (:meth:`Constraint.dc_dq`), and the *margin*: the signed
distance to violating the constraint the user asked for (for a position limit
handled through Proposition 1, ``q − q_min`` and ``q_max − q``, not the
virtual variable). Each method translates these terms into its own form.

Position constraints ``f(q) ∈ [lower, upper]`` go through Proposition 1 with
gain k: ``c = ḟ = ∇f q̇``, ``τ = k f``, thresholds ``k·lower``, ``k·upper``
(NOTES.md: the paper's "q̇_min" is a typo for q_min).

All blocks are vectorized: a box over n joints is one object.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .errors import InfeasibleStartError, InputError, ShapeError, ThresholdError
from .kinematics import Robot
from .validation import as_vector, check_finite

__all__ = [
    "ConstraintTerms",
    "JointBoxes",
    "Constraint",
    "JointPositionLimits",
    "JointVelocityLimits",
    "SphereConstraint",
    "PositionConstraint",
    "FunctionConstraint",
    "ConstraintSet",
]

#: Step for the finite differences used when a user gives no derivative.
FD_STEP = 1e-6


@dataclass
class ConstraintTerms:
    """What a block contributes at one instant (``r`` rows, ``n`` joints).

    - ``c`` (r,): the constraint function c(q, q̇)
    - ``A`` (r, n): ∂c/∂q̇, the rows of T_c (30)
    - ``kc`` (r,): (∂c/∂q) q̇ (31, corrected in NOTES.md)
    - ``tau`` (r,), ``dtau`` (r,): τ and τ̇ (38)
    """

    c: np.ndarray
    A: np.ndarray
    kc: np.ndarray
    tau: np.ndarray
    dtau: np.ndarray


def _thresholds(lower, upper, size: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    lower = as_vector(-np.inf if lower is None else lower, size, f"{name}: lower", allow_inf=True)
    upper = as_vector(np.inf if upper is None else upper, size, f"{name}: upper", allow_inf=True)
    bad = np.flatnonzero(lower > upper)
    if bad.size:
        i = int(bad[0])
        raise ThresholdError(
            f"{name}: lower threshold {lower[i]} is above upper threshold {upper[i]} "
            f"(row {i}); expected lower <= upper"
        )
    return lower, upper


class Constraint(ABC):
    """A block of ``size`` scalar constraints ``lower ≤ c + τ ≤ upper``.

    Subclasses set ``size``, ``lower``, ``upper`` and implement
    :meth:`evaluate` and :meth:`margin`. ``family`` groups blocks in the
    metrics ("position", "velocity", "task-space", "custom").
    """

    family: str = "custom"
    #: True when ``A`` does not depend on the state (lets methods cache T_c)
    constant_gradient: bool = False

    name: str
    size: int
    lower: np.ndarray
    upper: np.ndarray

    def bind(self, robot: Robot) -> None:
        """Resolve frames or joint names against ``robot`` (called once per run)."""
        self.n = robot.n

    @abstractmethod
    def evaluate(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float) -> ConstraintTerms:
        """Terms at (q, q̇, t); ``robot`` has been updated at (q, q̇)."""

    @abstractmethod
    def margin(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float) -> np.ndarray:
        """Signed distance (size,) to violating the user's constraint (< 0: violated)."""

    def dc_dq(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float) -> np.ndarray:
        """∂c/∂q (size, n), by central differences unless a subclass knows it.

        Slow (2n kinematics updates): for tests and analysis, not control loops.
        Leaves ``robot`` updated at (q, q̇).
        """
        out = np.empty((self.size, q.size))
        for j in range(q.size):
            e = np.zeros(q.size)
            e[j] = FD_STEP
            robot.update(q + e, dq)
            plus = self.evaluate(robot, q + e, dq, t).c.copy()
            robot.update(q - e, dq)
            minus = self.evaluate(robot, q - e, dq, t).c.copy()
            out[:, j] = (plus - minus) / (2 * FD_STEP)
        robot.update(q, dq)
        return out

    def row_names(self) -> list[str]:
        return [f"{self.name}[{i}]" for i in range(self.size)]

    def describe(self) -> dict:
        return {"name": self.name, "type": type(self).__name__, "size": self.size}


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
        self.name = name
        self._lower_raw, self._upper_raw = lower, upper
        self._joints = joints
        if joints is not None:
            self.size = len(joints)
        elif np.ndim(lower) or np.ndim(upper):
            self.size = max(np.size(lower), np.size(upper))
        else:  # two scalars: one box per joint, sized when bound to a robot
            self.size = None
        if self.size is not None:
            self._set_thresholds()

    def _set_thresholds(self) -> None:
        self.bounds = _thresholds(self._lower_raw, self._upper_raw, self.size, self.name)
        self.lower, self.upper = self._scaled_bounds()

    def _scaled_bounds(self):
        return self.bounds

    def bind(self, robot: Robot) -> None:
        super().bind(robot)
        if self.size is None:
            self.size = robot.n
            self._set_thresholds()
        if self._joints is None and self.size != robot.n:
            raise ShapeError(
                f"{self.name}: {self.size} limits given for a robot with {robot.n} joints"
            )
        self.index = _joint_indices(self._joints, robot.n, robot, self.name)
        self.A = np.zeros((self.size, robot.n))
        self.A[np.arange(self.size), self.index] = 1.0
        self._zeros = np.zeros(self.size)
        self._joint_names = [robot.joint_names[i] for i in self.index]

    def row_names(self) -> list[str]:
        names = getattr(self, "_joint_names", None) or [str(i) for i in range(self.size)]
        return [f"{self.name}[{j}]" for j in names]

    def dc_dq(self, robot, q, dq, t):
        return np.zeros((self.size, q.size))

    def describe(self) -> dict:
        lo, hi = self.bounds
        return {**super().describe(), "lower": lo.tolist(), "upper": hi.tolist()}


class JointPositionLimits(_JointBox):
    """``q_min ≤ q ≤ q_max`` through Proposition 1 with gain ``k`` (48).

    Virtual joint ``v = q̇ + k q`` with thresholds ``k q_min``, ``k q_max``:
    ``c = q̇``, ``τ = k q``, ``τ̇ = k q̇``, ``A`` = joint selection, ``k_c = 0``.
    """

    family = "position"

    def __init__(self, q_min, q_max, *, gain: float = 1.0, joints=None, name="position"):
        if not np.isfinite(gain) or gain <= 0:
            raise InputError(f"{name}: Proposition 1 needs a gain k > 0, got {gain}")
        self.gain = float(gain)
        super().__init__(q_min, q_max, joints, name)

    def _scaled_bounds(self):
        return self.gain * self.bounds[0], self.gain * self.bounds[1]

    def evaluate(self, robot, q, dq, t):
        dqs = dq[self.index]
        return ConstraintTerms(dqs, self.A, self._zeros, self.gain * q[self.index], self.gain * dqs)

    def margin(self, robot, q, dq, t):
        qs = q[self.index]
        return np.minimum(qs - self.bounds[0], self.bounds[1] - qs)

    def describe(self):
        return {**super().describe(), "gain": self.gain}


class JointVelocityLimits(_JointBox):
    """``q̇_min ≤ q̇ ≤ q̇_max`` (49): ``c = q̇``, ``τ = 0``, ``k_c = k_t = 0``."""

    family = "velocity"

    def __init__(self, dq_min, dq_max, *, joints=None, name="velocity"):
        super().__init__(dq_min, dq_max, joints, name)

    def evaluate(self, robot, q, dq, t):
        z = self._zeros
        return ConstraintTerms(dq[self.index], self.A, z, z, z)

    def margin(self, robot, q, dq, t):
        dqs = dq[self.index]
        return np.minimum(dqs - self.bounds[0], self.bounds[1] - dqs)


class SphereConstraint(Constraint):
    """A frame's origin stays inside a sphere: ``d(q) = ‖p(q) − centre‖ ≤ radius`` (50).

    Written as ``f = radius − ‖p − centre‖ ≥ 0``, the paper's distance form,
    then through Proposition 1 with gain k. With ``δ = p − centre``, the unit
    direction ``u = δ/‖δ‖``, ``ṗ = J_p q̇`` and the drift ``a₀ = J̇_p q̇``:

    - ``c = ḟ = −uᵀ ṗ``,  ``A = −uᵀ J_p`` (1, n): a unit direction through J_p,
      so the row is as well scaled as a joint box;
    - ``k_c = (∂c/∂q) q̇ = −(‖ṗ‖² − (uᵀṗ)²)/‖δ‖ − uᵀ a₀``;
    - ``τ = k f``, ``τ̇ = k ḟ``; thresholds ``[0, +inf)``.

    The direction is undefined at the centre, and there ``k_c`` grows like
    1/‖δ‖. Within ``center_tolerance`` of the centre (default 2 % of the
    radius, where the margin is at least 98 % of the radius) the constraint
    reports ``c = A = k_c = 0``: it cannot be steered there and needs no
    steering. The squared distance was the alternative: smooth, but its
    gradient −2δᵀJ_p shrinks to zero near the centre, so T_c's row (and
    ‖T_c⁻¹‖ ∝ 1/‖δ‖) degenerates over a whole neighbourhood of the start.
    ``margin`` is ``radius − ‖δ‖`` [m].
    """

    family = "task-space"

    def __init__(self, frame: str, center, radius: float, *, gain: float = 1.0,
                 center_tolerance: float | None = None, name=None):
        if not np.isfinite(radius) or radius <= 0:
            raise InputError(f"sphere radius must be a positive finite number, got {radius}")
        if not np.isfinite(gain) or gain <= 0:
            raise InputError(f"Proposition 1 needs a gain k > 0, got {gain}")
        tol = 0.02 * radius if center_tolerance is None else float(center_tolerance)
        if not (np.isfinite(tol) and 0 < tol < radius):
            raise InputError(f"center_tolerance must be in (0, radius={radius}), got {center_tolerance}")
        self.frame = frame
        self.center = as_vector(center, 3, "sphere centre")
        self.radius = float(radius)
        self.gain = float(gain)
        self.center_tolerance = tol
        self.name = name or f"sphere[{frame}]"
        self.size = 1
        self.lower, self.upper = np.zeros(1), np.full(1, np.inf)

    def bind(self, robot: Robot) -> None:
        super().bind(robot)
        self.frame_id = robot.frame_id(self.frame)
        self._zero_row = np.zeros((1, robot.n))

    def evaluate(self, robot, q, dq, t):
        delta = robot.frame_position(self.frame_id) - self.center
        dist = np.sqrt(delta @ delta)
        tau = np.array([self.gain * (self.radius - dist)])
        if dist < self.center_tolerance:
            zero = np.zeros(1)
            return ConstraintTerms(zero, self._zero_row, zero, tau, zero)
        u = delta / dist
        Jp = robot.frame_jacobian(self.frame_id)[:3]
        A = -(u @ Jp)
        pdot = Jp @ dq
        radial = u @ pdot
        c = -radial
        kc = -(pdot @ pdot - radial * radial) / dist - u @ robot.frame_drift(self.frame_id).linear
        return ConstraintTerms(np.array([c]), A[None, :], np.array([kc]), tau, np.array([self.gain * c]))

    def margin(self, robot, q, dq, t):
        delta = robot.frame_position(self.frame_id) - self.center
        return np.array([self.radius - np.sqrt(delta @ delta)])

    def row_names(self):
        return [self.name]

    def describe(self):
        return {
            **super().describe(),
            "frame": self.frame,
            "center": self.center.tolist(),
            "radius": self.radius,
            "gain": self.gain,
            "center_tolerance": self.center_tolerance,
        }


def _call_vector(fn, args, size, what):
    try:
        value = np.asarray(fn(*args), dtype=float).reshape(-1)
    except Exception as exc:  # a user's callable: report it as ours
        raise InputError(f"{what} raised {type(exc).__name__}: {exc}") from exc
    if value.shape != (size,):
        raise ShapeError(f"{what} must return shape ({size},), got {value.shape}")
    return value


class PositionConstraint(Constraint):
    """User constraint on positions, ``lower ≤ f(q) ≤ upper``, via Proposition 1.

    ``f(q) -> (r,)``; ``gradient(q) -> (r, n)`` (central differences if None).
    ``k_c = (∂∇f/∂q q̇) q̇`` is a directional difference of the gradient.
    The robot is not used: f must be a function of q alone.
    """

    family = "position"

    def __init__(self, f: Callable, lower=None, upper=None, *, size: int, gradient=None,
                 gain: float = 1.0, name: str = "position-function"):
        if not np.isfinite(gain) or gain <= 0:
            raise InputError(f"{name}: Proposition 1 needs a gain k > 0, got {gain}")
        self.f, self.gradient, self.gain, self.name, self.size = f, gradient, float(gain), name, int(size)
        self.bounds = _thresholds(lower, upper, self.size, name)
        self.lower, self.upper = self.gain * self.bounds[0], self.gain * self.bounds[1]

    def value(self, q):
        return _call_vector(self.f, (q,), self.size, f"{self.name}: f(q)")

    def grad(self, q):
        if self.gradient is not None:
            G = np.asarray(self.gradient(q), dtype=float)
            if G.shape != (self.size, q.size):
                raise ShapeError(f"{self.name}: gradient(q) must return shape ({self.size}, {q.size}), got {G.shape}")
            return G
        G = np.empty((self.size, q.size))
        for j in range(q.size):
            e = np.zeros(q.size)
            e[j] = FD_STEP
            G[:, j] = (self.value(q + e) - self.value(q - e)) / (2 * FD_STEP)
        return G

    def evaluate(self, robot, q, dq, t):
        G = self.grad(q)
        c = G @ dq
        h = FD_STEP
        kc = (self.grad(q + h * dq) - self.grad(q - h * dq)) @ dq / (2 * h)
        return ConstraintTerms(c, G, kc, self.gain * self.value(q), self.gain * c)

    def margin(self, robot, q, dq, t):
        f = self.value(q)
        return np.minimum(f - self.bounds[0], self.bounds[1] - f)


class FunctionConstraint(Constraint):
    """The general form (34) from user callables: ``lower ≤ c(q, q̇) + τ(t) ≤ upper``.

    - ``c(q, dq) -> (r,)``; ``dc_ddq(q, dq) -> (r, n)`` and ``dc_dq(q, dq) -> (r, n)``
      by central differences when not given;
    - ``tau(t) -> (r,)`` a time-varying threshold term (zero if None) and
      ``dtau(t)`` its derivative (central difference in t if None).
    ``margin`` is ``v − lower`` / ``upper − v``.
    """

    def __init__(self, c: Callable, lower=None, upper=None, *, size: int, dc_ddq=None,
                 dc_dq=None, tau=None, dtau=None, name: str = "function"):
        self.c_fn, self.dc_ddq_fn, self.dc_dq_fn = c, dc_ddq, dc_dq
        self.tau_fn, self.dtau_fn = tau, dtau
        self.name, self.size = name, int(size)
        self.lower, self.upper = _thresholds(lower, upper, self.size, name)

    def _c(self, q, dq):
        return _call_vector(self.c_fn, (q, dq), self.size, f"{self.name}: c(q, dq)")

    def _jac(self, fn, q, dq, wrt_velocity: bool):
        if fn is not None:
            M = np.asarray(fn(q, dq), dtype=float)
            if M.shape != (self.size, q.size):
                raise ShapeError(f"{self.name}: derivative must return shape ({self.size}, {q.size}), got {M.shape}")
            return M
        M = np.empty((self.size, q.size))
        for j in range(q.size):
            e = np.zeros(q.size)
            e[j] = FD_STEP
            if wrt_velocity:
                M[:, j] = (self._c(q, dq + e) - self._c(q, dq - e)) / (2 * FD_STEP)
            else:
                M[:, j] = (self._c(q + e, dq) - self._c(q - e, dq)) / (2 * FD_STEP)
        return M

    def _tau(self, t):
        if self.tau_fn is None:
            return np.zeros(self.size)
        return _call_vector(self.tau_fn, (t,), self.size, f"{self.name}: tau(t)")

    def _dtau(self, t):
        if self.tau_fn is None:
            return np.zeros(self.size)
        if self.dtau_fn is not None:
            return _call_vector(self.dtau_fn, (t,), self.size, f"{self.name}: dtau(t)")
        return (self._tau(t + FD_STEP) - self._tau(t - FD_STEP)) / (2 * FD_STEP)

    def evaluate(self, robot, q, dq, t):
        A = self._jac(self.dc_ddq_fn, q, dq, True)
        kc = self._jac(self.dc_dq_fn, q, dq, False) @ dq
        return ConstraintTerms(self._c(q, dq), A, kc, self._tau(t), self._dtau(t))

    def dc_dq(self, robot, q, dq, t):
        return self._jac(self.dc_dq_fn, q, dq, False)

    def margin(self, robot, q, dq, t):
        v = self._c(q, dq) + self._tau(t)
        return np.minimum(v - self.lower, self.upper - v)


@dataclass
class JointBoxes:
    """The joint boxes of a constraint set, intersected per joint (n,) arrays.

    ±inf where a joint has no such limit; ``has_position`` / ``has_velocity``
    say which joints have one. For methods that work on joint boxes directly
    (GPM, SNS, Pink) instead of the virtual variables.
    """

    q_lower: np.ndarray
    q_upper: np.ndarray
    dq_lower: np.ndarray
    dq_upper: np.ndarray
    has_position: np.ndarray
    has_velocity: np.ndarray


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class ConstraintSet:
    """The stacked constraints of one scenario, ``r`` rows in all.

    :meth:`evaluate` fills stacked buffers (views, overwritten next call):
    ``c``, ``A`` (r, n), ``kc``, ``tau``, ``dtau``, and ``v = c + τ``;
    ``lower`` and ``upper`` (r,) are the stacked thresholds. All of them are
    read-only views: a resolver cannot change what the next method sees.
    """

    def __init__(self, constraints: Sequence[Constraint] = ()):
        self.blocks = list(constraints)
        for block in self.blocks:
            if not isinstance(block, Constraint):
                raise InputError(f"expected Constraint objects, got {type(block).__name__}")
        names = [b.name for b in self.blocks]
        dup = {x for x in names if names.count(x) > 1}
        if dup:
            raise InputError(f"constraint names must be unique, got {sorted(dup)} twice")
        self.robot: Robot | None = None

    def bind(self, robot: Robot) -> "ConstraintSet":
        self.robot = robot
        for block in self.blocks:
            block.bind(robot)
        self.size = r = sum(b.size for b in self.blocks)
        self.n = n = robot.n
        self.slices = []
        start = 0
        for b in self.blocks:
            self.slices.append(slice(start, start + b.size))
            start += b.size
        self.lower = _read_only(np.concatenate([b.lower for b in self.blocks]) if r else np.zeros(0))
        self.upper = _read_only(np.concatenate([b.upper for b in self.blocks]) if r else np.zeros(0))
        self.constant_gradient = all(b.constant_gradient for b in self.blocks)
        # Every evaluated term lives in one private buffer (one reduction checks them all,
        # see terms_finite); the public c, kc, tau, dtau, v, A are read-only views of it.
        self._terms = np.zeros(r * (5 + n))
        self._c, self._kc, self._tau, self._dtau, self._v = (self._terms[i * r:(i + 1) * r] for i in range(5))
        self._A = self._terms[5 * r:].reshape(r, n)
        self.c, self.kc, self.tau, self.dtau, self.v, self.A = (
            _read_only(a.view()) for a in (self._c, self._kc, self._tau, self._dtau, self._v, self._A))
        self.row_names = [name for b in self.blocks for name in b.row_names()]
        self.row_families = [b.family for b in self.blocks for _ in range(b.size)]
        return self

    def evaluate(self, q: np.ndarray, dq: np.ndarray, t: float) -> "ConstraintSet":
        robot = self.robot
        for block, s in zip(self.blocks, self.slices):
            terms = block.evaluate(robot, q, dq, t)
            self._c[s] = terms.c
            self._A[s] = terms.A
            self._kc[s] = terms.kc
            self._tau[s] = terms.tau
            self._dtau[s] = terms.dtau
        np.add(self._c, self._tau, out=self._v)
        return self

    def terms_finite(self) -> bool:
        """Whether every evaluated term (c, A, kc, τ, τ̇) is finite: one reduction, for loops.

        Huge finite terms (beyond 1e154) may overflow the reduction and report
        False; :meth:`nonfinite_term` then finds nothing.
        """
        return math.isfinite(self._terms @ self._terms)

    def nonfinite_term(self) -> str | None:
        """The first non-finite evaluated term as "term of row (value)", or None."""
        for name in ("c", "A", "kc", "tau", "dtau"):
            values = getattr(self, "_" + name)
            bad = np.argwhere(~np.isfinite(values))
            if bad.size:
                row = int(bad[0][0])
                col = f", column {int(bad[0][1])}" if values.ndim == 2 else ""
                return (f"constraint term {name} of {self.row_names[row]} (block "
                        f"{self.blocks[self._block_of(row)].name!r}{col}) is {values[tuple(bad[0])]}")
        return None

    def _block_of(self, row: int) -> int:
        return next(i for i, s in enumerate(self.slices) if s.start <= row < s.stop)

    def margins(self, q: np.ndarray, dq: np.ndarray, t: float) -> np.ndarray:
        """Signed distance to violation of every row (r,), in the user's units."""
        if not self.blocks:
            return np.zeros(0)
        return np.concatenate([b.margin(self.robot, q, dq, t) for b in self.blocks])

    def check_start(self, q: np.ndarray, dq: np.ndarray, t: float) -> None:
        """Raise :class:`InfeasibleStartError` if the start violates a row.

        Both the user's constraint (its margin) and the virtual variable of
        (34) must be inside: Proposition 1 and Theorem 1 start from there.
        """
        self.robot.update(q, dq)
        margins = self.margins(q, dq, t)
        check_finite(margins, "constraint margins at the start")
        for i in np.flatnonzero(margins < 0):
            raise InfeasibleStartError(
                f"the start violates {self.row_names[i]} by {-margins[i]:.6g} "
                f"(expected the initial state inside every constraint)"
            )
        self.evaluate(q, dq, t)
        for i in np.flatnonzero((self.v < self.lower) | (self.v > self.upper)):
            raise InfeasibleStartError(
                f"the start puts the virtual variable of {self.row_names[i]} at {self.v[i]:.6g}, "
                f"outside [{self.lower[i]:.6g}, {self.upper[i]:.6g}] (34): the initial "
                f"velocity already heads out faster than Proposition 1 allows"
            )

    def joint_boxes(self) -> JointBoxes:
        """Every :class:`JointPositionLimits` and :class:`JointVelocityLimits` block,
        intersected per joint (raw bounds: rad and rad/s, no Proposition-1 gain)."""
        n = self.n
        boxes = JointBoxes(np.full(n, -np.inf), np.full(n, np.inf), np.full(n, -np.inf),
                           np.full(n, np.inf), np.zeros(n, bool), np.zeros(n, bool))
        for block in self.blocks:
            if isinstance(block, JointPositionLimits):
                lo, hi, has = boxes.q_lower, boxes.q_upper, boxes.has_position
            elif isinstance(block, JointVelocityLimits):
                lo, hi, has = boxes.dq_lower, boxes.dq_upper, boxes.has_velocity
            else:
                continue
            np.maximum.at(lo, block.index, block.bounds[0])
            np.minimum.at(hi, block.index, block.bounds[1])
            has[block.index] = True
        for kind, lo, hi in (("position", boxes.q_lower, boxes.q_upper),
                             ("velocity", boxes.dq_lower, boxes.dq_upper)):
            bad = np.flatnonzero(lo > hi)
            if bad.size:
                j = int(bad[0])
                raise ThresholdError(
                    f"the {kind} limits on joint {self.robot.joint_names[j]!r} intersect to the "
                    f"empty box [{lo[j]}, {hi[j]}]"
                )
        return boxes

    def describe(self) -> list[dict]:
        return [b.describe() for b in self.blocks]
