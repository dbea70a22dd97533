"""The closed loop: the one implementation of a control step, with observers.

Used by :func:`redres.simulate.simulate` (with a logging observer), the
benchmark (timing and profiling observers) and the campaigns. One run of
:func:`run_loop` covers the samples k = 0..N (t_k = k·dt); each sample is

1. ``robot.update(q_k, q̇_k)``: forward kinematics (Pinocchio);
2. ``x, J, J̇q̇ = task.evaluate()``: the task map at that state;
3. ``x_d, ẋ_d, ẍ_d = trajectory(t_k)``, then the task error
   ``e = task.error(x, x_d)`` and its rate ``ė = ẋ_d − J q̇`` (StepInput ``e``, ``de``);
4. ``constraints.evaluate(q_k, q̇_k, t_k)``: the terms of (34)–(38);
5. the observers' ``on_sample(k, s)`` with the :class:`StepInput` ``s``;
   the last sample (k = N) stops here;
6. ``u = resolver.step(s)``, timed [s], then the observers' ``on_step``;
7. integration. A second-order command (q̈) drives a double integrator,
   with the command held over the step (``integrator="zoh"``, exact) or
   explicit Euler (``"euler"``, drops the ½ dt² q̈ term):
   ``q_{k+1} = q_k ⊕ (dt q̇_k + ½ dt² q̈_k)``, ``q̇_{k+1} = q̇_k + dt q̈_k``.
   A first-order command (q̇) is the velocity over the step:
   ``q_{k+1} = q_k ⊕ dt q̇_cmd``, ``q̇_{k+1} = q̇_cmd``. ``⊕`` is
   ``pin.integrate`` (exact on each joint's manifold: a continuous joint's
   angle turns by the tangent step); when nq == nv it is plain addition,
   chosen once per run.

Run safety, checked every step at the cost of a few reductions:

- a non-finite task term (x, J, J̇q̇, the error e), trajectory output or constraint term
  (c, A, k_c, τ, τ̇) raises :class:`NonFiniteError` naming it;
- a command or state that is non-finite or beyond :class:`DivergenceBounds`
  raises :class:`DivergenceError` naming the quantity, the joint, the value
  and the bound; ``step`` is the last sample whose state is within bounds;
- the arrays handed to the resolver are read-only views (of one buffer per
  run for the task and trajectory terms, overwritten at the next sample;
  the :class:`StepInput` itself is one object per run, its t, q and q̇ set
  at each sample);
- an exception from user code that is not a redres error (a resolver's
  ``KeyError``, a task's ``ValueError``...) or a command that is not a
  :class:`Command` of shape (n,) raises :class:`PluginError` naming the part,
  the exception and the file:line where it was raised.

Any other redres error raised during the run is re-raised as
:class:`SimulationError` (step and time attached, the original chained; its
``kept`` is the last sample the observers saw: k, or k − 1 when sample k
itself could not be evaluated).
"""

from __future__ import annotations

import math
import numbers
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

from .constraints import ConstraintSet
from .errors import DivergenceError, InputError, NonFiniteError, PluginError, RedresError, ShapeError, SimulationError
from .kinematics import Robot
from .numerics.kernels import double_integrator_step
from .resolver import Command, Problem, RedundancyResolver, StepInput
from .tasks import Task

__all__ = ["DivergenceBounds", "LoopObserver", "run_loop", "error_location"]


@dataclass(frozen=True)
class DivergenceBounds:
    """Physical bounds beyond which a run is declared diverged (status ``diverged``).

    The defaults lie far above any sane motion of an arm (a joint at 50 rad/s
    turns eight times a second) so that they only catch runs that blow up;
    ``math.inf`` switches a bound off.

    Parameters
    ----------
    max_velocity : bound on every |q̇_i| [rad/s] (m/s for a prismatic joint),
        of the state and of a first-order command.
    max_acceleration : bound on every |q̈_i| of a second-order command [rad/s²].
    max_displacement : bound on every |q_i − q0_i| [rad] (a continuous joint's
        angle unwrapped: the sum of its steps).
    max_task_error : bound on the task error ‖e‖ (``task.error``, x_d − x for a
        position) [task units; m for a position task, m and rad mixed for a pose];
        for a task stack, on the rows of its first level only (a lower level may
        legitimately stay far from its reference).
    """

    max_velocity: float = 50.0
    max_acceleration: float = 1e4
    max_displacement: float = 50.0
    max_task_error: float = 1.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not float(value) > 0:
                raise InputError(f"DivergenceBounds.{f.name} must be a positive number (inf for none), "
                                 f"got {value!r}")


