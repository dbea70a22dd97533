"""Set-up errors: method parameters that construct but cannot run, found before any row is computed.

A resolver may accept its parameters when it is built and refuse them only
when the run starts (e.g. ``{"kp": [1, 2]}``: a list where a number or a
vector of the task's size is needed). Every row of such a method would be an
error and count against it. :func:`check_setup` runs each method for one
step on the campaign's first scenario, in this process, before Dask starts;
a method that cannot even start is refused with :class:`InputError`.

What is *not* a set-up error, and left to the rows: a method that cannot
express a constraint or take the task (``unsupported``), one whose plugin is
missing (``unavailable``), a start the scenario makes infeasible, and any
numerical failure of the step (a back-end's, a divergence).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from redres.errors import (
    InfeasibleStartError,
    InputError,
    PluginError,
    RedresError,
    ResolverUnavailableError,
    SimulationError,
    UnsupportedConstraintError,
    UnsupportedTaskError,
)
from redres.resolver import make_resolver
from redres.simulate import simulate
from redres.study import MethodSpec

__all__ = ["check_setup", "setup_error"]

#: Errors that say something about the scenario or the method's scope, not its parameters.
_NOT_SETUP = (UnsupportedConstraintError, UnsupportedTaskError, ResolverUnavailableError, InfeasibleStartError)


def setup_error(spec: MethodSpec, inst) -> str | None:
    """Why ``spec`` cannot start on the scenario instance ``inst`` (one step), or None.

    A set-up error is an :class:`InputError` (a parameter refused at the start)
    or a :class:`PluginError` (the resolver's code raised, e.g. a numpy
    broadcasting error from a parameter of the wrong shape) in the first step.
    """
    try:
        resolver = make_resolver(spec.resolver, **spec.params)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            log = simulate(inst.robot, inst.task, inst.trajectory, resolver, inst.q0, constraints=inst.constraints,
                           dq0=inst.dq0, dt=inst.dt, duration=inst.dt)
    except _NOT_SETUP:
        return None
    except (InputError, PluginError) as exc:
        return f"{type(exc).__name__}: {exc}"
    except RedresError:
        return None
    except Exception as exc:  # a plugin's constructor
        return f"{type(exc).__name__}: {exc}"
    if log.status == "failed" and log.failed_step == 0 and log.error and log.error.startswith(
            tuple(c.__name__ for c in (InputError, *InputError.__subclasses__()))):
        return log.error
    return None


def check_setup(pair: tuple, seed: int, specs: Sequence[MethodSpec], duration: float | None) -> None:
    """Refuse (:class:`InputError`) the first method of ``specs`` that cannot start on scenario
    (``pair`` = (family, robot), ``seed``); nothing is computed or written."""
    family, robot = pair
    try:
        inst, _ = family.build(seed, robot)
    except Exception:  # a family's bug: every row will say so (a row per run, as before)
        return
    del duration  # one step: the simulated duration does not matter
    for spec in specs:
        try:
            why = setup_error(spec, inst)
        except SimulationError:  # pragma: no cover - simulate records these
            why = None
        if why is not None:
            raise InputError(f"method {spec.method!r} ({spec.resolver} with {spec.params}) cannot start on "
                             f"{family.name} / {robot} / seed {seed}: {why}; fix its parameters "
                             "(nothing was computed)")
