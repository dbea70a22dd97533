"""The plant interface: the robot's true state, what the controller measures of it, how a command moves it."""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from ..bounds import DivergenceBounds
from ..errors import InputError
from ..kinematics import Robot

__all__ = ["Plant", "nonnegative", "nonnegative_int"]


class Plant:
    """What a closed loop runs its controller against (see :mod:`redres.plants`).

    The loop holds the true state (q (nq,) [rad], q̇ (n,) [rad/s], read-only
    arrays), on which every verdict is computed; the plant maps it. A run
    calls :meth:`reset` once, then for each sample k :meth:`measure` (the
    state the controller sees; not called when ``exact_sensing``) and for each
    command the function :meth:`stepper` returned (by default :meth:`apply`:
    one period, the new true state). A plant keeps only its own state (a
    noise generator, a delay line).

    Subclasses set ``name``, ``description``, ``defaults`` (every parameter
    with its default: a name alone runs) and check their parameters in
    ``__init__`` (before any run starts), raising :class:`InputError`
    naming the parameter.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    defaults: ClassVar[dict[str, Any]] = {}
    #: measure() is always the true state itself: the loop evaluates each sample once
    exact_sensing: ClassVar[bool] = False
    #: per-period outputs the plant logs (name → what it is), each (n,) per sample; filled by :meth:`record`
    outputs: ClassVar[dict[str, str]] = {}

    def get_params(self) -> dict[str, Any]:
        """The parameters (JSON-compatible), defaults included."""
        return {key: getattr(self, key) for key in self.defaults}

    def params_json(self) -> str:
        """:meth:`get_params` as JSON with sorted keys (the campaign's ``plant_params``)."""
        return json.dumps(self.get_params(), sort_keys=True)

    def check_robot(self, robot: Robot) -> None:
        """Refuse a robot this plant cannot move, before any run (InputError naming the robot); default: none."""

    def record(self, outputs: dict[str, np.ndarray]) -> None:
        """Where to write :attr:`outputs`: one (N + 1, n) array per name, row k for the period from sample k.

        Called before :meth:`reset` by a caller that logs them (the default keeps nothing).
        """

    def model_swap(self) -> tuple[Callable[[], None], Callable[[], None]] | None:
        """``(to_true, to_nominal)`` when the true robot's kinematics differ from the controller's model.

        Called after :meth:`reset`. The loop evaluates each sample's verdicts
        (``on_sample``) after ``to_true()`` and the controller's sample after
        ``to_nominal()``, and restores the nominal model when the run ends.
        None (the default): the controller's model is the robot's.
        """
        return None

    def reset(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, dt: float, order: int, integrator: str,
              bounds: DivergenceBounds) -> None:
        """Start a run at (q0 (nq,), q̇0 (n,)), checked by the caller; ``order`` is the command's (1 or 2)."""
        raise NotImplementedError

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """What the controller sees at sample k of the true state (q, q̇): (q (nq,), q̇ (n,)), read-only."""
        raise NotImplementedError

    def apply(self, k: int, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The true state after one period from (q, q̇) under the command ``u`` (n,) computed at sample k (time t).

        Returns fresh read-only arrays (q (nq,), q̇ (n,)).

        Raises
        ------
        DivergenceError
            The new state beyond the divergence bounds.
        """
        raise NotImplementedError

    def stepper(self) -> Callable[[int, float, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
        """The function the loop calls each period, after :meth:`reset`: :meth:`apply` or an equivalent."""
        return self.apply

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.get_params().items())})"


def nonnegative(plant: str, key: str, value) -> float | list[float]:
    """``value`` as a finite real ≥ 0, or a list of them (one per joint); InputError naming ``key``."""
    items = value if isinstance(value, (list, tuple)) else [value]
    for item in items:
        if isinstance(item, bool) or not isinstance(item, numbers.Real) or not math.isfinite(item) or item < 0:
            raise InputError(f"plant {plant!r}: {key} must be a finite number ≥ 0 (or a list of them, "
                             f"one per joint), got {value!r}")
    if not items:
        raise InputError(f"plant {plant!r}: {key} must be a number ≥ 0 or a non-empty list, got {value!r}")
    return [float(v) for v in items] if isinstance(value, (list, tuple)) else float(value)


def nonnegative_int(plant: str, key: str, value) -> int:
    """``value`` as an integer ≥ 0 (2.0 is refused: a count of periods); InputError naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise InputError(f"plant {plant!r}: {key} must be an integer ≥ 0, got {value!r}")
    return int(value)
