"""The command limits of a problem as one box on q̈ and the torque rows: what methods enforce.

A method that enforces the datasheet's limits on its command (the kinds of
:mod:`redres.constraints.command` and :mod:`redres.constraints.viability`)
builds :class:`CommandBounds` once per run (:meth:`CommandBounds.of`) and
asks it each step for

- :meth:`~CommandBounds.box`: ``lower ≤ q̈ ≤ upper`` (n,) [rad/s²], the
  tightest of the joints' position, velocity, viability, acceleration and
  jerk limits for the exact discrete plant (:func:`viable_box`);
- :meth:`~CommandBounds.torque_rows`: ``τ_lo − h ≤ M_s q̈ ≤ τ_hi − h``;
- or both enforced on a command computed without them
  (:meth:`~CommandBounds.project`: the nearest admissible q̈).

The box (Del Prete, IEEE RA-L 3(1), 2018, for the exact plant
q⁺ = q + dt q̇ + ½dt² q̈, q̇⁺ = q̇ + dt q̈): per joint, with a the acceleration
limit,

- position: ``q⁺ ∈ [q_min, q_max]``: ``q̈ ≤ 2(q_max − q − dt q̇)/dt²`` (and below);
- velocity: ``q̇⁺ ∈ [q̇_min, q̇_max]``: ``q̈ ≤ (q̇_max − q̇)/dt``;
- viability of the next state, ``q̇⁺ ≤ √(2a(q_max − q⁺))`` when q̇⁺ ≥ 0: a
  quadratic in q̈ whose larger root is
  ``−q̇/dt − a/2 + √(a²dt² − 4a dt q̇ + 8a(q_max − q))/(2dt)``; any q̈ that
  stops the joint (q̇⁺ ≤ 0) is viable on that side too, so the bound is the
  larger of that root and −q̇/dt (the root only, when the square root is
  not real);
- acceleration ``|q̈| ≤ a`` and jerk ``|q̈ − q̈_prev| ≤ j dt``.

With exact integration a constant deceleration a keeps √(2a(q_max − q)) − q̇
at the same value over a period, so from a viable state braking at a stays
viable and its path, sampled or not, never passes q_max: every viable state
has an admissible command (tested by brute force). With a jerk limit the
deceleration ramps in over 2a/j at most, travelling about |q̇|·2a/j + a(2a/j)²
further: the viability term uses limits moved in by that distance
(:func:`jerk_margin`). Between samples a decelerating joint may peak inside a
period by less than a·dt²/8; that is not bounded here.

Priority when the limits conflict (a state that is not viable, say): the
robot's own limits, acceleration and jerk, win; the state bounds are
clipped into them (``conflicts`` counts those joints).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers

from .constraints import ConstraintKind, ConstraintSet
from .constraints.command import JointTorqueLimits
from .kinematics import Robot
from .numerics.command_box import viable_box_into

__all__ = ["viable_box", "jerk_margin", "CommandBounds", "Projection"]


def _upper_bound(q, dq, q_hi, q_viable, dq_hi, a, dt):
    """The upper side of :func:`viable_box` (n,), without acceleration and jerk (viability up to ``q_viable``)."""
    with np.errstate(invalid="ignore", over="ignore"):
        pos = 2.0 * (q_hi - q - dt * dq) / dt**2
        vel = (dq_hi - dq) / dt
        disc = a * a * dt * dt - 4.0 * a * dt * dq + 8.0 * a * (q_viable - q)
        root = -dq / dt - 0.5 * a + np.sqrt(np.maximum(disc, 0.0)) / (2.0 * dt)
        via = np.where(disc >= 0.0, np.maximum(root, -dq / dt), -dq / dt)
        via = np.where(np.isfinite(a) & np.isfinite(q_viable), via, np.inf)
    return np.minimum(np.minimum(pos, vel), via)


def jerk_margin(dq: np.ndarray, ddq_max: np.ndarray, jerk_max: np.ndarray) -> np.ndarray:
    """How much further a joint goes while a jerk-limited deceleration ramps in (n,) [rad].

    The ramp from +a to −a lasts T = 2a/j; meanwhile the joint travels less
    than |q̇| T + a T². Zero where there is no jerk (or acceleration) limit.
    """
    limited = np.isfinite(jerk_max) & np.isfinite(ddq_max)
    with np.errstate(invalid="ignore"):
        ramp = np.where(limited, 2.0 * ddq_max / jerk_max, 0.0)
        return np.abs(dq) * ramp + np.where(limited, ddq_max * ramp * ramp, 0.0)


def viable_box(q, dq, q_lo, q_hi, dq_lo, dq_hi, ddq_max, dt, *, ddq_prev=None, jerk_max=None):
    """``(lower, upper, conflicts)``: the box on q̈ (n,) of the module docstring.

    Parameters
    ----------
    q, dq : (n,) joint positions [rad] and velocities [rad/s].
    q_lo, q_hi, dq_lo, dq_hi : (n,) position and velocity limits, ±inf where none.
    ddq_max : (n,) acceleration limits a > 0 [rad/s²], inf where none (no viability term then).
    dt : the control period [s].
    ddq_prev : (n,) the previous command, or None (no jerk bound: the first step).
    jerk_max : (n,) jerk limits [rad/s³], inf or None where none.

    ``conflicts`` (n,) bool: the joints whose state bounds did not fit the
    acceleration and jerk limits and were clipped into them.
    """
    n = q.shape[0]
    jerk_max = np.full(n, np.inf) if jerk_max is None else jerk_max
    shift = jerk_margin(dq, ddq_max, jerk_max) if ddq_prev is not None else np.zeros(n)
    hi = _upper_bound(q, dq, q_hi, q_hi - shift, dq_hi, ddq_max, dt)
    lo = -_upper_bound(-q, -dq, -q_lo, -(q_lo + shift), -dq_lo, ddq_max, dt)
    crossed = lo > hi  # a state that is not viable: keep the bound of the side the joint heads for
    if crossed.any():
        keep = np.where(dq >= 0.0, hi, lo)
        lo = np.where(crossed, keep, lo)
        hi = np.where(crossed, keep, hi)
    a_lo, a_hi = -ddq_max, ddq_max.copy()
    if ddq_prev is not None:
        a_lo = np.maximum(a_lo, ddq_prev - jerk_max * dt)
        a_hi = np.minimum(a_hi, ddq_prev + jerk_max * dt)
    conflicts = crossed | (lo > a_hi) | (hi < a_lo)
    return np.minimum(np.maximum(lo, a_lo), a_hi), np.minimum(np.maximum(hi, a_lo), a_hi), conflicts


@dataclass
class Projection:
    """What :meth:`CommandBounds.project` did: the change ‖Δq̈‖ [rad/s²], conflicts, and whether the QP failed."""

    change: float
    conflicts: int
    infeasible: bool


class CommandBounds:
    """The command limits of one bound problem (:meth:`of`); per-step state: the previous command.

    Attributes (n,): ``q_lower``/``q_upper``, ``dq_lower``/``dq_upper`` (the
    joint boxes, rad, rad/s), ``ddq_max`` [rad/s²] (the acceleration blocks',
    else the viability blocks'; inf where none), ``jerk_max`` [rad/s³] (inf
    where none); ``torque`` the torque blocks.
    """

    def __init__(self, constraints: ConstraintSet, robot: Robot, dt: float):
        n = robot.n
        boxes = constraints.joint_boxes()
        self.robot, self.dt, self.n = robot, float(dt), n
        self.q_lower, self.q_upper = boxes.q_lower, boxes.q_upper
        self.dq_lower, self.dq_upper = boxes.dq_lower, boxes.dq_upper
        self.ddq_max = np.full(n, np.inf)
        self.jerk_max = np.full(n, np.inf)
        self.torque: list[JointTorqueLimits] = []
        for block in constraints.command_blocks:
            if block.kind is ConstraintKind.JOINT_ACCELERATION:
                np.minimum.at(self.ddq_max, block.index, block.bounds[1])
            elif block.kind is ConstraintKind.JOINT_JERK:
                np.minimum.at(self.jerk_max, block.index, block.bounds[1])
            elif isinstance(block, JointTorqueLimits):
                self.torque.append(block)
        for viability in constraints.blocks:  # viability without an acceleration block: brake at its a
            if viability.kind is ConstraintKind.JOINT_VIABILITY:
                free = np.isinf(self.ddq_max[viability.index])
                self.ddq_max[viability.index[free]] = viability.ddq_max[free]  # type: ignore[attr-defined]
        self._positions = None if robot.vector_space else robot.joint_positions
        self.previous: np.ndarray | None = None
        self._zeros = np.zeros(n)

    @classmethod
    def of(cls, constraints: ConstraintSet, robot: Robot, dt: float) -> CommandBounds | None:
        """The bounds of a bound set with command or viability blocks; None when it has neither."""
        viability = any(b.kind is ConstraintKind.JOINT_VIABILITY for b in constraints.blocks)
        return cls(constraints, robot, dt) if constraints.command_blocks or viability else None

    def box(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """:func:`viable_box` at the configuration q (nq,) and q̇ (n,), with the previous command's jerk bound.

        Returns fresh ``(lower, upper)`` (n,) and the number of joints in conflict, by the compiled
        form (:mod:`redres.numerics.command_box`, tested against :func:`viable_box`).
        """
        qj = q if self._positions is None else self._positions(q)
        lower, upper = np.empty(self.n), np.empty(self.n)
        previous = self.previous
        conflicts = viable_box_into(qj, dq, self.q_lower, self.q_upper, self.dq_lower, self.dq_upper, self.ddq_max,
                                    self.jerk_max, self._zeros if previous is None else previous,
                                    previous is not None, self.dt, lower, upper)
        return lower, upper, conflicts

    def torque_rows(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(M_s (k, n), lower (k,), upper (k,))`` with ``lower ≤ M_s q̈ ≤ upper``; None without torque blocks."""
        if not self.torque:
            return None
        parts = [block.rows(self.robot, q, dq) + (block.bounds,) for block in self.torque]
        M = np.vstack([m for m, _, _ in parts])
        h = np.concatenate([h for _, h, _ in parts])
        lo = np.concatenate([b[0] for _, _, b in parts]) - h
        hi = np.concatenate([b[1] for _, _, b in parts]) - h
        return M, lo, hi

    def remember(self, ddq: np.ndarray) -> None:
        """The command sent this period (n,): the next step's jerk bound starts from it."""
        self.previous = ddq

    def project(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, solver: str = "daqp",
                ) -> tuple[np.ndarray, Projection]:
        """The admissible q̈ nearest ``ddq`` (n,) in the Euclidean norm, remembered as the command.

        Without torque rows the box alone: a clip (its exact solution). With
        them, ``min ½‖x − q̈‖²`` over the box and the torque rows (a QP through
        qpsolvers); when the clip already keeps the torque rows it is the
        answer. If the QP has no solution (box and torque rows incompatible)
        the clip is returned and ``infeasible`` set.
        """
        lo, hi, conflicts = self.box(q, dq)
        x = np.minimum(np.maximum(ddq, lo), hi)
        infeasible = False
        rows = self.torque_rows(q, dq)
        if rows is not None:
            M, t_lo, t_hi = rows
            tau = M @ x
            if ((tau < t_lo - 1e-12) | (tau > t_hi + 1e-12)).any():
                sol = qpsolvers.solve_qp(np.eye(self.n), -ddq, G=np.vstack([M, -M]), h=np.concatenate([t_hi, -t_lo]),
                                         lb=lo, ub=hi, solver=solver)
                if sol is None:
                    infeasible = True
                else:
                    x = np.minimum(np.maximum(sol, lo), hi)
        self.remember(x)
        d = x - ddq
        return x, Projection(float(np.sqrt(d @ d)), conflicts, infeasible)
