"""The closed loop: an :class:`~redres.controller.OnlineController` against a plant, with observers.

Used by :func:`redres.simulate.simulate` (with a logging observer), the
benchmark (timing and profiling observers) and the campaigns. One run of
:func:`run_loop` covers the samples k = 0..N (t_k = k·dt); each sample is

1. the controller's evaluation (:meth:`~redres.controller.OnlineController.sample`:
   kinematics, task, trajectory, constraints, checks) at the plant's true
   state (q_k, q̇_k), then the observers' ``on_sample(k, s)``; the last
   sample (k = N) stops here;
   (under a plant whose true robot differs from the controller's model,
   ``model-error``, this evaluation uses the true robot's model: the task
   error, the margins and every verdict are the true robot's);
2. under a plant whose measurement is not the true state (``sensed``), the
   evaluation again at the measured state ``plant.measure(k, q_k, q̇_k)``, then the
   observers' ``on_measure``: the resolver sees only the measured state,
   the verdicts (margins, task error) come from the true one;
3. ``u = resolver.step(s)`` (:meth:`~redres.controller.OnlineController.command`),
   timed [s], then the observers' ``on_step``;
4. ``plant.apply(k, t_k, q_k, q̇_k, u)``: one period (the double integrator, see
   :mod:`redres.plants.integration`), the new true state.

Run safety: the controller's checks (a non-finite term raises
:class:`NonFiniteError`, a command beyond :class:`DivergenceBounds`
:class:`DivergenceError`, see :mod:`redres.controller`) and the plant's (a
state beyond the bounds: :class:`DivergenceError` with ``step`` the last
sample whose state is within bounds). The arrays handed to the resolver are
read-only views, overwritten at the next sample (the :class:`StepInput`
itself is one object per run). An exception from user code that is not a
redres error raises :class:`PluginError` naming the part, the exception and
the file:line where it was raised.

Any other redres error raised during the run is re-raised as
:class:`SimulationError` (step and time attached, the original chained; its
``kept`` is the last sample the observers saw: k, or k − 1 when sample k
itself could not be evaluated).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .bounds import DivergenceBounds
from .constraints import ConstraintSet
from .controller import OnlineController, error_location
from .errors import DivergenceError, PluginError, RedresError, SimulationError
from .kinematics import Robot
from .plants import ExactPlant, Plant
from .resolver import Command, Problem, RedundancyResolver, StepInput
from .tasks import Task

__all__ = ["DivergenceBounds", "LoopObserver", "run_loop", "drive", "error_location"]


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
        """Sample k evaluated (k = 0..N) at the plant's true state; under ``exact``, what the resolver sees."""

    def on_measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> None:
        """Sample k as the controller measured it, (q (nq,), q̇ (n,)).

        Called only under a plant whose measurement is not the true state
        (``on_sample`` then has the true state's sample).
        """

    def on_step(self, k: int, command: Command, wall: float) -> None:
        """The resolver returned ``command`` for sample k (checked) in ``wall`` seconds."""

    def on_end(self, k: int, error: BaseException | None) -> None:
        """The run ended at sample k, normally (``error`` None) or by ``error``."""


def _hooks(observers: Sequence[LoopObserver], name: str) -> tuple[Callable, ...]:
    base = getattr(LoopObserver, name)
    return tuple(getattr(o, name) for o in observers if getattr(type(o), name) is not base)


_DEFAULT_BOUNDS = DivergenceBounds()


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
    bounds: DivergenceBounds = _DEFAULT_BOUNDS,
    observers: Sequence[LoopObserver] = (),
    plant: Plant | None = None,
) -> None:
    """Run the closed loop for ``steps`` commands (samples 0..steps); see the module docstring.

    Builds the :class:`~redres.controller.OnlineController` of the parts and
    :func:`drive` s it against ``plant``.

    Parameters
    ----------
    robot, task, trajectory, resolver : the parts of the loop (``trajectory(t)``
        returns ``(x_d, ẋ_d, ẍ_d)``, each (m,)).
    constraints : a :class:`ConstraintSet` (bound to ``robot`` here).
    q0, dq0 : start configuration (nq,) and velocity (n,) [rad], [rad/s], finite
        (checked by the caller).
    dt : time step [s]; ``steps``: number of commands, ≥ 1.
    integrator : "zoh" or "euler" (second-order commands only).
    bounds : the divergence bounds.
    observers : :class:`LoopObserver` objects, called in order.
    plant : a :class:`~redres.plants.Plant` (default a fresh ``exact``).

    Raises
    ------
    DivergenceError, PluginError, SimulationError
        As described in the module docstring; every observer's ``on_end``
        still runs.
    """
    controller = OnlineController(robot, task, trajectory, resolver, constraints=constraints, dt=dt,
                                  integrator=integrator, bounds=bounds)
    drive(controller, ExactPlant() if plant is None else plant, q0, dq0, steps, observers=observers)


def drive(controller: OnlineController, plant: Plant, q0: np.ndarray, dq0: np.ndarray, steps: int, *,
          observers: Sequence[LoopObserver] = ()) -> None:
    """Run ``controller`` against ``plant`` from (q0 (nq,), q̇0 (n,)) for ``steps`` periods; see the module docstring.

    The start is checked by the caller (:meth:`OnlineController.reset` checks
    it); this resets the plant and the resolver.
    """
    dt = controller.dt
    q = np.array(q0, dtype=float)
    dq = np.array(dq0, dtype=float)
    q.setflags(write=False)
    dq.setflags(write=False)
    plant.reset(controller.robot, q, dq, dt, controller.resolver.order, controller.integrator, controller.bounds)
    apply = plant.stepper()
    swap = plant.model_swap()
    to_true, to_nominal = swap if swap is not None else (_nothing, _nothing)
    samplers, steppers = _hooks(observers, "on_sample"), _hooks(observers, "on_step")
    measurers = _hooks(observers, "on_measure")
    controller.start(q, dq)
    sample, command = controller.loop_functions()
    measure, exact = plant.measure, plant.exact_sensing
    problem: Problem = controller.problem
    k, kept, stage = 0, -1, "controller"
    error: BaseException | None = None
    for o in observers:
        o.on_start(problem, steps)
    try:
        for k in range(steps + 1):
            t = k * dt
            stage = "controller"
            to_true()  # the verdicts on the true robot (a plant with a model error)
            s = sample(k, t, q, dq)
            stage = "observer"
            for hook in samplers:
                hook(k, s)
            to_nominal()
            if not exact:  # the resolver sees the measured state; the observers get both
                stage = "plant"
                qm, dqm = measure(k, q, dq)
                stage = "observer"
                for mhook in measurers:
                    mhook(k, qm, dqm)
            kept = k
            if k == steps:
                break
            stage = "controller"
            if not exact:
                sample(k, t, qm, dqm)
            c, wall = command(k)
            stage = "observer"
            for hook in steppers:
                hook(k, c, wall)
            stage = "integration"
            q, dq = apply(k, t, q, dq, c.value)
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
        if stage == "controller":
            stage = controller.stage
        part = controller.who if stage == "resolver" else f"the {stage} stage"
        error = PluginError(f"{part} raised {type(exc).__name__}: {exc} (at {error_location(exc)})", k, k * dt)
        raise error from exc
    except BaseException as exc:  # KeyboardInterrupt: the observers learn of it, nothing is converted
        error = exc
        raise
    finally:
        to_nominal()
        for o in observers:
            o.on_end(k, error)


def _nothing() -> None:
    """The model swap of a plant whose true robot is the controller's model."""