class LoopObserver:
    """Watches a run of :func:`run_loop`; override only what you need.

    A hook left as the base class's no-op is never called, so an observer
    costs only the hooks it defines. The arrays it receives are read-only
    views valid until the next sample, and the :class:`StepInput` is one
    object per run: copy what you keep.
    """

    def on_start(self, problem: Problem, steps: int) -> None:
        """Before sample 0; ``steps`` = N, the number of commands the run will apply."""

    def on_sample(self, k: int, s: StepInput) -> None:
        """Sample k evaluated (k = 0..N); ``s`` is what the resolver is about to see."""

    def on_step(self, k: int, command: Command, wall: float) -> None:
        """The resolver returned ``command`` for sample k (checked) in ``wall`` seconds."""

    def on_end(self, k: int, error: BaseException | None) -> None:
        """The run ended at sample k, normally (``error`` None) or by ``error``."""


def _hooks(observers: Sequence[LoopObserver], name: str) -> tuple[Callable, ...]:
    base = getattr(LoopObserver, name)
    return tuple(getattr(o, name) for o in observers if getattr(type(o), name) is not base)


def error_location(exc: BaseException) -> str:
    """``file:line`` of the innermost frame of ``exc``'s traceback outside numpy."""
    frames = traceback.extract_tb(exc.__traceback__)
    own = [f for f in frames if "/numpy/" not in f.filename]
    frame = (own or frames)[-1] if frames else None
    return f"{frame.filename}:{frame.lineno}" if frame else "unknown location"


def _first_beyond(values: np.ndarray, bound: float) -> int | None:
    bad = np.flatnonzero(~(np.abs(values) <= bound))
    return int(bad[0]) if bad.size else None


