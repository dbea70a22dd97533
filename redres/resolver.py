"""The :class:`RedundancyResolver` interface and the resolver registry.

A resolver turns one control step's inputs (:class:`StepInput`) into a joint
command: joint accelerations q̈ [rad/s²] for a second-order resolver
(``order = 2``) or joint velocities q̇ [rad/s] for a first-order one
(``order = 1``), plus a dict of diagnostics (weights, σ_min, active set,
solver status...). The simulator computes the kinematics and evaluates the
constraints once per step, so every method sees the same numbers.

Resolvers are found by name in the entry-point group ``redres.resolvers``
(built-ins and baselines are registered there exactly like a third-party
plugin) or registered at run time with :func:`register`.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, ClassVar

import numpy as np

from .constraints import Constraint, ConstraintKind, ConstraintSet
from .errors import (
    InputError,
    RedresError,
    ResolverUnavailableError,
    UnknownResolverError,
    UnsupportedConstraintError,
    UnsupportedTaskError,
)
from .kinematics import Robot
from .tasks import Task, TaskStack
from .tunables import Tunable

__all__ = [
    "Problem",
    "StepInput",
    "Command",
    "RedundancyResolver",
    "register",
    "available_resolvers",
    "get_resolver_class",
    "make_resolver",
    "ENTRY_POINT_GROUP",
    "clik_acceleration",
    "clik_velocity",
    "TASK_STACKS",
]

ENTRY_POINT_GROUP = "redres.resolvers"

#: What a resolver does with a :class:`~redres.tasks.TaskStack` of several
#: levels (or of weighted tasks): "none" refuses it, "priority" keeps the
#: levels in strict order, "weights" turns the levels into weights.
TASK_STACKS = ("none", "priority", "weights")


@dataclass
class Problem:
    """What stays fixed over a run: the robot, the task, the bound constraints, dt [s]."""

    robot: Robot
    task: Task
    constraints: ConstraintSet
    dt: float


@dataclass
class StepInput:
    """One control step's inputs; arrays may be views reused at the next step.

    ``constraints`` has been evaluated at (q, q̇, t): read ``constraints.A``,
    ``.kc``, ``.tau``, ``.dtau``, ``.v``, ``.lower``, ``.upper``.

    ``e`` and ``de`` are the task-defined error and its rate: ``e`` =
    ``task.error(x, x_d)`` (``x_d − x`` for a position, the logarithm of the
    rotation error for an orientation, see :mod:`redres.tasks`) and ``de`` =
    ``ẋ_d − J q̇``. Resolvers read them instead of forming ``x_d − x``. When
    they are not given (a StepInput built by hand), they are computed as for a
    position task.
    """

    t: float
    q: np.ndarray  # (n,) [rad]
    dq: np.ndarray  # (n,) [rad/s]
    x: np.ndarray  # (m,) task value
    J: np.ndarray  # (m, n)
    Jdot_dq: np.ndarray  # (m,) drift J̇ q̇
    x_d: np.ndarray  # (m,)
    dx_d: np.ndarray  # (m,)
    ddx_d: np.ndarray  # (m,)
    constraints: ConstraintSet
    e: np.ndarray | None = None  # (m,) task error
    de: np.ndarray | None = None  # (m,) its rate, ẋ_d − J q̇

    def __post_init__(self):
        if self.e is None:
            self.e = self.x_d - self.x
        if self.de is None:
            self.de = self.dx_d - self.J @ self.dq


@dataclass
class Command:
    """A resolver's output: q̈ (order 2) or q̇ (order 1), shape (n,), and diagnostics."""

    value: np.ndarray
    diagnostics: dict[str, Any] = field(default_factory=dict)


