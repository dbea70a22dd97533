"""Fixed-step simulation of a resolver against a plant (default the paper's): the closed loop plus a log.

The loop itself is :func:`redres.loop.drive`: an
:class:`~redres.controller.OnlineController` (kinematics, task, trajectory,
constraints, resolver, run safety) against a plant (:mod:`redres.plants`).
Under the default plant, ``exact``, the robot is a
double integrator (the paper's "low-level controller plus robot", Section
3.5): with the command held over a step (zero-order hold, ``integrator="zoh"``,
the default and exact for a double integrator),

    q_{k+1} = q_k + dt q̇_k + ½ dt² q̈_k,   q̇_{k+1} = q̇_k + dt q̈_k,

the sum taken with ``pin.integrate`` when a continuous joint makes nq ≠ nv
(the same step, exact on the joint's circle).

``integrator="euler"`` drops the ½ dt² q̈ term (explicit Euler); it exists to
measure how much the tracking error owes to the discretization (the paper
ran Simulink with an unnamed fixed-step solver).

A first-order resolver's q̇ command is applied as the velocity over the step:
``q_{k+1} = q_k + dt q̇_cmd``, ``q̇_{k+1} = q̇_cmd`` (its logged q̈ is the
difference quotient of the velocities).

The log holds one row per sample k = 0..N (t_N = duration): t, q (one
coordinate per joint, :meth:`~redres.kinematics.Robot.joint_positions`: a
continuous joint's angle), q̇, q̈ (the
command computed at that sample, NaN at the last), x, x_d, the task error e, the constraint
margins, every diagnostic the resolver returns, and the wall-clock time of
each resolver call [s]. A run that ends early (``failed``, ``diverged``)
keeps the samples 0..``failed_step``, all within the divergence bounds.

The log is a :class:`~redres.run_log.SimulationLog` (re-exported here) and
carries the run's record (:mod:`redres.run_record`); writing it to a file
is :mod:`redres.run_files`, replaying it :mod:`redres.replay`, which this
module never imports.
"""

from __future__ import annotations

import numbers
import time
from collections.abc import Sequence

import numpy as np

from .constraints import ConstraintSet
from .controller import OnlineController
from .errors import DivergenceError, InputError, PluginError, SimulationError
from .kinematics import Robot
from .loop import DivergenceBounds, LoopObserver, drive
from .plants import Plant, parse_plant
from .resolver import Command, RedundancyResolver, StepInput
from .run_log import SimulationLog
from .run_record import run_record
from .tasks import Task
from .tasks.stack import check_trajectory_rows
from .trajectories import Trajectory
from .validation import as_vector

__all__ = ["SimulationLog", "simulate", "DivergenceBounds", "MAX_STEPS"]

#: Default bound on the number of steps of one run (a 1 kHz loop for 2.8 h);
#: the log of a 7-joint run that long takes about 5 GB.
MAX_STEPS = 10**7


