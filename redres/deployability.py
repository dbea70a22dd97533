"""Would a real robot accept this motion? Acceleration, jerk and torque measured along a run.

From a run's logged samples (t, q, q̇, q̈; the q̈ of sample k is the command
applied from t_k to t_k+1) and the robot's :class:`~redres.limits.LimitProfile`:

- acceleration |q̈_k,j|, over the samples with a command;
- jerk |q̈_k+1,j − q̈_k,j| / (t_k+1 − t_k), from consecutive logged commands
  only (no jump from rest before the first one);
- torque τ_k = RNEA(q_k, q̇_k, q̈_k) (Pinocchio's recursive Newton–Euler,
  gravity included, inertias of the URDF);
- torque rate |τ_k+1,j − τ_k,j| / (t_k+1 − t_k).

Each becomes a ratio to its limit, the largest over steps (``acc_ratio``,
``jerk_ratio``, ``torque_ratio``, ``tau_rate_ratio``) and over joints too
(``acc_ratio_j1`` … per joint, 1-based), NaN where the profile has no such
limit. A run is ``deployable`` when it completed with every constraint kept
and its acceleration, jerk and torque ratios are within
:data:`VERDICT_TOLERANCES` of 1 (where the profile has them); the torque
rate is reported but is not part of the verdict.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .errors import InputError

__all__ = ["RATIOS", "VERDICT_TOLERANCES", "joint_torques", "jerk", "ratios", "deployable",
           "deployability_metrics", "ratio_columns"]

#: ratio column → the profile's limit it divides by.
RATIOS = {"acc_ratio": "acceleration", "jerk_ratio": "jerk", "torque_ratio": "torque",
          "tau_rate_ratio": "torque_rate"}
#: ratio column → how far above 1 it may be in a deployable run (the torque's: RNEA round-off on
#: identified inertias is far larger than a double's; the others are exact ratios of logged commands).
VERDICT_TOLERANCES = {"acc_ratio": 1e-6, "jerk_ratio": 1e-6, "torque_ratio": 1e-3}


def _commanded(t, q, dq, ddq) -> tuple[np.ndarray, ...]:
    """The samples with a finite state and command: (t (k,), q, q̇, q̈ (k, n))."""
    t, q, dq, ddq = (np.asarray(a, dtype=float) for a in (t, q, dq, ddq))
    n = ddq.shape[1] if ddq.ndim == 2 else -1
    if t.ndim != 1 or any(a.shape != (t.size, n) for a in (q, dq, ddq)):
        raise InputError(f"deployability needs t (N,) and q, dq, ddq (N, n) of the same N; got shapes "
                         f"{t.shape}, {q.shape}, {dq.shape}, {ddq.shape}")
    keep = np.isfinite(t) & np.isfinite(q).all(axis=1) & np.isfinite(dq).all(axis=1) & np.isfinite(ddq).all(axis=1)
    return t[keep], q[keep], dq[keep], ddq[keep]


def joint_torques(robot, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """τ (k, n) [N·m or N] = RNEA(q, q̇, q̈) per row, gravity included.

    ``q`` holds one position per joint (:meth:`~redres.kinematics.Robot.joint_positions`).
    """
    model = robot.model
    data = model.createData()  # the robot's own data is the control loop's
    tau = np.empty_like(ddq)
    for k in range(ddq.shape[0]):
        tau[k] = pin.rnea(model, data, robot.configuration(q[k]), dq[k], ddq[k])
    return tau


def jerk(t: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """(q̈_k+1 − q̈_k) / (t_k+1 − t_k) (k − 1, n) [rad/s³]: consecutive commands only."""
    return np.diff(ddq, axis=0) / np.diff(t)[:, None]


def _ratio(values: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """max_k |values_k,j| / limit_j (n,); NaN for a joint without limit, 0 without samples."""
    if values.shape[0] == 0:
        return np.where(np.isfinite(limit), 0.0, np.nan)
    return np.abs(values).max(axis=0) / limit  # NaN limit → NaN


def ratios(robot, t, q, dq, ddq, profile=None) -> dict[str, np.ndarray]:
    """Per-joint ratios (n,) of :data:`RATIOS` for a logged motion.

    ``profile`` defaults to ``robot.limits``; without one every ratio is NaN.
    Torques are computed only when the profile has a torque or torque-rate limit.
    """
    profile = robot.limits if profile is None else profile
    t, q, dq, ddq = _commanded(t, q, dq, ddq)
    n = ddq.shape[1]
    if profile is None:
        return {name: np.full(n, np.nan) for name in RATIOS}
    if len(profile.joints) != n:
        raise InputError(f"limit profile {profile.name!r} has {len(profile.joints)} joints, the motion {n}")
    out = {"acc_ratio": _ratio(ddq, profile.acceleration), "jerk_ratio": _ratio(jerk(t, ddq), profile.jerk)}
    if np.isfinite(profile.torque).any() or np.isfinite(profile.torque_rate).any():
        tau = joint_torques(robot, q, dq, ddq)
        out["torque_ratio"] = _ratio(tau, profile.torque)
        out["tau_rate_ratio"] = _ratio(jerk(t, tau), profile.torque_rate)
    else:
        out["torque_ratio"] = out["tau_rate_ratio"] = np.full(n, np.nan)
    return out


def _worst(per_joint: np.ndarray) -> float:
    """The largest finite-limit ratio over joints; NaN when no joint has the limit."""
    known = per_joint[~np.isnan(per_joint)]
    return float(known.max()) if known.size else float("nan")


def deployable(completed_and_kept: bool, worst: dict[str, float]) -> bool:
    """The verdict: completed with every constraint kept, and each ratio of the verdict within its tolerance.

    Every ratio of :data:`VERDICT_TOLERANCES` the profile has (not NaN) is at most 1 + its tolerance.
    """
    return bool(completed_and_kept) and all(
        np.isnan(worst[name]) or worst[name] <= 1.0 + tol for name, tol in VERDICT_TOLERANCES.items())


def ratio_columns(n: int) -> list[str]:
    """The column names :func:`deployability_metrics` gives for ``n`` joints."""
    return [*RATIOS, *(f"{name}_j{j + 1}" for name in RATIOS for j in range(n)), "deployable"]


def deployability_metrics(robot, t, q, dq, ddq, satisfied: bool, profile=None) -> dict:
    """The columns of a run: the ratios, worst over joints then per joint, and ``deployable``.

    The ratios are those of :data:`RATIOS`, then per joint ``<ratio>_j<J>``. ``satisfied``: the
    run completed with every constraint kept (:func:`redres.metrics.run_metrics`' ``satisfied``).

    ``deployable`` is None (no verdict) when the profile has none of the verdict's limits
    (``robot.limits`` is None and no ``profile`` is given, say).
    """
    profile = robot.limits if profile is None else profile
    per_joint = ratios(robot, t, q, dq, ddq, profile)
    worst = {name: _worst(values) for name, values in per_joint.items()}
    columns: dict = dict(worst)
    for name, values in per_joint.items():
        columns.update({f"{name}_j{j + 1}": float(v) for j, v in enumerate(values)})
    judged = profile is not None and any(np.isfinite(profile.limit(RATIOS[name])).any()
                                         for name in VERDICT_TOLERANCES)
    columns["deployable"] = deployable(satisfied, worst) if judged else None
    return columns
