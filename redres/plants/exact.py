"""``exact``: the paper's plant, the default. The controller sees the true state; the command is integrated exactly."""

from __future__ import annotations

import numpy as np

from ..bounds import DivergenceBounds
from ..kinematics import Robot
from .base import Plant
from .integration import DoubleIntegrator

__all__ = ["ExactPlant"]


class ExactPlant(Plant):
    """The perfect robot: measured state = true state, no delay, the double integrator (zero-order hold)."""

    name = "exact"
    description = "the perfect robot: the true state measured, the command integrated exactly (default)"
    exact_sensing = True

    def reset(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, dt: float, order: int, integrator: str,
              bounds: DivergenceBounds) -> None:
        """Start at (q0, q̇0)."""
        self.integrator = DoubleIntegrator(robot, order, dt, integrator, bounds, q0)

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The true state."""
        return q, dq

    def apply(self, k: int, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One period of the double integrator under ``u``."""
        return self.integrator.advance(k, t, q, dq, u)

    def stepper(self):
        """The integrator's own closure (:meth:`apply` without its call)."""
        return self.integrator.advance
