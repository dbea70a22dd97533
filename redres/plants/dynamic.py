"""``dynamic``: the robot's rigid-body dynamics under a computed-torque joint controller, torques saturated.

Each control period [t_k, t_k + dt] is split into ``substeps`` sub-steps of
h = dt / substeps. The joint controller tracks the command integrated as
``exact`` would, the reference (q_ref, q̇_ref) (it starts at (q0, q̇0) and
is its own state: the plant's error does not reset it): for a second-order
command q̈_cmd, at time s into the period,

    q_ref(s) = q_ref,k ⊕ (s q̇_ref,k + ½ s² q̈_cmd),   q̇_ref(s) = q̇_ref,k + s q̈_cmd;

for a first-order command q̇_cmd, q_ref(s) = q_ref,k ⊕ s q̇_cmd, q̇_ref = q̇_cmd
and no feed-forward acceleration (q̈_cmd = 0 below). The torque is

    τ = M(q) (q̈_cmd + K_d (q̇_ref − q̇) + K_p (q_ref ⊖ q)) + h(q, q̇)

(one ``pin.rnea``: M a + h is RNEA at acceleration a), computed once per
period at its start and held (``torque_hold``, a joint controller at the
control rate) or recomputed wherever the integrator evaluates the dynamics
(every RK4 stage: perfect computed torque), then clipped at ± the robot's
torque limits (``saturate``). The plant moves under it with viscous
friction −b q̇ (``friction``, unknown to the controller):

    q̈ = ABA(q, q̇, τ − b q̇)   (``pin.aba``, the URDF's inertias),

integrated over each sub-step by the classical Runge–Kutta method (RK4),
as MuJoCo's RK4 integrator does. With perfect computed torque and no
saturation or friction the closed loop is q̈ = q̈_cmd + K_d ė + K_p e with
e = 0 at the start: q follows the reference, a polynomial in time that
RK4 integrates exactly (the ``exact`` plant up to round-off).
The controller measures the true state.

Torque limits: the robot's limit profile's (``robot.limits.torque``), and
for joints it has none, the model's effort limits (Pinocchio's
``effortLimit``: the URDF's ``effort``, Baxter's for the paper's arms, see
:mod:`redres.inertial`). A robot without inertias (every mass zero, or a
singular mass matrix), or with a joint without a torque limit while
``saturate`` is on, is refused before the run, naming it.

Logged per period (:attr:`DynamicPlant.outputs`): ``tau_applied`` (n,)
[N·m], the torque applied before friction (held: that torque; recomputed:
its mean over the period's evaluations).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..bounds import DivergenceBounds, check_state
from ..errors import InputError
from ..kinematics import Robot
from .base import Plant, nonnegative

__all__ = ["DynamicPlant", "torque_limits", "check_dynamics", "aba_substep"]

#: Pinocchio's effortLimit at or above this is "no limit" (a model built in code gets the largest double).
_NO_EFFORT = 1e300


def check_dynamics(plant: str, robot: Robot) -> None:
    """Refuse (InputError naming the robot) a robot whose inertias cannot give its dynamics."""
    model = robot.model
    masses = np.array([model.inertias[j].mass for j in range(1, model.njoints)])
    if not np.any(masses > 0):
        raise InputError(f"plant {plant!r}: robot {robot.name!r} has no inertias (every link's mass is 0); "
                         "its dynamics are unknown: give it inertial parameters (a URDF's <inertial>)")
    M = pin.crba(model, model.createData(), pin.neutral(model))
    try:
        np.linalg.cholesky(0.5 * (M + M.T))
    except np.linalg.LinAlgError:
        raise InputError(f"plant {plant!r}: robot {robot.name!r} has a singular mass matrix (links without "
                         "inertia); its dynamics are undefined: give every moving link inertial parameters") from None


def torque_limits(robot: Robot) -> np.ndarray:
    """Per joint (n,) [N·m]: the profile's torque limit, else the model's effort limit; NaN for none."""
    effort = np.array(robot.model.effortLimit, dtype=float)
    effort = np.where((effort > 0) & (effort < _NO_EFFORT), effort, np.nan)
    profile = robot.limits.torque if robot.limits is not None else np.full(robot.n, np.nan)
    return np.where(np.isfinite(profile), profile, effort)


def _bool(key: str, value) -> bool:
    if not isinstance(value, bool):
        raise InputError(f"plant 'dynamic': {key} must be true or false, got {value!r}")
    return value


class DynamicPlant(Plant):
    """Rigid-body dynamics (Pinocchio ABA) under computed torque, torque saturation and viscous friction.

    Parameters
    ----------
    kp : K_p [1/s²], one number or one per joint, ≥ 0 (default 400: with
        ``kd`` 40, a critically damped error of natural frequency 20 rad/s).
    kd : K_d [1/s], as ``kp`` (default 40).
    substeps : sub-steps per control period, an integer ≥ 1 (default 2: RK4 at 0.5 ms for a 1 kHz loop).
    friction : viscous friction b [N·m·s/rad], one number or one per joint,
        ≥ 0 (default 0.1, the order of a light arm's identified joint friction).
    saturate : clip the torque at the robot's limits (default true).
    torque_hold : compute the torque once per period and hold it (default
        true); false recomputes it at every sub-step (perfect computed torque).
    """

    name = "dynamic"
    description = ("rigid-body dynamics (Pinocchio ABA) under a computed-torque joint controller, torques "
                   "saturated at the robot's limits, viscous friction, sub-steps")
    defaults = {"kp": 400.0, "kd": 40.0, "substeps": 2, "friction": 0.1, "saturate": True, "torque_hold": True}
    exact_sensing = True
    outputs = {"tau_applied": "the joint torque the plant applied [N·m] (before friction)"}

    def __init__(self, kp=400.0, kd=40.0, substeps=2, friction=0.1, saturate=True, torque_hold=True):
        self.kp = nonnegative(self.name, "kp", kp)
        self.kd = nonnegative(self.name, "kd", kd)
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise InputError(f"plant {self.name!r}: substeps must be an integer ≥ 1, got {substeps!r}")
        self.substeps = substeps
        self.friction = nonnegative(self.name, "friction", friction)
        self.saturate = _bool("saturate", saturate)
        self.torque_hold = _bool("torque_hold", torque_hold)
        self._log: np.ndarray | None = None

    def _per_joint(self, key: str, n: int) -> np.ndarray:
        value = getattr(self, key)
        if isinstance(value, list) and len(value) != n:
            raise InputError(f"plant {self.name!r}: {key} has {len(value)} values, the robot has {n} joints "
                             "(give one number, or one per joint)")
        return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()

    def check_robot(self, robot: Robot) -> None:
        """Refuse a robot without inertias, or without a torque limit on a joint when ``saturate`` is on."""
        check_dynamics(self.name, robot)
        for key in ("kp", "kd", "friction"):
            self._per_joint(key, robot.n)
        if self.saturate:
            missing = np.flatnonzero(~np.isfinite(torque_limits(robot)))
            if missing.size:
                raise InputError(f"plant {self.name!r}: robot {robot.name!r} has no torque limit for joint "
                                 f"{robot.joint_names[missing[0]]!r} (neither its limit profile nor its model's "
                                 "effort limits): give it a profile with torque limits, or pass "
                                 '"saturate": false')

    def record(self, outputs: dict[str, np.ndarray]) -> None:
        """Log ``tau_applied`` into ``outputs["tau_applied"]`` (row k: the period from sample k)."""
        self._log = outputs.get("tau_applied")

    def reset(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, dt: float, order: int, integrator: str,
              bounds: DivergenceBounds) -> None:
        """Check the robot, start the reference at (q0, q̇0)."""
        self.check_robot(robot)
        self._advance = self._make_advance(robot, np.array(q0, dtype=float), np.array(dq0, dtype=float), dt,
                                           order, bounds)

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The true state."""
        return q, dq

    def apply(self, k: int, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One control period under the command ``u`` (module docstring)."""
        return self._advance(k, t, q, dq, u)

    def stepper(self):
        """The period's closure (every constant bound once)."""
        return self._advance

    def _physics(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, h: float, friction: np.ndarray) -> Callable:
        """``substep(q, q̇, s, force) → (q, q̇)``: one sub-step of h [s] from time s into the period, fresh arrays.

        ``force(q, q̇, s)`` is the joint torque (n,) at that state and time.
        """
        return aba_substep(robot, h, friction)

    def _make_advance(self, robot: Robot, q0: np.ndarray, dq0: np.ndarray, dt: float, order: int,
                      bounds: DivergenceBounds) -> Callable:
        model, data = robot.model, robot.model.createData()  # its own data: the robot's is the controller's
        n, flat, names = robot.n, robot.nq == robot.n, robot.joint_names
        kp, kd, b = (self._per_joint(key, n) for key in ("kp", "kd", "friction"))
        N = self.substeps
        h = dt / N
        substep = self._physics(robot, q0, dq0, h, b)
        limit = torque_limits(robot) if self.saturate else None
        hold, log, second = self.torque_hold, self._log, order == 2
        vmax, dmax = bounds.max_velocity, bounds.max_displacement
        ref = [q0.copy(), dq0.copy()]  # (q_ref, q̇_ref) at the period's start
        command = [np.zeros(n)]  # the period's command u
        travel = np.zeros(n)  # q ⊖ q0 summed in the tangent space (nq ≠ nv)
        applied, count = np.zeros(n), [0]  # the torques' sum over the period, their count (the logged mean)
        rnea, integrate, difference, clip = pin.rnea, pin.integrate, pin.difference, np.clip
        zero = np.zeros(n)

        def torque(q: np.ndarray, v: np.ndarray, s: float) -> np.ndarray:
            """τ = RNEA(q, q̇, q̈_cmd + K_d (q̇_ref(s) − q̇) + K_p (q_ref(s) ⊖ q)), saturated (module docstring)."""
            (q_r, v_r), u = ref, command[0]
            if second:
                step_r, vel_r, ff = s * v_r + (0.5 * s * s) * u, v_r + s * u, u
            else:
                step_r, vel_r, ff = s * u, u, zero
            e = (q_r + step_r - q) if flat else difference(model, q, integrate(model, q_r, step_r))
            tau = rnea(model, data, q, v, ff + kd * (vel_r - v) + kp * e)
            if limit is not None:
                tau = clip(tau, -limit, limit)
            np.add(applied, tau, out=applied)
            count[0] += 1
            return tau

        def advance(k: int, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            command[0] = u
            applied[:], count[0] = 0.0, 0
            if hold:
                held = torque(q, dq, 0.0)

                def force(q: np.ndarray, v: np.ndarray, s: float) -> np.ndarray:
                    return held
            else:
                force = torque
            v = dq
            for i in range(N):
                q_before = q
                q, v = substep(q, v, i * h, force)
                if not flat:
                    np.add(travel, difference(model, q_before, q), out=travel)
            if log is not None:
                log[k] = applied / count[0]
            q_r, v_r = ref
            if second:  # the reference at the period's end
                step = dt * v_r + (0.5 * dt * dt) * u
                ref[0], ref[1] = (q_r + step if flat else integrate(model, q_r, step)), v_r + dt * u
            else:
                ref[0], ref[1] = (q_r + dt * u if flat else integrate(model, q_r, dt * u)), u.copy()
            if not (v.dot(v) <= vmax * vmax):
                check_state(k, t, v, vmax, "q̇", "rad/s", "max_velocity", names)
            d = q - q0 if flat else travel
            if not (d.dot(d) <= dmax * dmax):
                check_state(k, t, d, dmax, "q − q0", "rad", "max_displacement", names)
            q.setflags(write=False)
            v.setflags(write=False)
            return q, v

        return advance


def aba_substep(robot: Robot, h: float, friction: np.ndarray) -> Callable:
    """``substep(q, q̇, s, force) → (q, q̇)``: one classical Runge–Kutta (RK4) step of h [s] from time s.

    Of q̈ = ABA(q, q̇, force(q, q̇, s) − b q̇), the force and the friction evaluated at every stage. Fresh arrays.
    """
    model = robot.model
    data = model.createData()
    aba, flat = pin.aba, robot.nq == robot.n
    h2, h6 = 0.5 * h, h / 6.0

    def plus(q: np.ndarray, step: np.ndarray) -> np.ndarray:
        return q + step if flat else pin.integrate(model, q, step)

    def substep(q: np.ndarray, v: np.ndarray, s: float, force: Callable) -> tuple[np.ndarray, np.ndarray]:
        a1 = aba(model, data, q, v, force(q, v, s) - friction * v)
        q2, v2 = plus(q, h2 * v), v + h2 * a1
        a2 = aba(model, data, q2, v2, force(q2, v2, s + h2) - friction * v2)
        q3, v3 = plus(q, h2 * v2), v + h2 * a2
        a3 = aba(model, data, q3, v3, force(q3, v3, s + h2) - friction * v3)
        q4, v4 = plus(q, h * v3), v + h * a3
        a4 = aba(model, data, q4, v4, force(q4, v4, s + h) - friction * v4)
        return plus(q, h6 * (v + 2.0 * (v2 + v3) + v4)), v + h6 * (a1 + 2.0 * (a2 + a3) + a4)

    return substep
