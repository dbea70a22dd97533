"""A conformance check a plugin author can run on their own resolver class.

    from redres.testing import check_resolver
    check_resolver(MyResolver)              # raises ResolverConformanceError

or, one pytest case per check (like scikit-learn's ``parametrize_with_checks``)::

    from redres.testing import parametrize_with_checks

    @parametrize_with_checks([MyResolver, (MyResolver, {"gain": 2.0})])
    def test_conformance(check):
        check()

The checks (:data:`CHECKS`, in this order): the class attributes; keyword-only
constructor parameters, each stored under its own name (``get_params`` must
return the value given, never fall back to the default); commands of shape
(n,), finite, with diagnostics made of scalars or vectors; the same run twice
after ``reset`` (determinism); tracking a slow circle; never writing into the
step's inputs (every array of ``StepInput`` and of its constraints is compared
with a copy after each step); refusing in ``reset`` with
:class:`UnsupportedConstraintError` every constraint type that ``supports()``
declines, and declining a block of a kind the class does not list in
``constraint_kinds``; and, for a class that declares ``enforces_constraints = True``, a
joint position box that binds on its own slow motion is kept to within the
class's ``constraint_tolerance``.

The set-up is the check's own, not any study's: the 7-joint arm of
:func:`redres.kinematics.paper_arm` from a start of its own, a 4 cm circle in
2 s at 1 ms steps, and boxes placed from the method's own free motion. A
failing check raises :class:`ResolverConformanceError` naming the check, with
the resolver's own exception (if any) chained as its cause.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numpy as np

from .constraints import (
    Constraint,
    ConstraintKind,
    ConstraintSet,
    DistanceConstraint,
    FunctionConstraint,
    JointPositionLimits,
    JointVelocityLimits,
    KeepOutSphere,
    SphereConstraint,
)
from .errors import ResolverConformanceError, UnsupportedConstraintError
from .kinematics import Robot
from .resolver import TASK_STACKS, Problem, RedundancyResolver, StepInput
from .robots import paper_arm
from .simulate import SimulationLog, simulate
from .tasks import FramePositionTask
from .trajectories import QuinticCircle

__all__ = [
    "check_resolver", "resolver_checks", "parametrize_with_checks", "CHECKS", "binding_box",
    "check_class_attributes", "check_parameters", "check_commands", "check_reset_determinism",
    "check_tracking", "check_inputs_unchanged", "check_supports_refusal", "check_binding_constraints",
    "Q0", "RADIUS", "DURATION", "DT", "MAX_DRIFT", "BOX_FRACTION", "UNDECLARED_KIND",
]

#: The check's own start [rad]: away from singularities and from every joint limit.
Q0 = np.array([0.25, -0.55, 0.35, 1.25, -0.40, 0.85, 0.20])
RADIUS = 0.04  # [m] of the slow circle
DURATION = 2.0  # [s] of the circle
DT = 1e-3  # [s]
MAX_DRIFT = 0.02  # [m] tracking error allowed on the slow circle
#: The box is placed at this fraction of the joint's free excursion.
BOX_FRACTION = 0.5

_STEP_FIELDS = ("q", "dq", "x", "J", "Jdot_dq", "x_d", "dx_d", "ddx_d")
_CONSTRAINT_FIELDS = ("A", "kc", "tau", "dtau", "v", "c", "lower", "upper")


class _Setup:
    """The check's robot, task and trajectory (built once per process)."""

    def __init__(self) -> None:
        self.robot: Robot = paper_arm()
        self.task = FramePositionTask(self.robot, "tool")
        self.trajectory = QuinticCircle.through(self.task.value(Q0), RADIUS, duration=DURATION)


@functools.lru_cache(maxsize=1)
def _setup() -> _Setup:
    return _Setup()


def _fail(cls: type, check: str, message: str, cause: BaseException | None = None) -> None:
    raise ResolverConformanceError(f"{cls.__name__}: {check}: {message}") from cause


def _guarded(cls: type, check: str, fn: Callable[[], Any]) -> Any:
    """``fn()``; any exception but a conformance error becomes one, chained."""
    try:
        return fn()
    except ResolverConformanceError:
        raise
    except Exception as exc:
        _fail(cls, check, f"raised {type(exc).__name__}: {exc}", exc)


def _make(cls: type[RedundancyResolver], params: dict | None) -> RedundancyResolver:
    return cls(**(params or {}))


