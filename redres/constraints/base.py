"""The constraint interface: :class:`Constraint`, its terms, thresholds and gains.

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
virtual variable).

Position constraints ``f(q) ∈ [lower, upper]`` go through Proposition 1 with
gain k > 0 (:func:`proposition1_gain`): ``c = ḟ = ∇f q̇``, ``τ = k f``,
thresholds ``k·lower`` and ``k·upper``. (Proposition 1 as printed bounds the
virtual variable by a "q̇_min"; it is the position bound q_min scaled by k,
which is what makes ``f`` stay in its range.)

What a block *is*, for the methods that cannot take the general form, is its
:class:`ConstraintKind` (``Constraint.kind``); methods translate by kind, never
by class, so a new block of a known kind works in every method that handles
that kind.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import InputError, ThresholdError
from ..kinematics import Robot
from ..validation import as_vector, positive_number
from .fd import central_jacobian, tangent_jacobian

__all__ = ["ConstraintKind", "ConstraintTerms", "Constraint", "thresholds", "proposition1_gain"]


@dataclass(frozen=True)
class ConstraintKind:
    """What a block declares it is; each kind promises the attributes methods read.

    Kinds are open: a new kind is ``ConstraintKind("my-kind")`` (its ``value``
    names it; ``position_type`` / ``joint_box`` say whether it also promises
    what those families promise). A resolver expresses only the kinds it
    lists in ``RedundancyResolver.constraint_kinds``, so a block of a new
    kind is refused by name by every method until one declares it. The
    built-in kinds (:meth:`builtin`):

    - ``JOINT_POSITION``: a box on joint positions ``q_s ∈ bounds``. Promises
      ``index`` (size,) joint indices and raw ``bounds`` (rad), and is also
      position-type (``f = q_s``, with everything ``POSITION`` promises).
    - ``JOINT_VELOCITY``: a box on joint velocities ``q̇_s ∈ bounds``. Promises
      ``index`` and raw ``bounds`` (rad/s); ``τ = 0``.
    - ``POSITION``: a function of the configuration ``f(q) ∈ bounds`` through
      Proposition 1 with gain ``gain``: after :meth:`Constraint.evaluate`,
      ``A = ∇f`` (size, n), ``τ = k f`` and thresholds ``k·bounds`` (``bounds``:
      the raw (lower, upper), ±inf for a missing side), so that
      ``f = τ/k`` and ``∇f = A`` can be read from the stacked terms. (A block
      whose f also depends on t, e.g. a moving obstacle, puts ``∂f/∂t`` into
      ``c``, never into τ.)
    - ``GENERAL``: anything of the form (34), only for methods that take it whole.

    Kinds beyond the four of the form (34) that methods take whole (not in
    :meth:`builtin`, so a method expresses them only when it says so):

    - ``JOINT_VIABILITY``: a joint can still stop before its position limit
      braking at its acceleration limit (:mod:`.viability`): of the form (34),
      promises ``index``, raw position ``bounds`` and ``ddq_max``.
    - ``JOINT_ACCELERATION``, ``JOINT_JERK``, ``JOINT_TORQUE``: limits on the
      command itself, not of the form (34) (:mod:`.command`); promise
      ``index`` and symmetric raw ``bounds``.
    """

    value: str
    #: True for the kinds that are a function f(q) through Proposition 1
    position_type: bool = False
    #: True for the boxes on joint positions or velocities
    joint_box: bool = False

    JOINT_POSITION: ClassVar[ConstraintKind]
    JOINT_VELOCITY: ClassVar[ConstraintKind]
    POSITION: ClassVar[ConstraintKind]
    GENERAL: ClassVar[ConstraintKind]
    JOINT_VIABILITY: ClassVar[ConstraintKind]
    JOINT_ACCELERATION: ClassVar[ConstraintKind]
    JOINT_JERK: ClassVar[ConstraintKind]
    JOINT_TORQUE: ClassVar[ConstraintKind]

    def __post_init__(self):
        if not (isinstance(self.value, str) and self.value):
            raise InputError(f"a constraint kind needs a non-empty name, got {self.value!r}")

    @property
    def name(self) -> str:
        """The kind's name as a constant (``"JOINT_POSITION"``)."""
        return self.value.upper().replace("-", "_")

    @classmethod
    def builtin(cls) -> tuple[ConstraintKind, ...]:
        """The kinds redres ships, in order."""
        return (cls.JOINT_POSITION, cls.JOINT_VELOCITY, cls.POSITION, cls.GENERAL)

    @classmethod
    def command(cls) -> tuple[ConstraintKind, ...]:
        """The kinds of the limits on the command itself (:mod:`redres.constraints.command`)."""
        return (cls.JOINT_ACCELERATION, cls.JOINT_JERK, cls.JOINT_TORQUE)

    def __str__(self) -> str:
        return self.value


ConstraintKind.JOINT_POSITION = ConstraintKind("joint-position", position_type=True, joint_box=True)
ConstraintKind.JOINT_VELOCITY = ConstraintKind("joint-velocity", joint_box=True)
ConstraintKind.POSITION = ConstraintKind("position", position_type=True)
ConstraintKind.GENERAL = ConstraintKind("general")
ConstraintKind.JOINT_VIABILITY = ConstraintKind("joint-viability")
ConstraintKind.JOINT_ACCELERATION = ConstraintKind("joint-acceleration")
ConstraintKind.JOINT_JERK = ConstraintKind("joint-jerk")
ConstraintKind.JOINT_TORQUE = ConstraintKind("joint-torque")