def _as_diag_array(value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise InputError(f"diagnostics must be scalars or vectors, got shape {arr.shape}")
    return arr


class _Logger(LoopObserver):
    """The loop observer that fills a :class:`SimulationLog` (preallocated, N + 1 rows)."""

    def __init__(self, log: SimulationLog, constraints: ConstraintSet, resolver: RedundancyResolver, dt: float):
        self.log, self.cs, self.dt = log, constraints, dt
        self.second = resolver.order == 2
        self.who = f"resolver {resolver.name!r}"
        self.rows = log.t.size
        self.dq = np.zeros(log.dq.shape[1])  # q̇ of the current sample: on_sample sets it before each step
        robot = constraints.robot
        self.positions = None if robot is None or robot.vector_space else robot.joint_positions

    def on_sample(self, k: int, s: StepInput) -> None:
        log, cs = self.log, self.cs
        q = s.q if self.positions is None else self.positions(s.q)  # one position per joint
        log.q[k], log.dq[k], log.x[k], log.x_d[k], log.e[k] = q, s.dq, s.x, s.x_d, s.e
        cs.margins(s.q, s.dq, s.t, out=log.margins[k])
        log.c[k], log.tau[k] = cs.c, cs.tau
        self.dq = s.dq

    def on_measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> None:
        log = self.log
        log.q_measured[k] = q if self.positions is None else self.positions(q)
        log.dq_measured[k] = dq

    def on_step(self, k: int, command: Command, wall: float) -> None:
        log = self.log
        log.step_time[k] = wall
        diagnostics = log.diagnostics
        for key, value in command.diagnostics.items():
            column = diagnostics.get(key)
            try:
                if column is None:  # first sight of this key: check it and allocate its column
                    column = diagnostics[key] = np.full((self.rows,) + _as_diag_array(value).shape, np.nan)
                column[k] = value
            except (InputError, TypeError, ValueError) as exc:
                raise PluginError(f"{self.who} returned diagnostic {key!r} = {value!r} that cannot be logged "
                                  f"as a scalar or a vector of fixed size: {exc}", k, k * self.dt) from exc
        u = command.value
        log.ddq[k] = u if self.second else (u - self.dq) / self.dt


def _time_value(value, what: str) -> float:
    """A time [s] given as a positive finite real number (not str, bool or None)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{what} must be a number of seconds, got {value!r} ({type(value).__name__})")
    value = float(value)
    if not (np.isfinite(value) and value > 0):
        raise InputError(f"{what} must be a positive finite time [s], got {value}")
    return value


def simulate(
    robot: Robot,
    task: Task,
    trajectory: Trajectory,
    resolver: RedundancyResolver,
    q0,
    *,
    constraints: ConstraintSet | list | None = None,
    dq0=None,
    dt: float = 1e-3,
    duration: float | None = None,
    record_failure: bool = True,
    integrator: str = "zoh",
    bounds: DivergenceBounds | None = None,
    max_steps: int = MAX_STEPS,
    observers: Sequence[LoopObserver] = (),
    plant: Plant | str | None = None,
) -> SimulationLog:
    """Run ``resolver`` on ``robot`` tracking ``trajectory`` with ``task``.

    Parameters
    ----------
    robot, task, trajectory, resolver : the set-up; the trajectory's dimension
        must be the task's.
    q0 : start configuration [rad]: (nq,), or when nq ≠ nv also the joint
        positions (n,) (a continuous joint's angle); ``dq0`` start velocity
        (n,) [rad/s], default zero.
    constraints : a :class:`ConstraintSet` or a list of constraints.
    dt : time step [s]; ``duration`` [s], default the trajectory's. Both real
        numbers (str, bool are refused); the run has round(duration / dt)
        steps, at least 1 and at most ``max_steps``.
    record_failure : a failure during the run ends it with status "failed" or
        "diverged" (else it is raised).
    integrator : "zoh" (exact for the double integrator) or "euler".
    bounds : :class:`DivergenceBounds` (default: the defaults documented there).
    observers : further :class:`~redres.loop.LoopObserver` objects, called after the log's.
    plant : a :class:`~redres.plants.Plant`, or ``NAME[:JSON]`` (:func:`redres.plants.parse_plant`);
        default ``exact``. The log's q, q̇, x, e and margins are the plant's true
        state; under a plant that does not measure it exactly, ``q_measured``
        and ``dq_measured`` hold what the controller saw; a plant's own outputs
        (``dynamic``'s applied torque) are in ``plant_outputs``.

    Returns
    -------
    SimulationLog

    Raises
    ------
    InputError
        Bad input, before the run starts (including a start beyond the bounds).
    PluginError
        The resolver (or other user code) raised a non-redres exception or
        returned something that is not a Command of shape (n,); always raised.
    SimulationError, DivergenceError
        A failure during the run when ``record_failure`` is False.
    """
    n = robot.n
    q = robot.as_configuration(q0, "q0")
    dq = np.zeros(n) if dq0 is None else as_vector(dq0, n, "dq0")
    dt = _time_value(dt, "dt")
    duration = trajectory.duration if duration is None else _time_value(duration, "duration")
    if trajectory.dim != task.dim:
        raise InputError(f"the trajectory has dimension {trajectory.dim} but the task has {task.dim}")
    if isinstance(task, Task):
        check_trajectory_rows(task, trajectory)
    if isinstance(max_steps, bool) or not isinstance(max_steps, numbers.Integral) or max_steps < 1:
        raise InputError(f"max_steps must be a positive integer, got {max_steps!r}")
    plant = parse_plant(plant)
    # integrator, order, bounds, constraints (bound here) and their thresholds checked by the controller
    controller = OnlineController(robot, task, trajectory, resolver, constraints=constraints, dt=dt,
                                  integrator=integrator, bounds=bounds)
    steps = round(duration / dt)
    if steps < 1 or steps > max_steps:
        raise InputError(
            f"duration {duration:g} s with dt = {dt:g} s makes {steps} steps; expected between 1 and "
            f"max_steps = {max_steps}" + (" (dt larger than the duration?)" if steps < 1 else "")
        )
    constraints = controller.constraints
    q, dq = controller.checked_start(q, dq)

    N = steps + 1
    m, r = task.dim, constraints.size
    log = SimulationLog(
        t=np.arange(N) * dt,
        q=np.full((N, n), np.nan),
        dq=np.full((N, n), np.nan),
        ddq=np.full((N, n), np.nan),
        x=np.full((N, m), np.nan),
        x_d=np.full((N, m), np.nan),
        e=np.full((N, m), np.nan),
        row_kinds=list(getattr(task, "row_kinds", ())),
        primary_dim=getattr(task, "primary_dim", None),
        margins=np.full((N, r), np.nan),
        c=np.full((N, r), np.nan),
        tau=np.full((N, r), np.nan),
        step_time=np.full(N, np.nan),
        lower=constraints.lower.copy(),
        upper=constraints.upper.copy(),
        constraint_names=list(constraints.row_names),
        constraint_families=list(constraints.row_families),
        settings={"dt": dt, "duration": duration, "integrator": integrator, "resolver": resolver.name,
                  **resolver.get_params(), "plant": plant.name, "plant_params": plant.get_params()},
        run=run_record(robot, task, constraints, dt=dt),
        continuous=[int(j) for j in np.flatnonzero(robot.continuous)],
    )
    if not plant.exact_sensing:
        log.q_measured, log.dq_measured = np.full((N, n), np.nan), np.full((N, n), np.nan)
    plant.check_robot(robot)
    log.plant_outputs = {name: np.full((N, n), np.nan) for name in plant.outputs}
    plant.record(log.plant_outputs)
    start = time.perf_counter()
    try:
        drive(controller, plant, q, dq, steps, observers=(_Logger(log, constraints, resolver, dt), *observers))
    except PluginError:
        raise
    except DivergenceError as exc:
        if not record_failure:
            raise
        _truncate(log, exc.step)
        log.ddq[exc.step] = np.nan
        log.status, log.error, log.failed_step, log.failed_time = "diverged", str(exc), exc.step, exc.t
    except SimulationError as exc:
        if not record_failure:
            raise
        _truncate(log, getattr(exc, "kept", exc.step))
        cause = exc.__cause__
        log.status, log.failed_step, log.failed_time = "failed", exc.step, exc.t
        log.error = f"{type(cause).__name__}: {cause}" if cause is not None else str(exc)
    log.loop_s = time.perf_counter() - start
    log.settings["plant_params"] = plant.get_params()  # with what the plant drew (model-error)
    return log


def _truncate(log: SimulationLog, k: int) -> None:
    """Keep the samples 0..k of a run that ended early."""
    for name in ("t", "q", "dq", "ddq", "x", "x_d", "e", "margins", "c", "tau", "step_time"):
        setattr(log, name, getattr(log, name)[: k + 1])
    if log.q_measured.size:
        log.q_measured, log.dq_measured = log.q_measured[: k + 1], log.dq_measured[: k + 1]
    log.diagnostics = {key: arr[: k + 1] for key, arr in log.diagnostics.items()}
    log.plant_outputs = {key: arr[: k + 1] for key, arr in log.plant_outputs.items()}
