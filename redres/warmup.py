"""Build the compiled kernels at a moment of the user's choosing: ``redres warm-up``.

redres's hot loops are numba kernels compiled on first use and cached on disk
(``cache=True``: beside the installed package, or in ``NUMBA_CACHE_DIR``).
The first process on a machine that needs them pays the compile (about 25 s
on one core); later processes load them in milliseconds. Without a warm-up
that cost lands in whatever call needs a kernel first, which a forked or
time-limited caller takes for a hang. :func:`warm_up` compiles every kernel
now, by running each resolver a few steps on small scenarios of the core API
(the README's examples: a position task with joint limits, a pose, a task
stack, a dual arm, a distance constraint, rows that bind, limits on the command), so that the first
call of the API afterwards compiles nothing. A kernel only a rare branch
needs (e.g. dependent constraint rows, an active row of ``hqp``'s cascade)
may still be compiled when a run first reaches it, a few seconds once.

:func:`kernel_dispatchers` lists the kernels (every numba dispatcher defined
in redres's and redres_baselines' modules), so that a test can check that
the warm-up compiled them all.
"""

from __future__ import annotations

import importlib
import pkgutil
import time
import warnings
from collections.abc import Callable
from importlib import metadata

import numpy as np

__all__ = ["warm_up", "kernel_dispatchers", "compiled_signatures", "PACKAGES"]

#: The packages whose numba kernels :func:`warm_up` builds.
PACKAGES = ("redres", "redres_baselines")


def kernel_dispatchers() -> dict[str, object]:
    """Every numba dispatcher defined in :data:`PACKAGES` (``module.name`` → dispatcher).

    Imports every module of those packages (one that cannot be imported, e.g.
    for a missing optional dependency, is skipped). Helpers (a leading
    underscore, or ``inline="always"``) are compiled into the kernels that
    call them and left out.
    """
    from numba.core.registry import CPUDispatcher

    found: dict[str, object] = {}
    for package in PACKAGES:
        try:
            pkg = importlib.import_module(package)
        except ImportError:  # pragma: no cover - redres_baselines not installed
            continue
        names = [package] + [m.name for m in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}.")
                             if not m.name.endswith("__main__")]  # (running it would run the command line)
        for name in names:
            try:
                module = importlib.import_module(name)
            except Exception:  # an optional dependency missing: its kernels are not used either
                continue
            for attr, obj in vars(module).items():
                if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name and not attr.startswith("_") \
                        and obj.targetoptions.get("inline", "never") != "always":
                    found[f"{name}.{attr}"] = obj
    return found


def compiled_signatures() -> dict[str, int]:
    """How many signatures each kernel of :func:`kernel_dispatchers` has compiled (or loaded) so far."""
    return {name: len(d.signatures) for name, d in kernel_dispatchers().items()}  # type: ignore[attr-defined]


