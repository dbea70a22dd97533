"""``model-error``: the robot's true kinematics differ from the controller's model, as after an imperfect calibration.

At :meth:`~ModelErrorPlant.reset` the plant draws, from a generator seeded
by ``seed``, one small rigid displacement per placement of the kinematic
chain and composes it on the right of the nominal placement:

    M_true = M_nominal · (R = exp(angle · ξ_r), p = scale · ξ_p),   ξ_r, ξ_p ~ N(0, I₃)

for every joint placement (a URDF joint's origin; for a DH chain the joint's
DH link ``Tz(d) Tx(a) Rx(α)``, so d and a move by about ``scale``) and then
every operational frame on a moving link (a DH chain's tool frame, which
holds its last DH link), in the model's order. Inertias are not perturbed.

The controller keeps the nominal model; the true state moves as under
``exact`` (joint space: the command's integration does not depend on link
lengths). The verdicts are the TRUE robot's: the loop evaluates each
sample's task error, margins and every metric on the perturbed model and
the controller's sample on the nominal one (:meth:`Plant.model_swap`), so a
method is judged by where the real end effector is. Zero ``scale`` and
``angle``: exactly ``exact``.

Cost: the swap writes the chain's placements into the model twice per
period (a few µs for a 7-joint arm).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..bounds import DivergenceBounds
from ..errors import InputError
from ..kinematics import Robot
from .base import Plant, nonnegative, nonnegative_int
from .exact import ExactPlant
from .integration import DoubleIntegrator

__all__ = ["ModelErrorPlant"]


def _size(key: str, value) -> float:
    size = nonnegative(ModelErrorPlant.name, key, value)
    if isinstance(size, list):
        raise InputError(f"plant 'model-error': {key} must be one number ≥ 0 (the σ of every placement's "
                         f"error), got {value!r}")
    return size


class ModelErrorPlant(Plant):
    """A calibration error: perturbed joint placements and tool frames, the verdicts on the true robot.

    Parameters
    ----------
    scale : σ of each placement's translation error per axis [m] (default
        1 mm, a realistic kinematic calibration error); ≥ 0.
    angle : σ of each placement's rotation error per axis [rad] (default
        1 mrad); ≥ 0.
    seed : seed of the draw, an integer ≥ 0 (a campaign gives each run its
        scenario's seed unless the parameters name one).

    After :meth:`reset`, :meth:`get_params` also holds ``drawn``: the largest
    translation [m] and rotation [rad] drawn, and per placement (joint or
    frame name) its ``[dx, dy, dz, rx, ry, rz]``.
    """

    name = "model-error"
    description = "the true robot's joint placements and tool frames perturbed (seeded, of a stated size)"
    defaults = {"scale": 1e-3, "angle": 1e-3, "seed": 0}

    def __init__(self, scale=1e-3, angle=1e-3, seed=0):
        self.scale = _size("scale", scale)
        self.angle = _size("angle", angle)
        self.seed = nonnegative_int(self.name, "seed", seed)
        self.drawn: dict | None = None
        self._swap: tuple[Callable[[], None], Callable[[], None]] | None = None

    def get_params(self) -> dict:
        """The parameters, and after :meth:`reset` what was drawn (``drawn``)."""
        params = super().get_params()
        if self.drawn is not None:
            params["drawn"] = self.drawn
        return params

    def reset(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, dt: float, order: int, integrator: str,
              bounds: DivergenceBounds) -> None:
        """Draw the perturbation (module docstring) and start at (q0, q̇0)."""
        self.integrator = DoubleIntegrator(robot, order, dt, integrator, bounds, q0)
        model, rng = robot.model, np.random.default_rng(self.seed)
        joints = list(range(1, model.njoints))
        frames = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.OP_FRAME and f.parentJoint > 0]
        count = len(joints) + len(frames)  # one row [dx, dy, dz, rx, ry, rz] per placement
        draws = np.hstack([self.scale * rng.standard_normal((count, 3)), self.angle * rng.standard_normal((count, 3))])
        errors = [pin.SE3(pin.exp3(d[3:]), d[:3]) for d in draws]
        nominal_joints = [model.jointPlacements[j].copy() for j in joints]
        nominal_frames = [model.frames[i].placement.copy() for i in frames]
        true_joints = [m * e for m, e in zip(nominal_joints, errors[:len(joints)], strict=True)]
        true_frames = [m * e for m, e in zip(nominal_frames, errors[len(joints):], strict=True)]
        names = [model.names[j] for j in joints] + [model.frames[i].name for i in frames]
        self.drawn = {"max_translation": float(np.abs(draws[:, :3]).max(initial=0.0)),
                      "max_angle": float(np.abs(draws[:, 3:]).max(initial=0.0)),
                      "placements": {name: [float(v) for v in d] for name, d in zip(names, draws, strict=True)}}
        placements, frame_list = model.jointPlacements, model.frames

        def put(joint_values: list, frame_values: list) -> Callable[[], None]:
            pairs = list(zip(joints, joint_values, strict=True))
            frame_pairs = list(zip(frames, frame_values, strict=True))

            def write() -> None:
                for j, m in pairs:
                    placements[j] = m
                for i, m in frame_pairs:
                    frame_list[i].placement = m

            return write

        self._swap = (put(true_joints, true_frames), put(nominal_joints, nominal_frames))

    def model_swap(self) -> tuple[Callable[[], None], Callable[[], None]] | None:
        """Write the true placements into the robot's model, or the nominal ones back."""
        return self._swap

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The true state (the joints are measured exactly; the model is what is wrong)."""
        return q, dq

    apply = ExactPlant.apply
    stepper = ExactPlant.stepper