@dataclass
class ConstraintTerms:
    """What a block contributes at one instant (``r`` rows, ``n`` joints).

    - ``c`` (r,): the constraint function c(q, q̇)
    - ``A`` (r, n): ∂c/∂q̇, the rows of T_c (30)
    - ``kc`` (r,): (∂c/∂q) q̇ (31; printed there with the roles of the two
      gradients swapped: it is the q-gradient that multiplies q̇)
    - ``tau`` (r,), ``dtau`` (r,): τ and τ̇ (38)
    """

    c: np.ndarray
    A: np.ndarray
    kc: np.ndarray
    tau: np.ndarray
    dtau: np.ndarray


def thresholds(lower, upper, size: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` as (size,) vectors, ±inf allowed (None: no threshold).

    Raises
    ------
    ThresholdError
        When a lower threshold is above its upper one.
    InputError
        For non-numeric values, NaN or a wrong size.
    """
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


def proposition1_gain(gain, name: str) -> float:
    """The gain k of Proposition 1 as a float: a finite number > 0 [1/s].

    Raises
    ------
    InputError
        For str, None, bool, NaN, inf or k <= 0.
    """
    return positive_number(gain, f"{name}: Proposition 1 needs a gain k > 0 [1/s]; gain")


class Constraint(ABC):
    """A block of ``size`` scalar constraints ``lower ≤ c + τ ≤ upper``.

    Subclasses set ``size``, ``lower``, ``upper`` and implement
    :meth:`evaluate` and :meth:`margin`. ``family`` groups blocks in the
    metrics ("position", "velocity", "task-space", "custom").
    """

    family: str = "custom"
    #: What the block is (see :class:`ConstraintKind`); the general form by default
    kind: ConstraintKind = ConstraintKind.GENERAL
    #: True when ``A`` does not depend on the state (lets methods cache T_c)
    constant_gradient: bool = False

    name: str
    size: int
    lower: np.ndarray
    upper: np.ndarray
    # promised by the kinds that have them (see ConstraintKind); not set on GENERAL blocks
    index: np.ndarray  # (size,) joint indices of a joint box
    bounds: tuple[np.ndarray, np.ndarray]  # raw (lower, upper) of a box or position-type block
    gain: float  # Proposition 1's k [1/s] of a position-type block

    def bind(self, robot: Robot) -> None:
        """Resolve frames or joint names against ``robot`` (called once per run)."""
        self.n = robot.n

    @abstractmethod
    def evaluate(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float) -> ConstraintTerms:
        """Terms at (q, q̇, t); ``robot`` has been updated at (q, q̇)."""

    def evaluate_into(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float, c: np.ndarray,
                      A: np.ndarray, kc: np.ndarray, tau: np.ndarray, dtau: np.ndarray) -> None:
        """:meth:`evaluate`'s terms written into the given views: c, kc, tau, dtau (size,), A (size, n).

        What :class:`ConstraintSet` calls when a subclass overrides it (a block
        that can fill the stacked buffers without building its own arrays);
        this default copies from :meth:`evaluate`.
        """
        terms = self.evaluate(robot, q, dq, t)
        c[:], A[:], kc[:], tau[:], dtau[:] = terms.c, terms.A, terms.kc, terms.tau, terms.dtau

    @abstractmethod
    def margin(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float) -> np.ndarray:
        """Signed distance (size,) to violating the user's constraint (< 0: violated)."""

    def margin_into(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float, out: np.ndarray) -> None:
        """:meth:`margin` written into ``out`` (size,), a view of the stacked margins.

        What :class:`ConstraintSet` calls when a subclass overrides it (a block
        whose margin needs no array of its own); this default copies from :meth:`margin`.
        """
        out[:] = self.margin(robot, q, dq, t)

    def dc_dq(self, robot: Robot, q: np.ndarray, dq: np.ndarray, t: float) -> np.ndarray:
        """∂c/∂q (size, n), by central differences unless a subclass knows it.

        Slow (2n kinematics updates): for tests and analysis, not control loops.
        Leaves ``robot`` updated at (q, q̇).
        """

        def c_at(x):
            robot.update(x, dq)
            return self.evaluate(robot, x, dq, t).c.copy()

        out = central_jacobian(c_at, q, self.size) if robot.vector_space else \
            tangent_jacobian(c_at, q, self.size, robot)
        robot.update(q, dq)
        return out

    def joint_selection(self) -> tuple[np.ndarray, np.ndarray, float] | None:
        """``(index, q_index, g)`` when the rows are a plain joint selection, else None (default).

        A block returning this promises, after :meth:`bind`, ``c = q̇[index]``,
        ``τ = g q[q_index]``, ``τ̇ = g q̇[index]``, ``k_c = 0`` and a constant
        selection ``A``; :class:`ConstraintSet` then evaluates all such rows at
        once, without calling :meth:`evaluate`. A subclass that changes those
        terms must return None.
        """
        return None

    def drawing(self) -> list[dict]:
        """The shapes this block puts in a scene (replays, figures); none by default.

        Each shape is a plain dict (JSON-able): ``type``, ``name`` and
        ``frame`` (the robot frame the shape constrains, whose path a figure
        draws against it, or None for a shape in the world only), then, in
        the world frame [m], for ``"sphere"`` its ``center`` (3,) and
        ``radius``, for ``"plane"`` a ``point`` (3,) and its ``normal`` (3,).
        A replay draws both types; a type it does not know is left out.
        """
        return []

    def row_names(self) -> list[str]:
        """One name per row, ``name[i]``."""
        return [f"{self.name}[{i}]" for i in range(self.size)]

    def describe(self) -> dict:
        """The block's settings as plain data (for run records)."""
        return {"name": self.name, "type": type(self).__name__, "kind": str(self.kind), "size": self.size}
