"""The online controller: one resolver step at a time, the object a real robot loop calls.

:class:`OnlineController` is the control half of every closed loop redres
runs (:func:`redres.loop.run_loop`, hence :func:`redres.simulate`, the
campaigns and the benchmark); the other half is a plant
(:mod:`redres.plants`) or a robot. Each ``step(t, q, q̇)`` is

1. ``robot.update(q, q̇)``: forward kinematics (Pinocchio);
2. ``x, J, J̇q̇ = task.evaluate()``: the task map at that state;
3. ``x_d, ẋ_d, ẍ_d = trajectory(t)``, then the task error
   ``e = task.error(x, x_d)`` and its rate ``ė = ẋ_d − J q̇`` (StepInput ``e``, ``de``);
4. ``constraints.evaluate(q, q̇, t)``: the terms of (34)–(38);
5. ``u = resolver.step(s)`` with the :class:`~redres.resolver.StepInput` ``s``, timed [s].

Everything is checked once, at construction and :meth:`~OnlineController.reset`
(shapes, the start inside every constraint, the resolver's reset); a step
allocates nothing beyond what the parts themselves do and runs only the
cheap safety checks of every step: a non-finite task, trajectory or
constraint term raises :class:`NonFiniteError` naming it, a command beyond
:class:`DivergenceBounds` (or non-finite) raises :class:`DivergenceError`,
a task error beyond ``max_task_error`` too, and an exception from user code
that is not a redres error raises :class:`PluginError` naming the part and
where it was raised.
"""

from __future__ import annotations

import math
import numbers
import time
import traceback
from collections.abc import Callable

import numpy as np

from .bounds import DivergenceBounds, check_command
from .constraints import ConstraintSet
from .errors import DivergenceError, InputError, NonFiniteError, PluginError, RedresError, ShapeError
from .kinematics import Robot
from .numerics.loop_terms import pack_step_terms
from .plants.integration import DoubleIntegrator
from .resolver import Command, Problem, RedundancyResolver, StepInput
from .tasks import Task
from .validation import as_vector

__all__ = ["OnlineController", "ControlOutput", "error_location"]


def error_location(exc: BaseException) -> str:
    """``file:line`` of the innermost frame of ``exc``'s traceback outside numpy."""
    frames = traceback.extract_tb(exc.__traceback__)
    own = [f for f in frames if "/numpy/" not in f.filename]
    frame = (own or frames)[-1] if frames else None
    return f"{frame.filename}:{frame.lineno}" if frame else "unknown location"


class ControlOutput:
    """What :meth:`OnlineController.step` returns: one object per controller, overwritten at each step.

    ``command`` is the resolver's :class:`Command` and ``wall`` its time [s];
    :attr:`ddq`, :attr:`dq` and :attr:`q` are the command as an acceleration
    and integrated over one period from the state the step was given, for
    robots that take acceleration, velocity or position commands. They are
    computed when read (a loop that reads none pays for none), with the
    plants' integrator: feeding ``(out.q, out.dq)`` back as the next state is
    the ``exact`` plant.
    """

    __slots__ = ("command", "wall", "_q", "_dq", "_next", "_integrator")

    def __init__(self, integrator: DoubleIntegrator):
        self._integrator = integrator
        self.command: Command | None = None
        self.wall = math.nan
        self._q = self._dq = np.zeros(0)
        self._next: tuple[np.ndarray, np.ndarray] | None = None  # (q, q̇) after the period, once read

    def _set(self, command: Command, wall: float, q: np.ndarray, dq: np.ndarray) -> None:
        self.command, self.wall, self._q, self._dq, self._next = command, wall, q, dq, None

    def _advanced(self) -> tuple[np.ndarray, np.ndarray]:
        if self._next is None:
            if self.command is None:
                raise InputError("ControlOutput: no step has been taken yet (call OnlineController.step)")
            self._next = self._integrator.predict(self._q, self._dq, self.command.value)
        return self._next

    @property
    def diagnostics(self) -> dict:
        """The resolver's diagnostics of this step."""
        return self.command.diagnostics if self.command is not None else {}

    @property
    def ddq(self) -> np.ndarray:
        """The command as an acceleration q̈ (n,) [rad/s²]: the resolver's, or (q̇_cmd − q̇) / dt for order 1."""
        if self.command is None:
            raise InputError("ControlOutput: no step has been taken yet (call OnlineController.step)")
        u = self.command.value
        return u if self._integrator.second else (u - self._dq) / self._integrator.dt

    @property
    def dq(self) -> np.ndarray:
        """The velocity q̇ (n,) [rad/s] at the end of the period (the velocity command for order 1)."""
        return self._advanced()[1]

    @property
    def q(self) -> np.ndarray:
        """The configuration q (nq,) [rad] at the end of the period (a position command)."""
        return self._advanced()[0]


