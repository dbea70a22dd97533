"""Set-up errors: method parameters that construct but cannot run, found before any row is computed.

A resolver may accept its parameters when it is built and refuse them only
when a run starts (e.g. ``{"kp": [1, 2]}``: a list where a vector of the
task's size is needed, refused by ``reset``). Every row of such a method
would be refused the same way. :func:`check_setup` prepares each method on
the campaign's first scenario, in this process, before Dask starts: it builds
the resolver and goes through :func:`redres.simulate.simulate`'s checks and
the resolver's ``reset`` up to the first step, which it never takes (a plugin
that crashes its process in ``step`` crashes a worker, not the campaign).

A set-up error is an :class:`InputError` (a value refused) or a
:class:`PluginError` (the resolver's ``reset`` raised a non-redres
exception). What is *not* one, and left to the rows: a method that cannot
express a constraint or take the task (``unsupported``), one whose plugin is
missing (``unavailable``), a start the scenario makes infeasible.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence

from redres.errors import InputError, PluginError, RedresError
from redres.loop import LoopObserver
from redres.resolver import make_resolver
from redres.simulate import simulate
from redres.study import MethodSpec

__all__ = ["check_setup", "setup_error", "MAX_STEPS"]

#: simulate's default ``max_steps``: the longest run a campaign can make.
MAX_STEPS: int = inspect.signature(simulate).parameters["max_steps"].default


class _Ready(Exception):
    """Raised by :class:`_StopBeforeFirstStep`: the set-up went through."""


class _StopBeforeFirstStep(LoopObserver):
    def on_start(self, problem, steps):  # after the resolver's reset, before any step
        raise _Ready


def setup_error(spec: MethodSpec, inst) -> str | None:
    """Why ``spec`` cannot start on the scenario instance ``inst``, or None (no step is taken)."""
    try:
        duration = inst.duration if inst.duration is not None else inst.trajectory.duration
        if not duration / inst.dt <= MAX_STEPS + 0.5:  # checked apart: a run's log is allocated whole
            return (f"InputError: duration {duration:g} s with dt = {inst.dt:g} s makes more than "
                    f"{MAX_STEPS:,} steps (simulate's max_steps)")
        resolver = make_resolver(spec.resolver, **spec.params)
        simulate(inst.robot, inst.task, inst.trajectory, resolver, inst.q0, constraints=inst.constraints,
                 dq0=inst.dq0, dt=inst.dt, duration=inst.dt, observers=(_StopBeforeFirstStep(),))
    except _Ready:
        return None
    except (InputError, PluginError) as exc:
        return f"{type(exc).__name__}: {exc}"
    except RedresError:  # unsupported, unavailable, an infeasible start: the rows say so
        return None
    return None  # pragma: no cover - the observer always stops the run


def check_setup(pair: tuple, seed: int, specs: Sequence[MethodSpec], duration: float | None) -> None:
    """Refuse (:class:`InputError`) the first method of ``specs`` that cannot start on scenario
    (``pair`` = (family, robot), ``seed``); nothing is computed or written."""
    family, robot = pair
    try:
        inst, _ = family.build(seed, robot)
    except Exception:  # a family's bug: every row will say so (a row per run, as before)
        return
    if duration is not None:
        inst.duration = duration
    for spec in specs:
        why = setup_error(spec, inst)
        if why is not None:
            raise InputError(f"method {spec.method!r} ({spec.resolver} with {spec.params}) cannot start on "
                             f"{family.name} / {robot} / seed {seed}: {why}; fix its parameters "
                             "(nothing was computed)")
