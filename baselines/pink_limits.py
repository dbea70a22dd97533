"""Redres position-type constraints as a Pink limit (:class:`PositionTypeLimit`).

Pink's limits are linear inequalities on the displacement Δq = dt·q̇ over one
step, ``G Δq ≤ h`` (``pink.limits.Limit.compute_qp_inequalities``). Pink's
own ``ConfigurationLimit`` is the discrete barrier

    g (q_min − q) ≤ Δq ≤ g (q_max − q),     g ∈ (0, 1] per step,

which lets one step close at most the fraction g of the distance to a bound.
:class:`PositionTypeLimit` writes the same barrier for every row of every
redres block whose kind is ``POSITION`` (:class:`~redres.constraints.ConstraintKind`:
``f(q) ∈ [lower, upper]``, a sphere, a distance, a user's function), on the
first-order model ``f(q + Δq) ≈ f + ∇f Δq``:

    ∇f Δq ≤ g (upper − f)       (rows with a finite upper bound)
   −∇f Δq ≤ g (f − lower)       (rows with a finite lower bound)

with ``f = τ/k`` and ``∇f = A`` read from the evaluated
:class:`~redres.constraints.ConstraintSet` (what the kind promises), so a new
position-type block needs no edit here. The Proposition-1 gain k of the
blocks is not used for the motion (Pink's own barrier gain g is), as for
Pink's joint limits. A block whose f moves with time (a moving obstacle)
is taken as frozen over the step: ∂f/∂t is not in these rows.
"""

from __future__ import annotations

from typing import cast

import numpy as np

from redres.constraints import ConstraintSet
from redres.errors import InputError
from redres.kinematics import Robot

try:  # pin-pink is a core dependency
    from pink.limits import Limit as _PinkLimit
except Exception:  # pragma: no cover - reported by PinkResolver's constructor
    _PinkLimit = object

__all__ = ["PositionTypeLimit", "position_type_rows"]


def position_type_rows(constraints: ConstraintSet) -> np.ndarray:
    """Stacked row indices (k,) of the set's position-type blocks but the joint boxes (the set is bound)."""
    return constraints.position_rows(joint_boxes=False).rows


class PositionTypeLimit(_PinkLimit):
    """Every ``POSITION``-kind row of a bound constraint set as Pink inequality rows.

    Parameters
    ----------
    constraints : a :class:`ConstraintSet` bound to a robot on the same model as Pink's.
    gain : Pink's barrier gain g ∈ (0, 1] per step (``config_limit_gain``).
    evaluate : False (in :class:`~redres_baselines.pink.PinkResolver`): the set has
        been evaluated at Pink's configuration by the caller (the simulator does,
        each step). True: :meth:`compute_qp_inequalities` updates the set's robot
        and evaluates the set at ``configuration.q`` (and time ``t``) itself.
    t : the time [s] used with ``evaluate=True`` (a moving obstacle's position).

    Raises
    ------
    InputError
        For an unbound set or a gain outside (0, 1].
    """

    def __init__(self, constraints: ConstraintSet, gain: float = 0.5, *, evaluate: bool = False, t: float = 0.0):
        if not isinstance(constraints, ConstraintSet) or constraints.robot is None:
            raise InputError(f"PositionTypeLimit needs a bound ConstraintSet, got {constraints!r}")
        if not (isinstance(gain, (int, float)) and 0.0 < float(gain) <= 1.0):
            raise InputError(f"PositionTypeLimit: gain must lie in (0, 1] (Pink's range), got {gain!r}")
        self.constraints, self.gain, self.evaluate, self.t = constraints, float(gain), bool(evaluate), float(t)
        position = constraints.position_rows(joint_boxes=False)  # Pink takes the joint boxes as its own limits
        rows, k, lower, upper = position.rows, position.gain, position.lower, position.upper
        hi, lo = np.isfinite(upper), np.isfinite(lower)
        self._hi_rows, self._lo_rows = rows[hi], rows[lo]
        self._k_hi, self._k_lo = k[hi], k[lo]
        self._upper, self._lower = upper[hi], lower[lo]
        self.size = int(hi.sum() + lo.sum())

    def compute_qp_inequalities(self, configuration, dt: float):
        """``(G (size, nv), h (size,))`` of the module docstring, or None without rows."""
        if self.size == 0:
            return None
        cs = self.constraints
        if self.evaluate:
            q = np.asarray(configuration.q, dtype=float)
            zero = np.zeros(cs.n)
            cast(Robot, cs.robot).update(q, zero)
            cs.evaluate(q, zero, self.t)
        f_hi = cs.tau[self._hi_rows] / self._k_hi
        f_lo = cs.tau[self._lo_rows] / self._k_lo
        G = np.vstack([cs.A[self._hi_rows], -cs.A[self._lo_rows]])
        h = self.gain * np.concatenate([self._upper - f_hi, f_lo - self._lower])
        return G, h
