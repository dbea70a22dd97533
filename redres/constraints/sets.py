"""The stacked constraints of a scenario (:class:`ConstraintSet`) and their joint boxes."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..errors import InfeasibleStartError, InputError, ThresholdError
from ..kinematics import Robot
from ..numerics.loop_terms import joint_box_margins_into, joint_box_terms_into
from ..validation import check_finite
from .base import Constraint, ConstraintKind
from .command import CommandConstraint
from .joints import JointPositionLimits, JointVelocityLimits

__all__ = ["JointBoxes", "PositionRows", "ConstraintSet"]


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


#: The margins the set computes itself for the plain joint boxes (a subclass overriding ``margin`` is asked).
_BOX_MARGINS = (JointPositionLimits.margin, JointVelocityLimits.margin)


def _writes_into(block: Constraint) -> bool:
    """Whether the block's class fills the stacked buffers itself (overrides ``evaluate_into``)."""
    return type(block).evaluate_into is not Constraint.evaluate_into


def _margin_writes_into(block: Constraint) -> bool:
    """Whether the block's class writes its margins into the stacked ones (overrides ``margin_into``)."""
    return type(block).margin_into is not Constraint.margin_into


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


@dataclass
class PositionRows:
    """The position-type rows of a bound constraint set, ``k`` of them (:meth:`ConstraintSet.position_rows`).

    ``rows`` (k,) stacked row indices, ``gain`` (k,) Proposition 1's k [1/s],
    ``lower``/``upper`` (k,) the raw bounds of f (the thresholds with k
    undone), ``names`` the row names, ``constant_gradient`` True when every
    such block has a constant ``A``. After an evaluation, :meth:`f` reads
    ``f = τ/k`` and :meth:`gradient` ``∇f = A`` from the stacked terms (what
    the kinds promise).
    """

    rows: np.ndarray
    gain: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    names: list[str]
    constant_gradient: bool

    @property
    def size(self) -> int:
        """The number of rows, k."""
        return int(self.rows.size)

    def f(self, constraints: ConstraintSet) -> np.ndarray:
        """``f`` (k,) at the set's last evaluation (raw units: rad, m)."""
        return constraints.tau[self.rows] / self.gain

    def gradient(self, constraints: ConstraintSet) -> np.ndarray:
        """``∇f`` (k, n) at the set's last evaluation."""
        return constraints.A[self.rows]


