"""``sensed``: the double integrator seen through noisy, quantized encoders, its command delayed.

At each sample k the controller sees, per joint i,

    q̃_i = Δ_i · round((q_i + σ_q,i ξ) / Δ_i),   q̃̇_i = q̇_i + σ_q̇,i ξ'

with ξ, ξ' independent standard normal draws (one seeded generator per run:
the q draws, then the q̇ draws, at every sample), Δ the encoder resolution
(``quantization``; 0: none) and q_i the joint position (a continuous
joint's angle). The plant applies at period k the command computed at sample
k − ``delay``; over the first ``delay`` periods it keeps its start motion
(q̈ = 0 for a second-order command, q̇ = q̇0 for a first-order one). The true
state moves as under ``exact`` (:class:`~.integration.DoubleIntegrator`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ..bounds import DivergenceBounds
from ..errors import InputError
from ..kinematics import Robot
from .base import Plant, nonnegative, nonnegative_int
from .integration import DoubleIntegrator

__all__ = ["SensedPlant"]


class SensedPlant(Plant):
    """Measurement noise on q and q̇, encoder quantization of q, a delay of whole periods on the command.

    Parameters
    ----------
    noise_q : σ of the noise on each joint position [rad] (m for a prismatic
        joint): one number, or a list with one per joint; ≥ 0.
    noise_dq : σ of the noise on each joint velocity [rad/s]; as ``noise_q``.
    quantization : encoder resolution Δ [rad]: one number or one per joint;
        ≥ 0, 0 for none.
    delay : the command's delay, an integer number of periods ≥ 0.
    seed : seed of the noise generator, an integer ≥ 0 (a campaign gives
        each run its scenario's seed unless the parameters name one).
    """

    name = "sensed"
    description = "noisy (seeded Gaussian) and quantized joint measurements, a command delayed by whole periods"
    defaults = {"noise_q": 0.0, "noise_dq": 0.0, "quantization": 0.0, "delay": 0, "seed": 0}

    def __init__(self, noise_q=0.0, noise_dq=0.0, quantization=0.0, delay=0, seed=0):
        self.noise_q = nonnegative(self.name, "noise_q", noise_q)
        self.noise_dq = nonnegative(self.name, "noise_dq", noise_dq)
        self.quantization = nonnegative(self.name, "quantization", quantization)
        self.delay = nonnegative_int(self.name, "delay", delay)
        self.seed = nonnegative_int(self.name, "seed", seed)

    def _per_joint(self, key: str, n: int) -> np.ndarray:
        value = getattr(self, key)
        if isinstance(value, list) and len(value) != n:
            raise InputError(f"plant {self.name!r}: {key} has {len(value)} values, the robot has {n} joints "
                             "(give one number, or one per joint)")
        return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()

    def reset(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, dt: float, order: int, integrator: str,
              bounds: DivergenceBounds) -> None:
        """Start at (q0, q̇0) with a fresh generator seeded by ``seed`` and an empty delay line."""
        n = robot.n
        self.sigma_q, self.sigma_dq = self._per_joint("noise_q", n), self._per_joint("noise_dq", n)
        self.step_q = self._per_joint("quantization", n)
        self.quantized = np.flatnonzero(self.step_q > 0)
        self.robot, self.rng = robot, np.random.default_rng(self.seed)
        self.integrator = DoubleIntegrator(robot, order, dt, integrator, bounds, q0)
        self.hold = np.zeros(n) if order == 2 else np.array(dq0, dtype=float)  # applied while the line fills
        self.line: deque[np.ndarray] = deque()

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured (q̃, q̃̇) of the true (q, q̇) at sample k (module docstring)."""
        dq, j = dq.copy(), self.quantized
        noisy = self.sigma_q.any()
        if noisy or j.size:  # else q is read exactly (no round trip through the joint positions)
            p = np.array(self.robot.joint_positions(q), dtype=float)
            if noisy:
                p += self.sigma_q * self.rng.standard_normal(p.size)
            if j.size:
                p[j] = self.step_q[j] * np.round(p[j] / self.step_q[j])
            q = self.robot.configuration(p)
            q.setflags(write=False)
        if self.sigma_dq.any():
            dq += self.sigma_dq * self.rng.standard_normal(dq.size)
        dq.setflags(write=False)
        return q, dq

    def apply(self, k: int, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Queue ``u`` and apply the command of sample k − delay (the start motion before)."""
        if self.delay:
            self.line.append(u.copy())
            u = self.line.popleft() if len(self.line) > self.delay else self.hold
        return self.integrator.advance(k, t, q, dq, u)