def _run(resolver: RedundancyResolver, constraints: list[Constraint], steps: int | None = None) -> SimulationLog:
    s = _setup()
    duration = DURATION if steps is None else steps * DT
    return simulate(s.robot, s.task, s.trajectory, resolver, Q0, constraints=constraints, dt=DT,
                    duration=duration, record_failure=False)


def _loose_box() -> list[Constraint]:
    return [JointPositionLimits(np.full(7, -3.1), np.full(7, 3.1))]


# ---------------------------------------------------------------- the checks
def check_class_attributes(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """``name``, ``order``, ``description``, ``enforces_constraints``, ``constraint_tolerance``, ``task_stacks``."""
    name = "check_class_attributes"
    if not isinstance(cls.name, str) or not cls.name:
        _fail(cls, name, "the class attribute `name` must be a non-empty string")
    if cls.order not in (1, 2):
        _fail(cls, name, f"`order` must be 1 (returns q̇) or 2 (returns q̈), got {cls.order!r}")
    if not isinstance(cls.description, str) or not cls.description or "\n" in cls.description:
        _fail(cls, name, "`description` must be a one-line string")
    if not isinstance(cls.enforces_constraints, bool):
        _fail(cls, name, f"`enforces_constraints` must be True or False, got {cls.enforces_constraints!r}")
    tol = cls.constraint_tolerance
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not np.isfinite(tol) or tol < 0:
        _fail(cls, name, f"`constraint_tolerance` must be a finite number ≥ 0, got {tol!r}")
    if cls.task_stacks not in TASK_STACKS:
        _fail(cls, name, f"`task_stacks` must be one of {TASK_STACKS}, got {cls.task_stacks!r}")


def _same(a: Any, b: Any) -> bool:
    return bool(np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object)))