class ConstraintSet:
    """The stacked constraints of one scenario, ``r`` rows in all.

    :meth:`evaluate` fills stacked buffers (views, overwritten next call):
    ``c``, ``A`` (r, n), ``kc``, ``tau``, ``dtau``, and ``v = c + τ``;
    ``lower`` and ``upper`` (r,) are the stacked thresholds. All of them are
    read-only views: a resolver cannot change what the next method sees.

    Limits on the command itself (:class:`~redres.constraints.command.CommandConstraint`:
    acceleration, jerk, torque) have no rows of the form (34): they are kept
    apart in ``command_blocks`` (``blocks`` holds the stacked ones; ``all_blocks`` both).
    """

    def __init__(self, constraints: Sequence[Constraint] = ()):
        if isinstance(constraints, Constraint):
            raise InputError(
                f"expected a list of Constraint objects, got the single constraint "
                f"{constraints.name!r} ({type(constraints).__name__}): wrap it in a list"
            )
        if isinstance(constraints, (str, bytes, dict)) or not isinstance(constraints, Iterable):
            raise InputError(f"expected a list of Constraint objects, got {constraints!r}")
        self.blocks = list(constraints)
        for block in self.blocks:
            if not isinstance(block, Constraint):
                raise InputError(f"expected Constraint objects, got {type(block).__name__}: {block!r}")
        names = [b.name for b in self.blocks]
        dup = {x for x in names if names.count(x) > 1}
        if dup:
            raise InputError(f"constraint names must be unique, got {sorted(dup)} twice")
        self.command_blocks = [b for b in self.blocks if isinstance(b, CommandConstraint)]
        self.blocks = [b for b in self.blocks if not isinstance(b, CommandConstraint)]
        self.robot: Robot | None = None

    @property
    def all_blocks(self) -> list[Constraint]:
        """The stacked blocks, then the limits on the command."""
        return [*self.blocks, *self.command_blocks]

    def bind(self, robot: Robot) -> ConstraintSet:
        """Bind every block to ``robot``, stack thresholds and names, allocate the buffers (once per run)."""
        self.robot = robot
        for block in self.all_blocks:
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
        self._plan_evaluation()
        self._plan_margins()
        return self

    def _plan_evaluation(self) -> None:
        """Split the blocks for :meth:`evaluate` (once per run).

        The blocks whose :meth:`~Constraint.joint_selection` is not None (the
        joint boxes of :mod:`.joints`) are evaluated together: their rows are
        joint selections s, ``c = q̇_s``, ``τ = g q_s`` (q_s read at the joints'
        entries of the configuration, ``q_index``), ``τ̇ = g q̇_s`` with
        g the Proposition-1 gain (0 for a velocity box), ``k_c = 0`` and a
        constant ``A``, so one compiled pass (:func:`~redres.numerics.loop_terms.joint_box_terms_into`)
        fills all their rows.
        Every other block goes through its own ``evaluate``, or, when its class
        overrides :meth:`Constraint.evaluate_into`, writes straight into views
        of the stacked buffers (cut here, once); a block with a constant
        gradient that goes through ``evaluate`` writes its ``A`` at the first
        evaluation only.
        """
        selections = [b.joint_selection() for b in self.blocks]
        boxes = [(sel, s) for sel, s in zip(selections, self.slices, strict=True) if sel is not None]
        self._generic = [(b, s) for b, s, sel in zip(self.blocks, self.slices, selections, strict=True)
                         if sel is None]
        self._into = [(b.evaluate_into, (self._c[s], self._A[s], self._kc[s], self._tau[s], self._dtau[s]))
                      for b, s in self._generic if _writes_into(b)]
        self._generic = [(b, s) for b, s in self._generic if not _writes_into(b)]
        self._a_pending = any(b.constant_gradient for b, _ in self._generic)
        self._box_rows: slice | np.ndarray | None = None
        if not boxes:
            return
        rows = np.concatenate([np.arange(s.start, s.stop) for _, s in boxes])
        self._box_joints = np.concatenate([index for (index, _, _), _ in boxes])  # columns of q̇ (tangent)
        self._box_qjoints = np.concatenate([q_index for (_, q_index, _), _ in boxes])  # entries of q
        self._box_gain = np.concatenate([np.full(s.stop - s.start, float(gain)) for (_, _, gain), s in boxes])
        contiguous = bool(np.all(np.diff(rows) == 1))
        self._box_rows = slice(int(rows[0]), int(rows[-1]) + 1) if contiguous else rows
        if contiguous:  # views of the term buffers, filled in place
            sl = self._box_rows
            self._box_views = (self._c[sl], self._tau[sl], self._dtau[sl])
        for (index, _, _), s in boxes:  # constant terms: written once
            self._A[s] = 0.0
            self._A[np.arange(s.start, s.stop), index] = 1.0
            self._kc[s] = 0.0

    def evaluate(self, q: np.ndarray, dq: np.ndarray, t: float) -> ConstraintSet:
        """Fill the stacked terms at (q, q̇, t); ``robot`` must have been updated there. Returns self."""
        robot = cast(Robot, self.robot)
        rows = self._box_rows
        if rows is not None:  # every joint box at once (see _plan_evaluation)
            if isinstance(rows, slice):  # c = q̇_s, τ = g q_s, τ̇ = g q̇_s in one compiled pass
                joint_box_terms_into(q, dq, self._box_joints, self._box_qjoints, self._box_gain, *self._box_views)
            else:
                c, tau, dtau = (np.empty(rows.size) for _ in range(3))
                joint_box_terms_into(q, dq, self._box_joints, self._box_qjoints, self._box_gain, c, tau, dtau)
                self._c[rows], self._tau[rows], self._dtau[rows] = c, tau, dtau
        write_a = self._a_pending
        for block, s in self._generic:
            terms = block.evaluate(robot, q, dq, t)
            self._c[s] = terms.c
            if write_a or not block.constant_gradient:
                self._A[s] = terms.A
            self._kc[s] = terms.kc
            self._tau[s] = terms.tau
            self._dtau[s] = terms.dtau
        self._a_pending = False
        for evaluate_into, views in self._into:
            evaluate_into(robot, q, dq, t, *views)
        np.add(self._c, self._tau, out=self._v)
        return self

    def terms_finite(self) -> bool:
        """Whether every evaluated term (c, A, kc, τ, τ̇) is finite: one reduction, for loops.

        Huge finite terms (beyond 1e154) may overflow the reduction and report
        False; :meth:`nonfinite_term` then finds nothing.
        """
        return math.isfinite(self._terms.dot(self._terms))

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

    def _plan_margins(self) -> None:
        """Which rows :meth:`margins` computes itself: the plain joint boxes' (one kernel), the others by block."""
        pairs = list(zip(self.blocks, self.slices, strict=True))
        boxes = [(cast("JointPositionLimits | JointVelocityLimits", b), s) for b, s in pairs
                 if type(b).margin in _BOX_MARGINS]
        others = [(b, s) for b, s in pairs if type(b).margin not in _BOX_MARGINS]
        self._margin_into = [(b.margin_into, s) for b, s in others if _margin_writes_into(b)]
        self._margin_blocks = [(b, s) for b, s in others if not _margin_writes_into(b)]
        self._margin_boxes: tuple | None = None
        if not boxes:
            return
        rows = np.concatenate([np.arange(s.start, s.stop) for _, s in boxes])
        contiguous = bool(np.all(np.diff(rows) == 1))
        self._margin_boxes = (
            slice(int(rows[0]), int(rows[-1]) + 1) if contiguous else rows,
            np.concatenate([b.index for b, _ in boxes]), np.concatenate([b.q_index for b, _ in boxes]),
            np.concatenate([np.full(b.size, b.kind is ConstraintKind.JOINT_POSITION) for b, _ in boxes]),
            np.concatenate([b.bounds[0] for b, _ in boxes]).astype(float),
            np.concatenate([b.bounds[1] for b, _ in boxes]).astype(float))

    def margins(self, q: np.ndarray, dq: np.ndarray, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """Signed distance to violation of every row (r,), in the user's units (into ``out`` (r,) if given).

        The plain joint boxes' rows, ``min(x − x_min, x_max − x)`` with x the
        joint's position or velocity, in one compiled pass; every other block
        through its own ``margin``.
        """
        if not self.blocks:
            return np.zeros(0) if out is None else out
        if out is None:
            out = np.empty(self.size)
        boxes = self._margin_boxes
        if boxes is not None:
            rows, joints, q_entries, on_position, lower, upper = boxes
            if isinstance(rows, slice):
                joint_box_margins_into(q, dq, joints, q_entries, on_position, lower, upper, out[rows])
            else:
                values = np.empty(rows.size)
                joint_box_margins_into(q, dq, joints, q_entries, on_position, lower, upper, values)
                out[rows] = values
        robot = cast(Robot, self.robot)
        for block, s in self._margin_blocks:
            out[s] = block.margin(robot, q, dq, t)
        for margin_into, s in self._margin_into:
            margin_into(robot, q, dq, t, out[s])
        return out

    def check_start(self, q: np.ndarray, dq: np.ndarray, t: float) -> None:
        """Raise :class:`InfeasibleStartError` if the start violates a row.

        Both the user's constraint (its margin) and the virtual variable of
        (34) must be inside: Proposition 1 and Theorem 1 start from there.
        """
        cast(Robot, self.robot).update(q, dq)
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
        """The joint boxes of the set, intersected per joint.

        Every block of kind ``JOINT_POSITION`` or ``JOINT_VELOCITY``
        (:class:`~redres.constraints.ConstraintKind`; e.g. the joint boxes of
        :mod:`.joints`) counts, through its ``index`` and raw ``bounds`` (rad
        and rad/s, no Proposition-1 gain).
        """
        n = self.n
        boxes = JointBoxes(np.full(n, -np.inf), np.full(n, np.inf), np.full(n, -np.inf),
                           np.full(n, np.inf), np.zeros(n, bool), np.zeros(n, bool))
        for block in self.blocks:
            if block.kind is ConstraintKind.JOINT_POSITION:
                lo, hi, has = boxes.q_lower, boxes.q_upper, boxes.has_position
            elif block.kind is ConstraintKind.JOINT_VELOCITY:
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
                    f"the {kind} limits on joint {cast(Robot, self.robot).joint_names[j]!r} intersect to the "
                    f"empty box [{lo[j]}, {hi[j]}]"
                )
        return boxes

    def position_rows(self, *, joint_boxes: bool = True) -> PositionRows:
        """The rows of the position-type blocks (``kind.position_type``), in stacking order.

        ``joint_boxes=False`` leaves out the joint position boxes (kind
        ``JOINT_POSITION``), for methods that take those as boxes
        (:meth:`joint_boxes`) and only the other position-type rows here.
        """
        picked = [(b, sl) for b, sl in zip(self.blocks, self.slices, strict=True)
                  if b.kind.position_type and (joint_boxes or not b.kind.joint_box)]
        if not picked:
            return PositionRows(np.zeros(0, int), np.zeros(0), np.zeros(0), np.zeros(0), [], True)
        rows = np.concatenate([np.arange(sl.start, sl.stop) for _, sl in picked])
        gain = np.concatenate([np.full(b.size, b.gain) for b, _ in picked])
        return PositionRows(rows, gain, self.lower[rows] / gain, self.upper[rows] / gain,
                            [name for _, sl in picked for name in self.row_names[sl]],
                            all(b.constant_gradient for b, _ in picked))

    def describe(self) -> list[dict]:
        """One description per block (plain data, for run records)."""
        return [b.describe() for b in self.all_blocks]
