"""One exception tree for everything redres raises on purpose.

Every error names the bad value and what was expected. Errors that stand for
a bad argument also derive from the matching built-in (``ValueError``,
``LookupError``) so that generic ``except ValueError`` code keeps working.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = [
    "RedresError", "InputError", "ShapeError", "NonFiniteError", "UnknownNameError", "UnknownResolverError",
    "UnknownFrameError", "UnknownSolverError", "UnknownStudyError", "UnknownMethodError", "UnknownRobotError",
    "UnknownFamilyError", "FamilyUnavailableError",
    "ConstraintError", "ThresholdError", "InfeasibleStartError", "DependentConstraintsError",
    "UnsupportedConstraintError", "UnsupportedTaskError", "SolverError", "SimulationError", "ResolverConformanceError",
    "DivergenceError",
    "PluginError", "ResolverUnavailableError", "ClusterError", "StoreError",
]


class RedresError(Exception):
    """Base class of every error raised by redres."""


class InputError(RedresError, ValueError):
    """An argument has the wrong shape, type or value."""


class ShapeError(InputError):
    """An array has the wrong shape."""


class NonFiniteError(InputError):
    """An array holds NaN or inf where finite numbers are required."""


class UnknownNameError(RedresError, LookupError):
    """A name (resolver, frame, solver, study...) is not known.

    The message lists the valid names.
    """

    kind = "name"

    def __init__(self, name: str, valid: Iterable[str]):
        self.name = name
        self.valid = sorted(valid)
        super().__init__(f"{name!r} is not a known {self.kind} (available: {self.valid})")

    def __str__(self) -> str:  # LookupError would quote the whole message
        return str(self.args[0])


class UnknownResolverError(UnknownNameError):
    """No resolver is registered under this name."""

    kind = "resolver"


class UnknownFrameError(UnknownNameError):
    """The robot model has no frame of this name."""

    kind = "frame"


class UnknownSolverError(UnknownNameError):
    """No installed qpsolvers QP back-end of this name."""

    kind = "QP back-end"


class UnknownStudyError(UnknownNameError):
    """No study of this name."""

    kind = "study"


class UnknownMethodError(UnknownNameError):
    """The study has no method of this name."""

    kind = "method of this study"


class UnknownFamilyError(UnknownNameError):
    """No scenario family is registered under this name."""

    kind = "scenario family"


class UnknownRobotError(UnknownNameError):
    """``example-robot-data`` has no robot of this name that redres knows."""

    kind = "example robot"


class ConstraintError(RedresError):
    """A constraint set-up that cannot be used."""


class ThresholdError(ConstraintError, InputError):
    """Lower thresholds above upper thresholds, or no threshold at all."""


class InfeasibleStartError(ConstraintError):
    """The initial state already violates a constraint."""


class DependentConstraintsError(ConstraintError):
    """Constraint gradients are linearly dependent where the scheme needs them independent."""


class UnsupportedConstraintError(ConstraintError):
    """A method cannot express a constraint type."""


class UnsupportedTaskError(InputError):
    """A method cannot take a task as given (a stack of priority levels, a task type)."""


class SolverError(RedresError):
    """A numerical back-end (QP solver, factorization) failed.

    ``problem`` holds the data handed to the back-end, ``detail`` anything it
    returned, so that the failure can be reproduced outside redres.
    """

    def __init__(self, message: str, problem: Any = None, detail: Any = None):
        super().__init__(message)
        self.problem = problem
        self.detail = detail


class SimulationError(RedresError):
    """A simulation step failed; ``step`` and ``t`` say where."""

    #: the last sample the observers saw, set by the loop on the errors it wraps
    #: (absent otherwise: the run kept the samples up to ``step``)
    kept: int

    def __init__(self, message: str, step: int, t: float):
        super().__init__(f"step {step} (t = {t:.3f} s): {message}")
        self.step = step
        self.t = t


class ResolverConformanceError(RedresError):
    """A resolver class does not follow the :class:`RedundancyResolver` contract."""


class DivergenceError(SimulationError):
    """A run left the physical bounds or its command became non-finite.

    The bounds are :class:`redres.loop.DivergenceBounds`; ``step`` is the last
    sample kept, ``reason`` names the quantity.
    """

    def __init__(self, reason: str, step: int, t: float):
        super().__init__(reason, step, t)
        self.reason = reason


class PluginError(SimulationError):
    """User code called by the loop failed: a bug in that code.

    The code (a resolver, task, trajectory, constraint or observer) raised an
    exception that is not a redres error, or returned a bad value; such a run
    is never recorded as an ordinary failed run.
    """


class ResolverUnavailableError(RedresError):
    """A resolver's plugin, or a package it needs, cannot be loaded."""


class FamilyUnavailableError(RedresError):
    """A scenario family's plugin (entry point ``redres.families``) fails to load, or is not a Family."""


class ClusterError(RedresError):
    """A campaign's Dask cluster cannot compute: every worker is gone and none came back."""


class StoreError(RedresError):
    """A campaign's results directory stopped accepting writes mid-run.

    The message names where the rows computed but not stored were saved.
    """