class RedundancyResolver(ABC):
    """Base class of every method.

    Subclasses set the class attributes ``name`` (registry name), ``order``
    (1: returns q̇, 2: returns q̈) and ``description`` (one line), take their
    settings as explicit keyword-only constructor parameters stored under the
    same attribute names (so :meth:`get_params` can record them), and
    implement :meth:`step`. :meth:`reset` is called at the start of every run.
    """

    name: ClassVar[str] = ""
    order: ClassVar[int] = 2
    description: ClassVar[str] = ""
    #: False for methods that carry no guarantee of keeping the constraints
    #: (LN and DLS measure them by design, GPM only steers away from them);
    #: shown by ``redres list``. The conformance check
    #: (:mod:`redres.testing`) holds a method that declares True to it.
    enforces_constraints: ClassVar[bool] = True
    #: The largest violation of a binding constraint the method promises to
    #: stay within, in the constraint's units (rad, rad/s, m), e.g. a QP
    #: back-end's tolerance; used by the conformance check's binding test.
    constraint_tolerance: ClassVar[float] = 1e-6
    #: One of :data:`TASK_STACKS`. A method declaring "none" still takes a
    #: stack of one level with unit weights (a plain concatenation of tasks);
    #: a stack with more levels or with weights is refused at :meth:`reset`
    #: (:class:`~redres.errors.UnsupportedTaskError`), since treating it as one
    #: task would silently drop its priorities.
    task_stacks: ClassVar[str] = "none"
    #: The constraint kinds (:class:`~redres.constraints.ConstraintKind`) the
    #: method expresses; :meth:`supports` accepts a block exactly when its
    #: kind is listed, so a block of any other kind (a new one included) is
    #: refused by name at :meth:`reset`. Default: the four built-in kinds.
    constraint_kinds: ClassVar[frozenset[ConstraintKind]] = frozenset(ConstraintKind.builtin())
    #: The constructor parameters an optimizer may change (``redres tune``), with their
    #: ranges (:class:`~redres.tunables.Tunable`); each names a keyword parameter.
    tunables: ClassVar[tuple[Tunable, ...]] = ()

    problem: Problem

    def get_params(self) -> dict[str, Any]:
        """The constructor parameters and their current values."""
        params = {}
        for pname, p in inspect.signature(type(self).__init__).parameters.items():
            if pname == "self" or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            value = getattr(self, pname, p.default)
            params[pname] = value.tolist() if isinstance(value, np.ndarray) else value
        return params

    def reset(self, problem: Problem) -> None:
        """Start a new run on ``problem``; check that the task and every constraint can be expressed."""
        task = problem.task
        if isinstance(task, TaskStack) and not task.is_flat and self.task_stacks == "none":
            raise UnsupportedTaskError(
                f"resolver {self.name!r} cannot take a task stack of {len(task.levels)} level(s) with row "
                f"weights {sorted(set(task.row_weights.tolist()))} (it takes one task, or one level with unit "
                f"weights); treating it as one task would drop its priorities, so the run is refused"
            )
        for block in problem.constraints.all_blocks:
            if not self.supports(block):
                raise UnsupportedConstraintError(
                    f"resolver {self.name!r} cannot express constraint {block.name!r} "
                    f"({type(block).__name__}, kind {str(block.kind)!r}; it expresses "
                    f"{sorted(str(k) for k in self.constraint_kinds)}); it would be ignored, so the run is refused"
                )
        self.problem = problem

    def supports(self, constraint: Constraint) -> bool:
        """Whether this method can express ``constraint``: its kind is in :attr:`constraint_kinds`.

        Decided by ``constraint.kind`` (:class:`~redres.constraints.ConstraintKind`),
        never by class, so that a new block of a kind the method declares works
        without an edit of the method. A method whose kinds depend on its
        settings narrows this (calling it first), never widens it.
        """
        return constraint.kind in self.constraint_kinds

    @abstractmethod
    def step(self, s: StepInput) -> Command:
        """The command for this step (see the class docstring)."""

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"


def clik_acceleration(s: StepInput, kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
    """Second-order CLIK reference ``ẍ_d − J̇q̇ + K_D ė + K_P e`` (42) with the task's e, ė.

    ``kp``, ``kd`` are the diagonals (m,) of K_P and K_D; e = ``s.e``
    (x_d − x for a position task), ė = ``s.de``.
    """
    return s.ddx_d - s.Jdot_dq + kd * s.de + kp * s.e


def clik_velocity(s: StepInput, kp: np.ndarray) -> np.ndarray:
    """First-order CLIK reference ``ẋ_d + K_P e`` with the task's e (``s.e``)."""
    return s.dx_d + kp * s.e


# ---------------------------------------------------------------- registry

_registered: dict[str, type[RedundancyResolver]] = {}
_entry_points: dict[str, metadata.EntryPoint] | None = None


def _discover() -> dict[str, metadata.EntryPoint]:
    global _entry_points
    if _entry_points is None:
        _entry_points = {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
    return _entry_points


def register(cls: type[RedundancyResolver], name: str | None = None) -> type[RedundancyResolver]:
    """Register a resolver class at run time (usable as a decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, RedundancyResolver)):
        raise InputError(f"only RedundancyResolver subclasses can be registered, got {cls!r}")
    _registered[name or cls.name] = cls
    return cls


def available_resolvers() -> list[str]:
    """Names of every resolver: entry points and run-time registrations, sorted."""
    return sorted(set(_discover()) | set(_registered))


def get_resolver_class(name: str) -> type[RedundancyResolver]:
    """The class registered under ``name``; lists the valid names if unknown."""
    if name in _registered:
        return _registered[name]
    eps = _discover()
    if name not in eps:
        raise UnknownResolverError(name, available_resolvers())
    try:
        cls = eps[name].load()
    except Exception as exc:
        raise ResolverUnavailableError(
            f"resolver plugin {name!r} ({eps[name].value}) failed to load: {type(exc).__name__}: {exc}"
        ) from exc
    if not (isinstance(cls, type) and issubclass(cls, RedundancyResolver)):
        raise ResolverUnavailableError(f"entry point {name!r} ({eps[name].value}) is not a RedundancyResolver subclass")
    _registered[name] = cls
    return cls


def make_resolver(name: str, *args: Any, **params: Any) -> RedundancyResolver:
    """Instantiate the resolver ``name`` with keyword parameters.

    An unknown parameter is reported with the parameters the class accepts;
    a positional one (``make_resolver("vjwln", 0.1)``) with the same list, and
    a parameter the constructor refuses with a non-redres exception (a
    plugin's ``TypeError``, ``ValueError``...) as :class:`InputError`.
    """
    cls = get_resolver_class(name)
    accepted = [
        p for p in inspect.signature(cls.__init__).parameters if p != "self"
    ]
    if args:
        raise InputError(f"make_resolver({name!r}, ...): parameters are keywords, e.g. "
                         f"make_resolver({name!r}, {accepted[0] if accepted else 'param'}=...); got the "
                         f"positional value(s) {list(args)!r} (accepted: {accepted})")
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise InputError(f"resolver {name!r} has no parameter(s) {unknown} (accepted: {accepted})")
    try:
        return cls(**params)
    except RedresError:
        raise
    except Exception as exc:  # the constructor's own refusal of a value
        raise InputError(f"resolver {name!r} refused the parameters {params!r}: {type(exc).__name__}: {exc}") \
            from exc
