"""Method-neutral inequality constraints in the paper's general form (34).

Every block holds rows ``lower ≤ v = c(q, q̇) + τ ≤ upper`` and exposes the
terms of (36)–(38) (:class:`ConstraintTerms`); each method translates these
terms into its own form. Modules, one job each:

- :mod:`.base`: the :class:`Constraint` interface, its terms, the thresholds
  and the Proposition-1 gain check;
- :mod:`.fd`: the one finite-difference helper;
- :mod:`.joints`: joint position (48) and velocity (49) boxes;
- :mod:`.sphere`: a frame inside a sphere (50), or outside one;
- :mod:`.distance`: distances between collision shapes (coal, via
  :mod:`redres.collision`) above a safety distance;
- :mod:`.functions`: user constraints from callables;
- :mod:`.viability`: the braking-distance rows of joint position limits;
- :mod:`.command`: limits on the command itself (acceleration, jerk,
  torque), kept apart from the stacked rows;
- :mod:`.sets`: :class:`ConstraintSet` (the stacked rows of a scenario) and
  :class:`JointBoxes`.

All blocks are vectorized: a box over n joints is one object.
"""

from .base import Constraint, ConstraintKind, ConstraintTerms, proposition1_gain, thresholds
from .command import CommandConstraint, JointAccelerationLimits, JointJerkLimits, JointTorqueLimits
from .distance import DistanceConstraint
from .fd import FD_STEP, central_difference, central_jacobian
from .functions import FunctionConstraint, PositionConstraint
from .joints import JointPositionLimits, JointVelocityLimits
from .sets import ConstraintSet, JointBoxes, PositionRows
from .sphere import KeepOutSphere, SphereConstraint
from .viability import ViabilityLimits

__all__ = [
    "ConstraintKind",
    "ConstraintTerms",
    "JointBoxes",
    "PositionRows",
    "Constraint",
    "JointPositionLimits",
    "JointVelocityLimits",
    "ViabilityLimits",
    "CommandConstraint",
    "JointAccelerationLimits",
    "JointJerkLimits",
    "JointTorqueLimits",
    "SphereConstraint",
    "KeepOutSphere",
    "DistanceConstraint",
    "PositionConstraint",
    "FunctionConstraint",
    "ConstraintSet",
    "FD_STEP",
    "central_difference",
    "central_jacobian",
    "proposition1_gain",
    "thresholds",
]