def check_parameters(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """Keyword-only constructor parameters, each stored under its own name."""
    name = "check_parameters"
    signature = inspect.signature(cls.__init__).parameters
    for pname, p in signature.items():
        if pname != "self" and p.kind is not p.KEYWORD_ONLY:
            _fail(cls, name, f"constructor parameter {pname!r} must be keyword-only (def __init__(self, *, ...))")
    resolver = _guarded(cls, name, lambda: _make(cls, params))
    for pname in signature:
        if pname != "self" and not hasattr(resolver, pname):
            _fail(cls, name, f"the constructor parameter {pname!r} is not stored as an attribute of that "
                             "name, so get_params() cannot record it")
    recorded = _guarded(cls, name, resolver.get_params)
    for key, given in (params or {}).items():
        if key not in recorded:
            _fail(cls, name, f"get_params() does not record {key!r}")
        ok = _guarded(cls, name, functools.partial(_same, recorded[key], given))
        if not ok:
            _fail(cls, name, f"get_params()[{key!r}] is {recorded[key]!r}, but {given!r} was given")


def check_commands(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """Commands of shape (n,), finite; diagnostics are scalars or vectors."""
    name = "check_commands"
    resolver = _guarded(cls, name, lambda: _make(cls, params))
    original = resolver.step
    n = _setup().robot.n

    def step(s: StepInput) -> Any:
        cmd = original(s)
        value = np.asarray(getattr(cmd, "value", None), dtype=float)
        if value.shape != (n,):
            _fail(cls, name, f"the command has shape {value.shape}, expected ({n},)")
        if not np.all(np.isfinite(value)):
            _fail(cls, name, f"the command holds non-finite values at t = {s.t:.3f} s: {value}")
        for key, diag in getattr(cmd, "diagnostics", {}).items():
            if np.ndim(diag) > 1:
                _fail(cls, name, f"diagnostic {key!r} has shape {np.shape(diag)}; scalars or vectors only")
        return cmd

    resolver.step = step
    log = _guarded(cls, name, lambda: _run(resolver, _loose_box(), steps=200))
    if not np.all(np.isfinite(log.q)):
        _fail(cls, name, "the run produced non-finite joint positions")


def check_reset_determinism(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """Two runs of one instance give identical joint trajectories (``reset`` clears all state)."""
    name = "check_reset_determinism"
    resolver = _guarded(cls, name, lambda: _make(cls, params))
    first = _guarded(cls, name, lambda: _run(resolver, _loose_box(), steps=200))
    second = _guarded(cls, name, lambda: _run(resolver, _loose_box(), steps=200))
    if not np.array_equal(first.q, second.q):
        _fail(cls, name, "two runs after reset() differ: reset() must clear all state")


def check_tracking(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """The tool follows a slow 4 cm circle to within :data:`MAX_DRIFT`."""
    name = "check_tracking"
    resolver = _guarded(cls, name, lambda: _make(cls, params))
    log = _guarded(cls, name, lambda: _run(resolver, _loose_box()))
    drift = float(np.max(log.error_norm))
    if not drift <= MAX_DRIFT:
        _fail(cls, name, f"the tool drifted {drift:.3g} m from a slow {RADIUS * 100:.0f} cm circle "
                         f"(allowed: {MAX_DRIFT} m)")


def _snapshot(s: StepInput) -> dict[str, np.ndarray]:
    out = {f"s.{f}": np.array(getattr(s, f), copy=True) for f in _STEP_FIELDS}
    out.update({f"s.constraints.{f}": np.array(getattr(s.constraints, f), copy=True) for f in _CONSTRAINT_FIELDS})
    return out


def check_inputs_unchanged(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """``step`` never writes into its inputs (each array compared with a copy after each step)."""
    name = "check_inputs_unchanged"
    resolver = _guarded(cls, name, lambda: _make(cls, params))
    original = resolver.step

    def step(s: StepInput) -> Any:
        before = _snapshot(s)
        cmd = original(s)
        after = _snapshot(s)
        for key, old in before.items():
            if not np.array_equal(old, after[key], equal_nan=True):
                _fail(cls, name, f"step() wrote into {key} at t = {s.t:.3f} s; inputs are read-only")
        return cmd

    resolver.step = step
    constraints = [*_loose_box(), JointVelocityLimits(np.full(7, -2.0), np.full(7, 2.0))]
    if not all(_guarded(cls, name, lambda: [resolver.supports(c) for c in constraints])):
        constraints = _loose_box()
    _guarded(cls, name, lambda: _run(resolver, constraints, steps=100))


def _candidate_constraints() -> list[Constraint]:
    """One constraint of every shipped class (every built-in kind), each feasible at the check's start."""
    from .collision import Obstacle, add_obstacles, capsule_geometry, link_pairs

    s = _setup()
    centre = s.robot.forward_position(Q0, "tool")
    far = centre + np.array([0.5, 0.5, 0.5])
    geometry = add_obstacles(capsule_geometry(s.robot), [Obstacle("ball", "sphere", (0.05,), far)])
    return [
        JointPositionLimits(np.full(7, -3.1), np.full(7, 3.1)),
        JointVelocityLimits(np.full(7, -2.0), np.full(7, 2.0)),
        SphereConstraint("tool", centre + np.array([0.0, 0.0, 0.01]), 0.2),
        KeepOutSphere("tool", far, 0.05),
        DistanceConstraint(geometry, link_pairs(geometry, "joint", ["ball"]), 0.01),
        FunctionConstraint(lambda q, dq: dq[:1], np.array([-2.0]), np.array([2.0]), size=1,
                           dc_ddq=lambda q, dq: np.eye(1, 7), dc_dq=lambda q, dq: np.zeros((1, 7)),
                           name="custom"),
    ]


#: A kind no method declares (the check's own): a resolver must refuse it.
UNDECLARED_KIND = ConstraintKind("conformance-probe", joint_box=True)


class _UndeclaredBox(JointVelocityLimits):
    """A velocity box of :data:`UNDECLARED_KIND`: its terms are ordinary, its kind is unknown to every method."""

    kind = UNDECLARED_KIND

    def joint_selection(self):
        return None


def check_supports_refusal(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """Every constraint ``supports()`` declines is refused by ``reset`` with UnsupportedConstraintError.

    ``supports()`` must decline a block whose kind the class does not list in
    ``constraint_kinds`` (a block of a kind no method knows is probed).
    """
    name = "check_supports_refusal"
    resolver = _guarded(cls, name, lambda: _make(cls, params))
    s = _setup()
    probe = _UndeclaredBox(-2.0, 2.0, joints=[0], name="probe")
    for constraint in [*_candidate_constraints(), probe]:
        supported = _guarded(cls, name, functools.partial(resolver.supports, constraint))
        if supported and constraint.kind not in cls.constraint_kinds:
            _fail(cls, name, f"supports() accepts {type(constraint).__name__} of kind {str(constraint.kind)!r}, "
                             f"which the class does not declare in constraint_kinds; it would be ignored")
        if supported:
            continue
        problem = Problem(s.robot, s.task, ConstraintSet([constraint]).bind(s.robot), DT)
        try:
            resolver.reset(problem)
        except UnsupportedConstraintError:
            continue
        except Exception as exc:
            _fail(cls, name, f"reset() with a {type(constraint).__name__} that supports() declines raised "
                             f"{type(exc).__name__} instead of UnsupportedConstraintError: {exc}", exc)
        _fail(cls, name, f"supports() declines {type(constraint).__name__} but reset() accepted it: "
                         "the constraint would be silently ignored")


def binding_box(free: SimulationLog) -> tuple[int, JointPositionLimits]:
    """A position box on the joint that moves most in ``free``, at half its excursion.

    Parameters
    ----------
    free : a run without binding constraints, from :data:`Q0`.

    Returns
    -------
    (joint index, the box): the box's bound on the side the joint moves to
    lies at :data:`BOX_FRACTION` of its excursion; its other bound is far.
    """
    excursion = free.q - Q0
    up, down = excursion.max(axis=0), -excursion.min(axis=0)
    j = int(np.argmax(np.maximum(up, down)))
    if up[j] >= down[j]:
        lower, upper = Q0[j] - 3.0, Q0[j] + BOX_FRACTION * up[j]
    else:
        lower, upper = Q0[j] - BOX_FRACTION * down[j], Q0[j] + 3.0
    return j, JointPositionLimits([lower], [upper], joints=[j], name="binding")


def check_binding_constraints(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """A class that enforces constraints keeps a box that binds on its own slow motion."""
    name = "check_binding_constraints"
    if not cls.enforces_constraints:
        return  # no guarantee declared, none to check
    resolver = _guarded(cls, name, lambda: _make(cls, params))
    free = _guarded(cls, name, lambda: _run(resolver, _loose_box()))
    j, box = binding_box(free)
    if not _guarded(cls, name, lambda: resolver.supports(box)):
        _fail(cls, name, "enforces_constraints is True but supports() declines joint position limits")
    log = _guarded(cls, name, lambda: _run(resolver, [box]))
    worst = float(np.min(log.margins[:, 0]))
    tol = cls.constraint_tolerance
    if not worst >= -tol:
        _fail(cls, name, f"joint {j + 1} exceeded a binding position box by {-worst:.3g} rad "
                         f"(declared constraint_tolerance: {tol:g}); a method that does not keep "
                         "constraints must declare enforces_constraints = False")


#: Every check, in the order :func:`check_resolver` runs them.
CHECKS: tuple[Callable[[type[RedundancyResolver], dict | None], None], ...] = (
    check_class_attributes,
    check_parameters,
    check_commands,
    check_reset_determinism,
    check_tracking,
    check_inputs_unchanged,
    check_supports_refusal,
    check_binding_constraints,
)


def resolver_checks(cls: type[RedundancyResolver],
                    params: dict | None = None) -> Iterator[tuple[str, Callable[[], None]]]:
    """The checks of ``cls`` one by one: ``(check name, callable of no arguments)``.

    Parameters
    ----------
    cls : a :class:`RedundancyResolver` subclass.
    params : keyword parameters for its constructor (default: none).

    Raises
    ------
    ResolverConformanceError
        ``cls`` is not a RedundancyResolver subclass.
    """
    if not (isinstance(cls, type) and issubclass(cls, RedundancyResolver)):
        raise ResolverConformanceError(f"{cls!r} is not a RedundancyResolver subclass")
    for check in CHECKS:
        yield check.__name__, functools.partial(check, cls, params)


def check_resolver(cls: type[RedundancyResolver], params: dict | None = None) -> None:
    """Run every check on ``cls``.

    Parameters
    ----------
    cls : a :class:`RedundancyResolver` subclass.
    params : keyword parameters for its constructor (default: none).

    Raises
    ------
    ResolverConformanceError
        At the first failing check, naming it (the resolver's own exception chained).
    """
    for _, check in resolver_checks(cls, params):
        check()


def parametrize_with_checks(classes: Iterable[type[RedundancyResolver] | tuple[type[RedundancyResolver], dict]]) -> Any:
    """A ``pytest.mark.parametrize`` over every (class, check) pair, the argument ``check``.

    Parameters
    ----------
    classes : resolver classes, or ``(class, params)`` pairs.

    Returns
    -------
    The pytest decorator; each case's id is ``<class name>-<check name>``.
    """
    import pytest

    cases, ids = [], []
    for item in classes:
        cls, params = item if isinstance(item, tuple) else (item, None)
        for check_name, check in resolver_checks(cls, params):
            cases.append(check)
            ids.append(f"{cls.__name__}-{check_name}")
    return pytest.mark.parametrize("check", cases, ids=ids)
