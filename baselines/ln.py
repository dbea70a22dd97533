"""``ln``: the second-order least-norm (pseudoinverse) CLIK of the paper's comparison.

    q̈ = J⁺ (ẍ_d − J̇q̇ + K_D ė + K_P e)                  (7) with q̈₀ = 0, plus CLIK

With a :class:`~redres.tasks.TaskStack` of several levels (``task_stacks =
"priority"``) the levels are resolved by nested null-space projection
(:func:`redres.priority.nested_least_norm`): level k in the null space of the
levels above, each level's tasks weighted by √w per row.

No constraint is enforced: LN is the unconstrained reference. It accepts any
constraint set (the constraints are only measured), and says so in its
description. ``J⁺ b`` is computed as ``Jᵀ (J Jᵀ)⁻¹ b`` (J of full row rank);
the damped variant is ``dls``.
"""

from __future__ import annotations

import numpy as np

from redres.constraints import ConstraintKind
from redres.numerics.linalg import damped_least_norm
from redres.priority import nested_least_norm, stack_rows
from redres.resolver import Command, RedundancyResolver, StepInput, clik_acceleration
from redres.tunables import CLIK_GAINS
from redres.validation import check_gain, gain_vector

__all__ = ["LNResolver"]


class LNResolver(RedundancyResolver):
    """Second-order pseudoinverse CLIK; constraints are measured, not enforced."""

    name = "ln"
    order = 2
    constraint_kinds = frozenset(ConstraintKind.builtin())  # the general form (34) whole, so every built-in kind
    description = "Least norm: second-order pseudoinverse CLIK, constraints ignored (reference)"
    tunables = CLIK_GAINS
    enforces_constraints = False
    task_stacks = "priority"

    def __init__(self, *, kp=15.0, kd=7.0):
        self.kp, self.kd = check_gain(kp, "ln: kp"), check_gain(kd, "ln: kd")

    def reset(self, problem):
        super().reset(problem)
        m = problem.task.dim
        self._kp = gain_vector(self.kp, m, "ln: kp")
        self._kd = gain_vector(self.kd, m, "ln: kd")
        levels = stack_rows(problem.task)
        self._levels = levels if len(levels) > 1 or not np.all(levels[0][1] == 1.0) else None

    def step(self, s: StepInput) -> Command:
        b = clik_acceleration(s, self._kp, self._kd)
        if self._levels is not None:
            ddq, sigma, _ = nested_least_norm(s.J, b, self._levels)
            return Command(ddq, {"sigma_min": sigma})
        ddq, sigma, _ = damped_least_norm(s.J, b)
        return Command(ddq, {"sigma_min": sigma})
