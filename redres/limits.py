"""Robot limit profiles: what a robot's joints accept, each limit with where it came from.

A :class:`LimitProfile` holds, per joint (velocity order, by name), the
position range [rad or m], and the symmetric velocity [rad/s], acceleration
[rad/s²], jerk [rad/s³], torque [N·m] and torque-rate [N·m/s] limits; NaN
where the limit is not known. ``sources`` says where each kind came from:

- :func:`urdf_profile`: the URDF's ``<limit>`` tags as Pinocchio reads them
  (position, ``velocity`` and ``effort``, the latter as the torque limit);
- a datasheet profile, built in: :data:`PANDA_DATASHEET`;
- the user: :class:`LimitProfile` with their own numbers (any other robot).

Inertias (for torques) come from the URDF through Pinocchio; the paper's DH
arms carry Baxter's inertias and effort limits (:mod:`redres.inertial`) but
no profile, so a study that needs limits for them must state its own.

A robot carries its profile as ``robot.limits`` (None when it has none):
:func:`redres.robots.load_urdf` attaches :func:`urdf_profile`,
:func:`with_datasheet` lays a datasheet over it, and
:func:`redres.robots.lock_joints` keeps the entries of the joints left.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["LimitProfile", "LIMIT_KINDS", "urdf_profile", "with_datasheet", "PANDA_DATASHEET", "DATASHEETS"]

#: The kinds of limit a profile holds (``position`` is the pair ``position_lower``/``position_upper``).
LIMIT_KINDS = ("position", "velocity", "acceleration", "jerk", "torque", "torque_rate")
_SYMMETRIC = LIMIT_KINDS[1:]


def _vector(value, n: int, what: str) -> np.ndarray:
    arr = np.full(n, np.nan) if value is None else np.array(value, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise InputError(f"limit profile: {what} must have one entry per joint ({n}), got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class LimitProfile:
    """Joint limits of a robot, each kind with its source.

    Parameters
    ----------
    joints : joint names (n,), in the robot's velocity order.
    position_lower, position_upper : (n,) [rad or m]; ±inf for a continuous joint, NaN unknown.
    velocity, acceleration, jerk, torque, torque_rate : (n,) symmetric limits > 0
        [rad/s, rad/s², rad/s³, N·m, N·m/s]; NaN where unknown. None: unknown for every joint.
    sources : kind → where it came from ("URDF", a datasheet's title, "user").
    name : a short name of the profile ("panda datasheet", "urdf", ...).

    Raises
    ------
    InputError
        Entries of the wrong size, a symmetric limit ≤ 0, a lower bound above its upper bound.
    """

    joints: tuple[str, ...]
    position_lower: Any = None  # array-like in, (n,) float ndarray after __post_init__
    position_upper: Any = None
    velocity: Any = None
    acceleration: Any = None
    jerk: Any = None
    torque: Any = None
    torque_rate: Any = None
    sources: Mapping[str, str] = field(default_factory=dict)
    name: str = "user"

    def __post_init__(self):
        if isinstance(self.joints, str) or not all(isinstance(j, str) and j for j in self.joints):
            raise InputError(f"limit profile: joints must be a sequence of names, got {self.joints!r}")
        joints = tuple(self.joints)
        if len(set(joints)) != len(joints) or not joints:
            raise InputError(f"limit profile: joint names must be distinct and at least one, got {joints!r}")
        object.__setattr__(self, "joints", joints)
        n = len(joints)
        for kind in ("position_lower", "position_upper", *_SYMMETRIC):
            object.__setattr__(self, kind, _vector(getattr(self, kind), n, kind))
        for kind in _SYMMETRIC:
            values = getattr(self, kind)
            bad = ~np.isnan(values) & ~(values > 0)
            if bad.any():
                j = int(np.flatnonzero(bad)[0])
                raise InputError(f"limit profile: {kind} limit of joint {joints[j]!r} must be > 0, got {values[j]}")
        lo, hi = self.position_lower, self.position_upper
        if (lo > hi).any():
            j = int(np.flatnonzero(lo > hi)[0])
            raise InputError(f"limit profile: joint {joints[j]!r} has position range [{lo[j]}, {hi[j]}]")
        object.__setattr__(self, "sources", dict(self.sources))

    def limit(self, kind: str) -> np.ndarray:
        """The (n,) limit of ``kind`` (one of :data:`LIMIT_KINDS` except ``position``)."""
        if kind not in _SYMMETRIC:
            raise InputError(f"limit kind must be one of {list(_SYMMETRIC)}, got {kind!r}")
        return getattr(self, kind)

    def has(self, kind: str) -> bool:
        """True when ``kind`` is known for every joint."""
        if kind == "position":
            return not (np.isnan(self.position_lower).any() or np.isnan(self.position_upper).any())
        return bool(np.isfinite(self.limit(kind)).all())

    def restrict(self, joints: Sequence[str]) -> LimitProfile:
        """The profile of the named joints only, in that order.

        Raises
        ------
        InputError
            A name the profile does not have (its names are listed).
        """
        missing = [j for j in joints if j not in self.joints]
        if missing:
            raise InputError(f"limit profile {self.name!r} has no joint {missing[0]!r}; it has {list(self.joints)}")
        index = [self.joints.index(j) for j in joints]
        return replace(self, joints=tuple(joints), **{k: getattr(self, k)[index] for k in (
            "position_lower", "position_upper", *_SYMMETRIC)})

    def describe(self) -> dict:
        """Kind → source of the kinds known for every joint (for reports)."""
        return {kind: self.sources.get(kind, "user") for kind in LIMIT_KINDS if self.has(kind)}


def urdf_profile(model) -> LimitProfile:
    """The limits a URDF gives, as Pinocchio reads them: position, velocity and effort (as torque).

    ``model`` is a :class:`redres.kinematics.Robot`. A zero velocity or effort
    (what Pinocchio reads for a missing attribute) is unknown (NaN).
    """
    lower, upper = model.position_limits()
    velocity = np.array(model.model.velocityLimit, dtype=float)
    effort = np.array(model.model.effortLimit, dtype=float)
    return LimitProfile(tuple(model.joint_names), lower, upper,
                        velocity=np.where(velocity > 0, velocity, np.nan),
                        torque=np.where(effort > 0, effort, np.nan),
                        sources={"position": "URDF", "velocity": "URDF", "torque": "URDF (effort)"},
                        name="urdf")


def with_datasheet(base: LimitProfile | None, sheet: LimitProfile) -> LimitProfile:
    """``base`` with every limit ``sheet`` knows replaced by the sheet's (joints matched by name).

    Joints of ``base`` the sheet does not name keep their values; the sources
    of the kinds the sheet gives become the sheet's.
    """
    if base is None:
        return sheet
    out = {k: getattr(base, k).copy() for k in ("position_lower", "position_upper", *_SYMMETRIC)}
    sources = dict(base.sources)
    for i, joint in enumerate(base.joints):
        if joint not in sheet.joints:
            continue
        j = sheet.joints.index(joint)
        for key in out:
            value = getattr(sheet, key)[j]
            if not np.isnan(value):
                out[key][i] = value
    for kind in LIMIT_KINDS:
        if kind in sheet.sources:
            sources[kind] = sheet.sources[kind]
    return LimitProfile(base.joints, **out, sources=sources, name=sheet.name)


_FRANKA = "Franka Emika Panda robot and interface specifications (datasheet)"

#: The Franka Emika Panda's joint limits, from "Franka Emika Panda robot and
#: interface specifications" (Franka Emika's datasheet of the robot and of its
#: Franka Control Interface): position [rad], velocity [rad/s], acceleration
#: [rad/s²], jerk [rad/s³], torque [N·m] and torque rate [N·m/s] of
#: ``panda_joint1`` … ``panda_joint7``. A command beyond them stops the robot
#: with a reflex error.
PANDA_DATASHEET = LimitProfile(
    tuple(f"panda_joint{i}" for i in range(1, 8)),
    position_lower=[-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
    position_upper=[2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
    velocity=[2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
    acceleration=[15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
    jerk=[7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
    torque=[87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
    torque_rate=[1000.0] * 7,
    sources={kind: _FRANKA for kind in LIMIT_KINDS},
    name="panda datasheet",
)

#: example-robot-data name → its built-in datasheet profile.
DATASHEETS: dict[str, LimitProfile] = {"panda": PANDA_DATASHEET}
