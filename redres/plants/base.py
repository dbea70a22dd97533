"""The plant interface: the robot's true state, what the controller measures of it, how a command moves it."""

from __future__ import annotations

import json
import math
import numbers
from typing import Any, ClassVar

import numpy as np

from ..bounds import DivergenceBounds
from ..errors import InputError
from ..kinematics import Robot

__all__ = ["Plant", "nonnegative", "nonnegative_int"]


class Plant:
    """What a closed loop runs its controller against (see :mod:`redres.plants`).

    A run calls :meth:`reset` once, then for each sample k: :meth:`measure`
    (the state the controller sees), and for each command :meth:`apply`
    (one period; it returns the new true state). The true state, on which
    every verdict is computed, is ``plant.q`` (nq,) [rad] and ``plant.dq``
    (n,) [rad/s] (read-only arrays, replaced at each period).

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

    q: np.ndarray
    dq: np.ndarray

    def get_params(self) -> dict[str, Any]:
        """The parameters (JSON-compatible), defaults included."""
        return {key: getattr(self, key) for key in self.defaults}

    def params_json(self) -> str:
        """:meth:`get_params` as JSON with sorted keys (the campaign's ``plant_params``)."""
        return json.dumps(self.get_params(), sort_keys=True)

    def reset(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, dt: float, order: int, integrator: str,
              bounds: DivergenceBounds) -> None:
        """Start a run at (q0 (nq,), q̇0 (n,)), checked by the caller; ``order`` is the command's (1 or 2)."""
        raise NotImplementedError

    def measure(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """What the controller sees at sample k: (q (nq,), q̇ (n,)), read-only."""
        raise NotImplementedError

    def apply(self, k: int, t: float, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply the command ``u`` (n,) computed at sample k (time t) for one period; the new (q, q̇).

        Raises
        ------
        DivergenceError
            The true state beyond the divergence bounds.
        """
        raise NotImplementedError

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