def _scenarios() -> list[tuple[str, Callable[[], tuple]]]:
    """(name, build) of the warm-up scenarios; build → (robot, task, trajectory, q0, constraints, duration)."""
    import redres

    q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])
    lower, upper = [-2.5, -1.7, -3.05, -1.57, -1.57, -1.05, -3.05], [2.5, 1.7, 3.05, 2.61, 1.57, 3.05, 3.05]

    def limits():
        return [redres.JointPositionLimits(lower, upper),
                redres.JointVelocityLimits([-0.5, -0.3, -1, -1, -1, -1, -1], [1, 1, 0.5, 1, 1, 1, 1])]

    def position():
        robot = redres.paper_arm()
        task = redres.FramePositionTask(robot, "tool")
        return robot, task, redres.QuinticCircle.through(task.value(q0), 0.3, duration=10.0), q0, limits()

    def pose():
        robot = redres.paper_arm()
        task = redres.FramePoseTask(robot, "tool")
        x0 = task.value(q0)
        ref = redres.pose_trajectory(redres.QuinticCircle.through(x0[:3], 0.1, duration=2.0),
                                     redres.HeldOrientation(x0[3:], duration=2.0))
        return robot, task, ref, q0, limits()

    def stack():
        robot, task, ref, q, cs = pose()
        both = redres.TaskStack([task, redres.PostureTask(robot)])
        held = redres.HeldTrajectory(np.array([0.3, -0.6, -1.0, 1.6, 0.5, 1.2, -0.2]), duration=2.0)
        return robot, both, redres.StackedTrajectory([ref, held]), q, cs

    def dual():
        robot = redres.paper_dual_arm()
        qd = np.concatenate([q0, q0 * np.array([-1, 1, -1, 1, -1, 1, -1])])
        task = redres.RelativePositionTask(robot, robot.frame_names[-2], robot.frame_names[-1])
        return robot, task, redres.QuinticCircle.through(task.value(qd), 0.05, duration=2.0), qd, []

    def distance():
        from redres.collision import Obstacle, add_obstacles, capsule_geometry, link_pairs

        robot, task, ref, q, cs = position()
        geometry = add_obstacles(capsule_geometry(robot), [Obstacle("ball", "sphere", (0.05,), (0.475, 0.41, 0.38))])
        avoid = redres.DistanceConstraint(geometry, link_pairs(geometry, "joint", ["ball"]), 0.03, rows=2)
        return robot, task, ref, q, [*cs, avoid]

    def binding():  # limits a hair from q0, a sphere around the tool: rows bind at once (the exact branches)
        robot, task, ref, q, _ = position()
        tool = task.value(q0)
        near = [redres.JointPositionLimits(q0 - 1e-3, q0 + 1e-3), redres.SphereConstraint("tool", tool, 0.3),
                redres.KeepOutSphere("tool", tool + np.array([0.0, 0.0, 0.2]), 0.05)]
        return robot, task, ref, q, near

    def command():  # limits on the command and viability rows (redres.command_bounds' compiled box)
        robot, task, ref, q, cs = position()
        return robot, task, ref, q, [*cs, redres.constraints.JointAccelerationLimits(10.0),
                                     redres.constraints.JointJerkLimits(5000.0),
                                     redres.constraints.ViabilityLimits(lower, upper, 10.0)]

    return [("position", position), ("pose", pose), ("stack", stack), ("dual arm", dual),
            ("distance", distance), ("binding rows", binding), ("command limits", command)]


def warm_up(progress: Callable[[str], None] | None = None, *, steps: int = 20) -> dict[str, float]:
    """Compile (or load from numba's cache) every kernel redres's resolvers use.

    Runs every installed resolver (its entry point; never one registered at
    run time) ``steps`` steps on each warm-up scenario
    (a run a resolver refuses, e.g. a stack it cannot take, is skipped: the
    point is the kernels, not the result).

    Parameters
    ----------
    progress : called with one line per scenario.
    steps : steps per run (the kernels are compiled at the first).

    Returns
    -------
    ``{"seconds": wall time, "kernels": number of kernels, "compiled": kernels with a signature}``.
    """
    import redres
    from redres.errors import RedresError
    from redres.resolver import ENTRY_POINT_GROUP

    start = time.perf_counter()
    dispatchers = kernel_dispatchers()
    # the installed resolvers only (entry points): one registered at run time is user code, not run here
    names = sorted({ep.name for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)})
    for label, build in _scenarios():
        for name in names:
            try:
                resolver = redres.make_resolver(name)
                robot, task, ref, q0, constraints = build()
                with warnings.catch_warnings(), np.errstate(all="ignore"):
                    warnings.simplefilter("ignore")
                    redres.simulate(robot, task, ref, resolver, q0, constraints=constraints, duration=steps * 1e-3)
            except RedresError:  # unsupported here, unavailable plugin...: nothing to compile for it
                continue
        if progress is not None:
            progress(f"warm-up: {label} ({time.perf_counter() - start:.1f} s)")
    compiled = sum(bool(getattr(d, "signatures", None)) for d in dispatchers.values())
    return {"seconds": time.perf_counter() - start, "kernels": len(dispatchers), "compiled": compiled}