def run_loop(
    robot: Robot,
    task: Task,
    trajectory: Callable[[float], tuple],
    resolver: RedundancyResolver,
    constraints: ConstraintSet,
    q0: np.ndarray,
    dq0: np.ndarray,
    dt: float,
    steps: int,
    *,
    integrator: str = "zoh",
    bounds: DivergenceBounds = DivergenceBounds(),
    observers: Sequence[LoopObserver] = (),
) -> None:
    """Run the closed loop for ``steps`` commands (samples 0..steps); see the module docstring.

    Parameters
    ----------
    robot, task, trajectory, resolver : the parts of the loop (``trajectory(t)``
        returns ``(x_d, ẋ_d, ẍ_d)``, each (m,)).
    constraints : a :class:`ConstraintSet` bound to ``robot``.
    q0, dq0 : start configuration (nq,) and velocity (n,) [rad], [rad/s], finite
        (checked by the caller).
    dt : time step [s]; ``steps``: number of commands, ≥ 1.
    integrator : "zoh" or "euler" (second-order commands only).
    bounds : the divergence bounds.
    observers : :class:`LoopObserver` objects, called in order.

    Raises
    ------
    DivergenceError, PluginError, SimulationError
        As described in the module docstring; every observer's ``on_end``
        still runs.
    """
    n = robot.n
    second = resolver.order == 2
    half_dt2 = 0.5 * dt * dt if integrator == "zoh" else 0.0
    vmax, amax, dmax, emax = (bounds.max_velocity, bounds.max_acceleration, bounds.max_displacement,
                              bounds.max_task_error)
    vmax2, amax2, dmax2, emax2 = vmax * vmax, amax * amax, dmax * dmax, emax * emax
    names = robot.joint_names
    problem = Problem(robot, task, constraints, dt)
    samplers, steppers = _hooks(observers, "on_sample"), _hooks(observers, "on_step")
    clock, concatenate, isfinite = time.perf_counter, np.concatenate, math.isfinite
    # a duck-typed task without Task's error / primary_dim is a vector-valued one
    task_error = getattr(task, "error", None) or _vector_error
    m = task.dim
    m1 = getattr(task, "primary_dim", m)
    # What the resolver reads of the task and the trajectory, copied into one buffer per sample
    # (one concatenate, one dot checks it is finite) and handed out as read-only views made once.
    terms = np.empty(m * (n + 7))
    filled = terms[:m * (n + 6)]  # J (m, n), then x, J̇q̇, x_d, ẋ_d, ẍ_d, e (m,) each; ė last
    views = [terms[:m * n].reshape(m, n)] + [terms[m * (n + i):m * (n + i + 1)] for i in range(7)]
    de_out = terms[m * (n + 6):]  # writable, for ė
    for view in views:
        view.setflags(write=False)
    J_in, x_in, drift_in, x_d_in, dx_d_in, ddx_d_in, e_in, de_in = views
    e1_in = e_in if m1 == m else e_in[:m1]  # the main task's rows (level 1 of a stack)
    subtract = np.subtract
    # one StepInput per run as well: its arrays are the views above; t, q and q̇ are set per sample
    s = StepInput(0.0, q0, dq0, x_in, J_in, drift_in, x_d_in, dx_d_in, ddx_d_in, constraints, e_in, de_in)
    start_q = np.array(q0, dtype=float)
    flat, model, integrate = robot.nq == n, robot.model, pin.integrate
    travel = np.zeros(n)  # nq ≠ nv: q ⊖ q0 without wrapping continuous joints' angles
    q = start_q.copy()
    dq = np.array(dq0, dtype=float)
    q.setflags(write=False)
    dq.setflags(write=False)
    who = f"resolver {resolver.name!r} ({type(resolver).__module__}.{type(resolver).__qualname__})"
    try:
        resolver.reset(problem)
    except RedresError:
        raise
    except Exception as exc:
        where = error_location(exc)
        raise PluginError(f"{who} raised {type(exc).__name__} in reset(): {exc} (at {where})", 0, 0.0) from exc
    k, kept, stage = 0, -1, "kinematics"
    error: BaseException | None = None
    for o in observers:
        o.on_start(problem, steps)
    try:
        for k in range(steps + 1):
            t = k * dt
            stage = "kinematics"
            robot.update(q, dq)
            stage = "task"
            x, J, drift = task.evaluate()
            stage = "trajectory"
            x_d, dx_d, ddx_d = trajectory(t)
            stage = "constraints"
            constraints.evaluate(q, dq, t)
            stage = "checks"
            if not constraints.terms_finite():
                what = constraints.nonfinite_term()
                if what is not None:
                    raise NonFiniteError(f"{what} at t = {t:.6g} s")
            if k == 0:
                _check_shapes(task.dim, n, x, J, drift, x_d, dx_d, ddx_d)
            stage = "task"
            e = task_error(x, x_d)  # the task-defined error: x_d − x for a position
            stage = "checks"
            if k == 0:
                _check_shapes(task.dim, n, e=e)
            concatenate((J.ravel(), x, drift, x_d, dx_d, ddx_d, e), out=filled)
            if not (e1_in.dot(e1_in) <= emax2) or not isfinite(filled.dot(filled)):
                _check_task(k, t, dt, x, J, drift, x_d, dx_d, ddx_d, e1_in, emax)
            subtract(dx_d_in, J_in.dot(dq), out=de_out)  # ė = ẋ_d − J q̇ (.dot: cheaper than @ here)
            s.t, s.q, s.dq = t, q, dq
            stage = "observer"
            for hook in samplers:
                hook(k, s)
            kept = k
            if k == steps:
                break
            stage = "resolver"
            begin = clock()
            command = resolver.step(s)
            wall = clock() - begin
            u = _command_value(command, n, who, k, t)
            uu = u.dot(u)
            if not (uu <= (amax2 if second else vmax2)):
                _check_command(k, t, u, amax if second else vmax, second, names)
            stage = "observer"
            for hook in steppers:
                hook(k, command, wall)
            stage = "integration"
            if flat and second:  # nq == nv: plain addition, exact, in one compiled pass (fresh arrays)
                q, dq, vv, dd = double_integrator_step(q, dq, u, dt, half_dt2, start_q)
                if not (vv <= vmax2):
                    _check_state(k, t, dq, vmax, "q̇", "rad/s", "max_velocity", names)
                if not (dd <= dmax2):
                    _check_state(k, t, q - start_q, dmax, "q − q0", "rad", "max_displacement", names)
            else:
                if flat:
                    q = q + dt * u
                    dq = u.copy()
                    d = q - start_q
                else:  # the same tangent step through pin.integrate, the travel summed in the tangent space
                    step = dt * dq + half_dt2 * u if second else dt * u
                    q = integrate(model, q, step)
                    travel += step
                    if second:
                        dq = dq + dt * u
                        if not (dq.dot(dq) <= vmax2):
                            _check_state(k, t, dq, vmax, "q̇", "rad/s", "max_velocity", names)
                    else:
                        dq = u.copy()
                    d = travel
                if not (d.dot(d) <= dmax2):
                    _check_state(k, t, d, dmax, "q − q0", "rad", "max_displacement", names)
            q.setflags(write=False)
            dq.setflags(write=False)
    except (DivergenceError, PluginError) as exc:
        error = exc
        raise
    except RedresError as exc:
        if getattr(exc, "before_run", False):
            error = exc
            raise
        wrapped = SimulationError(f"{type(exc).__name__}: {exc}", k, k * dt)
        wrapped.kept = kept  # the last sample the observers saw
        error = wrapped
        raise wrapped from exc
    except Exception as exc:
        part = who if stage == "resolver" else f"the {stage} stage"
        error = PluginError(f"{part} raised {type(exc).__name__}: {exc} (at {error_location(exc)})", k, k * dt)
        raise error from exc
    except BaseException as exc:  # KeyboardInterrupt: the observers learn of it, nothing is converted
        error = exc
        raise
    finally:
        for o in observers:
            o.on_end(k, error)


