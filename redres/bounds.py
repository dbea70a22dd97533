"""Divergence bounds and their checks: when a command or a state ends a run as ``diverged``.

Shared by the controller (:mod:`redres.controller`: the command q̈ or q̇, the
task error) and the plants (:mod:`redres.plants`: the state after a step).
Each check is a slow path, called only once a cheap reduction (a squared
norm) has exceeded its bound; it names the joint, the value and the bound.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np

from .errors import DivergenceError, InputError

__all__ = ["DivergenceBounds", "check_command", "check_state"]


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


def _first_beyond(values: np.ndarray, bound: float) -> int | None:
    bad = np.flatnonzero(~(np.abs(values) <= bound))
    return int(bad[0]) if bad.size else None


def _value_text(value: float, unit: str, bound: float, field: str) -> str:
    if not math.isfinite(value):
        return f"is {value} (not finite)"
    return f"is {value:.6g} {unit}, beyond the bound {bound:g} {unit} (DivergenceBounds.{field})"


def _joint(names: list[str], i: int) -> str:
    return repr(names[i]) if i < len(names) else str(i)


def check_command(k, t, u, bound, second, names) -> None:
    """Raise DivergenceError naming the first joint whose command |u_i| exceeds ``bound`` (if any)."""
    i = _first_beyond(u, bound)
    if i is None:
        return
    what, unit, field = ("q̈", "rad/s²", "max_acceleration") if second else ("q̇", "rad/s", "max_velocity")
    text = _value_text(u[i], unit, bound, field)
    raise DivergenceError(f"the command {what} of joint {_joint(names, i)} {text}", k, t)


def check_state(k, t, values, bound, what, unit, field, names) -> None:
    """Raise DivergenceError naming the first joint whose ``values`` exceed ``bound`` after step k (if any)."""
    i = _first_beyond(values, bound)
    if i is None:
        return
    raise DivergenceError(f"after this step, {what} of joint {_joint(names, i)} "
                          f"{_value_text(values[i], unit, bound, field)}", k, t)