class OnlineController:
    """A redundancy resolver in closed loop, one control period per :meth:`step`.

    Parameters
    ----------
    robot, task, trajectory, resolver : the parts (``trajectory(t)`` returns
        ``(x_d, ẋ_d, ẍ_d)``, each (m,); its ``dim``, when it has one, must be
        the task's).
    constraints : a :class:`ConstraintSet`, a list of constraints, or None;
        bound to ``robot`` here.
    dt : the control period [s].
    integrator : "zoh" or "euler": how :class:`ControlOutput` integrates the command.
    bounds : the divergence bounds on the command and the task error.

    Use: ``reset(q0, dq0)`` once (everything is checked there), then
    ``out = step(t, q, dq)`` every period; see the README for a 1 kHz loop.
    ``step`` keeps references to ``q`` and ``dq`` (no copy) until the next
    step: do not overwrite them in place meanwhile.
    """

    def __init__(self, robot: Robot, task: Task, trajectory: Callable[[float], tuple],
                 resolver: RedundancyResolver, *, constraints: ConstraintSet | list | None = None,
                 dt: float = 1e-3, integrator: str = "zoh", bounds: DivergenceBounds | None = None):
        if not isinstance(robot, Robot):
            raise InputError(f"robot must be a redres Robot, got {type(robot).__name__}")
        if not isinstance(resolver, RedundancyResolver):
            raise InputError(f"resolver must be a RedundancyResolver, got {type(resolver).__name__}")
        if isinstance(dt, bool) or not isinstance(dt, (float, int, numbers.Real)) or not (math.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive finite time [s], got {dt!r}")
        dim = getattr(trajectory, "dim", task.dim)
        if dim != task.dim:
            raise InputError(f"the trajectory has dimension {dim} but the task has {task.dim}")
        if integrator not in ("zoh", "euler"):
            raise InputError(f"integrator must be 'zoh' or 'euler', got {integrator!r}")
        if resolver.order not in (1, 2):
            raise InputError(f"resolver {resolver.name!r} declares order {resolver.order}; expected 1 or 2")
        bounds = DivergenceBounds() if bounds is None else bounds
        if not isinstance(bounds, DivergenceBounds):
            raise InputError(f"bounds must be a redres.loop.DivergenceBounds, got {type(bounds).__name__}")
        if not isinstance(constraints, ConstraintSet):
            constraints = ConstraintSet(constraints or [])
        constraints.bind(robot)
        for side, values in (("lower", constraints.lower), ("upper", constraints.upper)):
            bad = np.flatnonzero(np.isnan(values))
            if bad.size:
                raise NonFiniteError(f"the {side} threshold of {constraints.row_names[bad[0]]} is NaN "
                                     "(expected a number, or ±inf for no threshold)")
        self.robot, self.task, self.trajectory, self.resolver = robot, task, trajectory, resolver
        self.constraints, self.dt, self.integrator, self.bounds = constraints, float(dt), integrator, bounds
        self.problem = Problem(robot, task, constraints, self.dt)
        self.who = f"resolver {resolver.name!r} ({type(resolver).__module__}.{type(resolver).__qualname__})"
        #: the stage that raised, when a step failed (kinematics, task, trajectory, constraints, checks, resolver)
        self.stage = ""
        self.k = -1  # the sample of the last step (0 after reset's first step)
        self._build_buffers()
        self.input: StepInput | None = None  # set by reset
        self.output: ControlOutput | None = None
        self._sample: Callable = _not_reset
        self._command: Callable = _not_reset

    def _build_buffers(self) -> None:
        """What the resolver reads of the task and the trajectory, copied into one buffer per sample.

        One compiled pass (:func:`~redres.numerics.loop_terms.pack_step_terms`)
        fills it and returns the squared norms the checks read (numpy's
        concatenate for terms that are not float64 in C order); it is handed
        out as read-only views made once.
        """
        n, m = self.robot.n, self.task.dim
        self.m1 = getattr(self.task, "primary_dim", m)
        self.task_error = getattr(self.task, "error", None) or _vector_error  # duck-typed: a vector task
        self.terms = terms = np.empty(m * (n + 7))
        self.filled = terms[:m * (n + 6)]  # J (m, n), then x, J̇q̇, x_d, ẋ_d, ẍ_d, e (m,) each; ė last
        views = [terms[:m * n].reshape(m, n)] + [terms[m * (n + i):m * (n + i + 1)] for i in range(7)]
        self.de_out = terms[m * (n + 6):]  # writable, for ė
        for view in views:
            view.setflags(write=False)
        self.views = views
        e_in = views[6]
        self.e1_in = e_in if self.m1 == m else e_in[:self.m1]  # the main task's rows (level 1 of a stack)

    def reset(self, q0, dq0=None) -> None:
        """Start a run at (q0, q̇0): check them, the start inside every constraint, and reset the resolver.

        Parameters
        ----------
        q0 : configuration (nq,) [rad], or when nq ≠ nv the joint positions (n,).
        dq0 : velocity (n,) [rad/s], default zero.

        Raises
        ------
        InputError (and subclasses)
            A bad state, or a start outside a constraint.
        PluginError
            The resolver's reset raised an exception that is not a redres error.
        """
        self.start(*self.checked_start(q0, dq0))

    def checked_start(self, q0, dq0=None) -> tuple[np.ndarray, np.ndarray]:
        """(q0 (nq,), q̇0 (n,)) as fresh float arrays, checked as :meth:`reset` does, nothing reset."""
        robot, n = self.robot, self.robot.n
        q = robot.as_configuration(q0, "q0")
        dq = np.zeros(n) if dq0 is None else as_vector(dq0, n, "dq0")
        self.constraints.check_start(q, dq, 0.0)
        return q, dq

    def start(self, q: np.ndarray, dq: np.ndarray) -> None:
        """:meth:`reset` for a state the caller has checked (q (nq,), q̇ (n,) float arrays)."""
        J_in, x_in, drift_in, x_d_in, dx_d_in, ddx_d_in, e_in, de_in = self.views
        # one StepInput per run as well: its arrays are the views; t, q and q̇ are set per sample
        self.input = StepInput(0.0, q, dq, x_in, J_in, drift_in, x_d_in, dx_d_in, ddx_d_in, self.constraints,
                               e_in, de_in)
        self.output = ControlOutput(DoubleIntegrator(self.robot, self.resolver.order, self.dt, self.integrator,
                                                     self.bounds, q))
        self.k, self.stage = -1, ""
        self._sample, self._command = self._compile()
        try:
            self.resolver.reset(self.problem)
        except RedresError:
            raise
        except Exception as exc:
            raise PluginError(f"{self.who} raised {type(exc).__name__} in reset(): {exc} "
                              f"(at {error_location(exc)})", 0, 0.0) from exc

    def step(self, t: float, q: np.ndarray, dq: np.ndarray) -> ControlOutput:
        """The command for the state (q (nq,), q̇ (n,)) measured at time t [s].

        Returns the controller's :class:`ControlOutput` (overwritten by the next step).

        Raises
        ------
        NonFiniteError, DivergenceError
            A non-finite term, or a command or task error beyond the bounds.
        PluginError
            User code raised an exception that is not a redres error, or the
            resolver returned something other than a Command of shape (n,).
        """
        self.k = k = self.k + 1
        try:
            self._sample(k, t, q, dq)
            command, wall = self._command(k)
        except RedresError:
            raise
        except Exception as exc:
            part = self.who if self.stage == "resolver" else f"the {self.stage} stage"
            raise PluginError(f"{part} raised {type(exc).__name__}: {exc} (at {error_location(exc)})", k, t) from exc
        out = self.output
        out._set(command, wall, q, dq)  # type: ignore[union-attr]
        return out  # type: ignore[return-value]

    def loop_functions(self) -> tuple[Callable[[int, float, np.ndarray, np.ndarray], StepInput],
                                      Callable[[int], tuple[Command, float]]]:
        """``(sample, command)``, the two halves of :meth:`step` for a loop that runs code between them.

        ``sample(k, t, q, dq)`` (steps 1–4) returns the :class:`StepInput` the
        resolver will see; ``command(k)`` (step 5) returns ``(Command, wall [s])``
        for the last sample, checked. ``k`` is the sample's index (error
        messages; k = 0 checks the shapes). Both are bound at :meth:`reset`; a
        non-redres exception is raised as it is, with :attr:`stage` naming the part.
        """
        return self._sample, self._command

    def _compile(self):
        """The per-run closures of :meth:`loop_functions`: every part and buffer bound once (no lookups per step)."""
        robot, task, cs, dt = self.robot, self.task, self.constraints, self.dt
        s = self.input
        assert s is not None  # start() made it
        update, evaluate, trajectory, cs_evaluate, terms_finite = (robot.update, task.evaluate, self.trajectory,
                                                                   cs.evaluate, cs.terms_finite)
        task_error, filled, e1, m, n, m1 = self.task_error, self.filled, self.e1_in, task.dim, robot.n, self.m1
        emax = self.bounds.max_task_error
        emax2 = emax * emax
        J_in, dx_d_in, de_out, terms = self.views[0], self.views[4], self.de_out, self.terms
        concatenate, subtract, isfinite, clock = np.concatenate, np.subtract, math.isfinite, time.perf_counter
        vector_error = task_error is _vector_error or getattr(type(task), "error", None) is Task.error
        packed = [True]  # the compiled packing (float64, C-contiguous terms), decided at k = 0
        resolver_step, who, names = self.resolver.step, self.who, robot.joint_names
        second = self.resolver.order == 2
        bound = self.bounds.max_acceleration if second else self.bounds.max_velocity
        bound2 = bound * bound
        controller = self

        def sample(k: int, t: float, q: np.ndarray, dq: np.ndarray) -> StepInput:
            stage = "kinematics"
            try:
                update(q, dq)
                stage = "task"
                x, J, drift = evaluate()
                stage = "trajectory"
                x_d, dx_d, ddx_d = trajectory(t)
                stage = "constraints"
                cs_evaluate(q, dq, t)
                stage = "checks"
                if not terms_finite():
                    what = cs.nonfinite_term()
                    if what is not None:
                        raise NonFiniteError(f"{what} at t = {t:.6g} s")
                if k == 0:
                    _check_shapes(m, n, x, J, drift, x_d, dx_d, ddx_d)
                    packed[0] = _packable(J, x, drift, x_d, dx_d, ddx_d)
                if vector_error and packed[0]:  # e = x_d − x, ė = ẋ_d − J q̇ and the copies in one compiled pass
                    ee1, total = pack_step_terms(J, x, drift, x_d, dx_d, ddx_d, x, dq, True, m1, terms)
                    if not (ee1 <= emax2) or not isfinite(total):
                        _check_task(k, t, dt, x, J, drift, x_d, dx_d, ddx_d, e1, emax)
                else:
                    stage = "task"
                    e = task_error(x, x_d)  # the task-defined error: x_d − x for a position
                    stage = "checks"
                    if k == 0:
                        _check_shapes(m, n, e=e)
                        packed[0] = packed[0] and _packable(e)
                    if packed[0]:
                        ee1, total = pack_step_terms(J, x, drift, x_d, dx_d, ddx_d, e, dq, False, m1, terms)
                    else:  # the same copies through numpy (terms of another dtype or layout)
                        concatenate((J.ravel(), x, drift, x_d, dx_d, ddx_d, e), out=filled)
                        subtract(dx_d_in, J_in.dot(dq), out=de_out)
                        ee1, total = e1.dot(e1), filled.dot(filled)
                    if not (ee1 <= emax2) or not isfinite(total):
                        _check_task(k, t, dt, x, J, drift, x_d, dx_d, ddx_d, e1, emax)
            except BaseException:
                controller.stage = stage
                raise
            s.t, s.q, s.dq = t, q, dq
            return s

        def command(k: int) -> tuple[Command, float]:
            try:
                begin = clock()
                c = resolver_step(s)
                wall = clock() - begin
            except BaseException:
                controller.stage = "resolver"
                raise
            u = _command_value(c, n, who, k, s.t)
            if not (u.dot(u) <= bound2):
                check_command(k, s.t, u, bound, second, names)
            return c, wall

        return sample, command


def _packable(*arrays: np.ndarray) -> bool:
    """Whether :func:`~redres.numerics.loop_terms.pack_step_terms` takes these terms as they are (float64, C order)."""
    return all(a.dtype == np.float64 and a.flags.c_contiguous for a in arrays)


def _not_reset(*args):
    raise InputError("OnlineController: call reset(q0, dq0) before step()")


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