def _vector_error(x: np.ndarray, x_d: np.ndarray) -> np.ndarray:
    return x_d - x


def _command_value(command, n: int, who: str, k: int, t: float) -> np.ndarray:
    """``command.value`` after the checks that a plugin returned a Command of shape (n,)."""
    if not isinstance(command, Command):
        raise PluginError(f"{who}: step() returned a {type(command).__name__}, expected a "
                          "redres.resolver.Command", k, t)
    u = command.value
    if not isinstance(u, np.ndarray) or u.shape != (n,) or u.dtype.kind != "f":
        what = f"an array of shape {u.shape} and dtype {u.dtype}" if isinstance(u, np.ndarray) \
            else f"a {type(u).__name__}"
        raise PluginError(f"{who}: step() returned a command value that is {what}, expected a float "
                          f"array of shape ({n},)", k, t)
    if not isinstance(command.diagnostics, dict):
        raise PluginError(f"{who}: step() returned diagnostics of type "
                          f"{type(command.diagnostics).__name__}, expected a dict", k, t)
    return u


def _check_shapes(m: int, n: int, x=None, J=None, drift=None, x_d=None, dx_d=None, ddx_d=None, e=None) -> None:
    """Once per run: the task's and the trajectory's outputs have the documented shapes (None: not checked)."""
    for name, value, shape in (("task value x", x, (m,)), ("task Jacobian J", J, (m, n)),
                               ("task drift J̇q̇", drift, (m,)), ("trajectory x_d", x_d, (m,)),
                               ("trajectory dx_d", dx_d, (m,)), ("trajectory ddx_d", ddx_d, (m,)),
                               ("task error e", e, (m,))):
        if value is None:
            continue
        if not isinstance(value, np.ndarray) or value.shape != shape:
            got = value.shape if isinstance(value, np.ndarray) else type(value).__name__
            raise ShapeError(f"{name} must be an array of shape {shape}, got {got}")


def _check_task(k, t, dt, x, J, drift, x_d, dx_d, ddx_d, e, emax) -> None:
    """Slow path of the task checks: name the non-finite term, or the divergence."""
    for name, value in (("task value x", x), ("task Jacobian J", J), ("task drift J̇q̇", drift),
                        ("trajectory x_d", x_d), ("trajectory dx_d", dx_d), ("trajectory ddx_d", ddx_d)):
        bad = np.argwhere(~np.isfinite(value))
        if bad.size:
            index = tuple(int(i) for i in bad[0])
            raise NonFiniteError(f"{name} is {value[index]} at index {index if len(index) > 1 else index[0]}, "
                                 f"t = {t:.6g} s")
    wrong = np.flatnonzero(~np.isfinite(e))
    if wrong.size:
        raise NonFiniteError(f"task error e is {e[wrong[0]]} at index {int(wrong[0])} (task.error), t = {t:.6g} s")
    norm = float(np.linalg.norm(e))
    if norm > emax:
        reason = (f"task error ‖e‖ = {norm:.6g} beyond the bound {emax:g} "
                  "(DivergenceBounds.max_task_error)")
        if k == 0:
            exc = InputError(f"the run starts with {reason}: a trajectory starting that far from the "
                             "task's value at q0 is refused (pass bounds= to allow it)")
            exc.before_run = True  # type: ignore[attr-defined]
            raise exc
        raise DivergenceError(f"after this step, {reason}", k - 1, (k - 1) * dt)


def _value_text(value: float, unit: str, bound: float, field: str) -> str:
    if not math.isfinite(value):
        return f"is {value} (not finite)"
    return f"is {value:.6g} {unit}, beyond the bound {bound:g} {unit} (DivergenceBounds.{field})"


def _joint(names: list[str], i: int) -> str:
    return repr(names[i]) if i < len(names) else str(i)


def _check_command(k, t, u, bound, second, names) -> None:
    i = _first_beyond(u, bound)
    if i is None:
        return
    what, unit, field = ("q̈", "rad/s²", "max_acceleration") if second else ("q̇", "rad/s", "max_velocity")
    text = _value_text(u[i], unit, bound, field)
    raise DivergenceError(f"the command {what} of joint {_joint(names, i)} {text}", k, t)


def _check_state(k, t, values, bound, what, unit, field, names) -> None:
    i = _first_beyond(values, bound)
    if i is None:
        return
    raise DivergenceError(f"after this step, {what} of joint {_joint(names, i)} "
                          f"{_value_text(values[i], unit, bound, field)}", k, t)
