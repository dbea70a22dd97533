"""``gpm``: gradient projection method (Liégeois) at the acceleration level.

The control law (n joints, m task rows, all quantities per step):

    q̈  = J⁺ b + (I − J⁺J) q̈₀                                          (7)
    b  = ẍ_d − J̇q̇ + K_D ė + K_P e                                    CLIK (42)
    q̈₀ = −K_GPM ∇_q H(q) − sat_A(K_V ∇_q̇ H_v(q, q̇)) − K_N q̇

- ``J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹`` (m × n → n × m), λ² from the variable damping (13)
  with ``damping`` = λ_max (default 0: the pure pseudoinverse, as in the paper).
  It is evaluated as ``q̈ = q̈₀ + J⁺(b − J q̈₀)``, algebraically identical.
- ``H(q)`` is the joint-limit index of eq. (10),
  ``H = Σ_i ¼ (q_max,i − q_min,i)² / ((q_max,i − q_i)(q_i − q_min,i))``
  (dimensionless, 1 per joint at mid-range, → ∞ at a limit), with gradient
  ``∂H/∂q_i = ¼ R_i² (2q_i − q_max,i − q_min,i) / ((q_max,i − q_i)²(q_i − q_min,i)²)``
  [1/rad]. ``K_GPM`` = ``gain`` [rad²/s²], 10 as in the paper (K_GPM = 10 I).
- ``−K_N q̇`` (``null_damping`` = K_N [1/s], default 5) damps the self-motion:
  without it the projected gradient is a spring without a damper at the
  acceleration level and the self-motion oscillates undamped (the null-space
  component of q̇ is otherwise never dissipated).

Constraint translations (the heart of the comparison):

- :class:`~redres.constraints.JointPositionLimits`: its raw bounds
  ``.bounds = (q_min, q_max)`` enter (10) for the joints ``.index``; the
  Proposition-1 gain ``.gain`` is not used (GPM needs no virtual variable).
  Both bounds must be finite. Several blocks on one joint are intersected.
- :class:`~redres.constraints.JointVelocityLimits`: the shaping of Flacco,
  De Luca and Khatib (IEEE T-RO 2015, the velocity-level bounds of SNS)
  folded into an index of the same form (10), as the paper did for Table 4.
  Each step, with horizon T = ``horizon`` [s] and the acceleration bound
  A = ``max_acceleration`` [rad/s²] used only for the braking distance,

      Q̇_min = max{ (q_min − q)/T,  q̇_min,  −√(2A (q − q_min)) }
      Q̇_max = min{ (q_max − q)/T,  q̇_max,   √(2A (q_max − q)) }

  (the position terms only for joints that also have position limits), and
  ``H_v = Σ_i ¼ (Q̇_max,i − Q̇_min,i)² / ((Q̇_max,i − q̇_i)(q̇_i − Q̇_min,i))``.
  Equivalently, this is (10) on the *predicted position* ``q + T q̇`` with the
  effective, state-dependent position bounds ``[q + T Q̇_min, q + T Q̇_max]``
  (that combine the position limits, the velocity limits over the horizon
  and the braking distance): index (10) is invariant under that affine
  change of variable. Its gradient is taken with respect to q̇ with the
  shaped bounds frozen at the current state,
  ``∂H_v/∂q̇_i = ¼ R_v,i² (2q̇_i − Q̇_max,i − Q̇_min,i)/((Q̇_max,i − q̇_i)²(q̇_i − Q̇_min,i)²)``
  [s/rad], and enters q̈₀ with gain K_V = ``velocity_gain`` [rad²/s³],
  saturated per joint at ±A: ``−clip(K_V ∇_q̇ H_v, −A, A)``. The saturation
  is part of the law, not of the command: H_v is a barrier in q̇, and at the
  acceleration level its stiffness (∝ 1/d³ near a bound) makes the explicit
  dt = 1 ms update diverge within a few steps without it (observed: NaN
  at t ≈ 4 s on Table 4 for every K_N tried).
  The position index (10) is kept alongside (it is the Table 3 law).
  Velocity bounds must be finite and q̇_min < q̇_max.
- Every other position-type block (kind ``POSITION`` of
  :class:`~redres.constraints.ConstraintKind`: a sphere, a distance, a
  user's f(q)): a *repulsive index* per row, read from the evaluated terms
  (``f = τ/k``, ``∇f = A``) so that a new position-type block needs no edit
  here. A two-sided row uses (10) on f; a one-sided row, with d the distance
  of f to its finite threshold (floored at ``distance_floor``), uses
  ``H_i = ρ_i / d`` (``∂H_i/∂f = ∓ρ_i/d²``), ρ_i the row's distance at the
  first step (so H_i = 1 there, as (10) at mid-range). They enter q̈₀ as
  ``−K_GPM Σ_i (∂H_i/∂f_i) ∇f_i``, with the joint-limit index. This is an
  extension of ours (the paper's GPM has only (10)); like the rest of GPM it
  steers and carries no guarantee.
- :class:`~redres.constraints.FunctionConstraint` (kind ``GENERAL``): not
  expressible in this baseline (``supports()`` returns False; the run is
  refused with :class:`~redres.errors.UnsupportedConstraintError`, the paper's "—").

Outside a bound (discrete time can overshoot) (10) is not defined; every
distance to a bound is floored at ``distance_floor`` (in the units of the
bounded variable: rad, or rad/s for H_v) and the numerator is written
``d_lo − d_hi`` (which equals ``2q − q_max − q_min`` inside), so the gradient
stays finite and points back inside. The index value uses the same floored
distances.

GPM gives no guarantee: it only pushes the self-motion away from the limits.

Diagnostics: ``sigma_min`` (smallest eigenvalue of JJᵀ), ``damping`` (λ²),
``index`` (H), ``velocity_index`` (H_v, 0 without velocity limits),
``repulsive_index`` (Σ H_i of the position-type rows, only when there are some),
``null_accel_norm`` (‖q̈₀‖ before projection).
"""

from __future__ import annotations

import numpy as np

from redres.constraints import ConstraintKind
from redres.errors import ConstraintError
from redres.numerics.linalg import damped_least_norm
from redres.resolver import Command, Problem, RedundancyResolver, StepInput, clik_acceleration
from redres.tunables import CLIK_GAINS, Tunable
from redres.validation import check_gain, gain_vector, positive_number

from .kernels import null_acceleration_into

__all__ = ["GPMResolver", "joint_limit_index", "shaped_velocity_bounds"]


def joint_limit_index(x: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      floor: float = 1e-4) -> tuple[float, np.ndarray]:
    """Index (10) and its gradient for variables ``x`` in ``[lower, upper]`` (all (k,)).

    Returns ``(H, ∂H/∂x)``. Distances to the bounds are floored at ``floor``
    (see the module docstring), so the result is finite everywhere.
    """
    d_lo = np.maximum(x - lower, floor)
    d_hi = np.maximum(upper - x, floor)
    r2 = 0.25 * (upper - lower) ** 2
    prod = d_lo * d_hi
    H = float(np.sum(r2 / prod))
    grad = r2 * (d_lo - d_hi) / (prod * prod)
    return H, grad


def shaped_velocity_bounds(q, dq_min, dq_max, q_min, q_max, horizon: float, max_acceleration: float):
    """Flacco's velocity bounds (k,): combine position limits (over ``horizon`` [s]
    and with the braking distance at ``max_acceleration`` [rad/s²]) and velocity limits.

    ``q_min``/``q_max`` may be ±inf (no position limit on that joint).
    """
    with np.errstate(invalid="ignore"):
        lo_room = np.maximum(q - q_min, 0.0)
        hi_room = np.maximum(q_max - q, 0.0)
        lo = np.maximum(np.maximum((q_min - q) / horizon, dq_min), -np.sqrt(2.0 * max_acceleration * lo_room))
        hi = np.minimum(np.minimum((q_max - q) / horizon, dq_max), np.sqrt(2.0 * max_acceleration * hi_room))
    return lo, hi


class GPMResolver(RedundancyResolver):
    """Acceleration-level gradient projection with the joint-limit index (10).

    Keyword-only parameters:

    - ``kp``, ``kd``: CLIK gains (paper: 15, 7), scalars or (m,).
    - ``gain``: K_GPM ≥ 0 on ∇H (paper: 10).
    - ``null_damping``: K_N ≥ 0 [1/s] on q̇ in the null space (default 5).
    - ``velocity_gain``: K_V ≥ 0 on ∇_q̇ H_v (default 10, used only with
      velocity limits).
    - ``horizon``: T > 0 [s] of the shaping (default 0.1).
    - ``max_acceleration``: A > 0 [rad/s²] for the braking distance of the
      shaping (default 10).
    - ``distance_floor``: > 0, floor of the distances to the bounds (1e-4).
    - ``damping``, ``damping_threshold``: λ_max ≥ 0 and ε > 0 of (13) for J⁺,
      on the eigenvalues of JJᵀ like :mod:`redres_baselines.ln` (default off).
    """

    name = "gpm"
    order = 2
    constraint_kinds = frozenset((ConstraintKind.JOINT_POSITION, ConstraintKind.JOINT_VELOCITY,
                                  ConstraintKind.POSITION))
    description = "Gradient projection (Liegeois) of the joint-limit index (10), acceleration level"
    tunables = (*CLIK_GAINS, Tunable("gain", 0.1, 100.0, "log"), Tunable("null_damping", 0.1, 50.0, "log"),
                Tunable("velocity_gain", 0.1, 100.0, "log"), Tunable("horizon", 0.01, 1.0, "log"))
    enforces_constraints = False  # steers away from the limits by a gradient; nothing stops a joint

    def __init__(self, *, kp=15.0, kd=7.0, gain: float = 10.0, null_damping: float = 5.0,
                 velocity_gain: float = 10.0, horizon: float = 0.1, max_acceleration: float = 10.0,
                 distance_floor: float = 1e-4, damping: float = 0.0, damping_threshold: float = 1e-6):
        positive_number(gain, "gpm: gain (K_GPM)", allow_zero=True)
        positive_number(null_damping, "gpm: null_damping (K_N)", allow_zero=True)
        positive_number(velocity_gain, "gpm: velocity_gain (K_V)", allow_zero=True)
        positive_number(horizon, "gpm: horizon [s]")
        positive_number(max_acceleration, "gpm: max_acceleration [rad/s^2]")
        positive_number(distance_floor, "gpm: distance_floor")
        positive_number(damping, "gpm: damping (lambda_max)", allow_zero=True)
        positive_number(damping_threshold, "gpm: damping_threshold")
        self.kp, self.kd = check_gain(kp, "gpm: kp"), check_gain(kd, "gpm: kd")
        self.gain, self.null_damping, self.velocity_gain = float(gain), float(null_damping), float(velocity_gain)
        self.horizon, self.max_acceleration = float(horizon), float(max_acceleration)
        self.distance_floor = float(distance_floor)
        self.damping, self.damping_threshold = float(damping), float(damping_threshold)

    def reset(self, problem: Problem) -> None:
        super().reset(problem)
        m, _n = problem.task.dim, problem.robot.n
        self._kp = gain_vector(self.kp, m, "gpm: kp")
        self._kd = gain_vector(self.kd, m, "gpm: kd")
        boxes = problem.constraints.joint_boxes()
        qlo, qhi, vlo, vhi = boxes.q_lower, boxes.q_upper, boxes.dq_lower, boxes.dq_upper
        has_q, has_v = boxes.has_position, boxes.has_velocity
        names = problem.robot.joint_names
        for kind, has, lo, hi in (("position", has_q, qlo, qhi), ("velocity", has_v, vlo, vhi)):
            bad = np.flatnonzero(has & ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo)))
            if bad.size:
                j = int(bad[0])
                raise ConstraintError(
                    f"gpm: the {kind} limits of joint {names[j]!r} are [{lo[j]}, {hi[j]}]; index (10) "
                    f"needs finite bounds with lower < upper"
                )
        self._iq = np.flatnonzero(has_q)
        self._ddq0 = np.zeros(has_q.size)  # q̈₀, filled by the compiled form of null_acceleration each step
        self._iv = np.flatnonzero(has_v)
        self._qlo, self._qhi = qlo[self._iq], qhi[self._iq]
        self._vlo, self._vhi = vlo[self._iv], vhi[self._iv]
        # position limits seen by the shaping of the velocity-limited joints (±inf if none)
        self._vqlo, self._vqhi = qlo[self._iv], qhi[self._iv]
        robot = problem.robot  # q (nq,) → one position per joint when continuous joints make nq ≠ nv
        self._positions = None if robot.vector_space else robot.joint_positions
        rows = problem.constraints.position_rows(joint_boxes=False)  # the joint boxes are shaped above
        self._prows, self._pgain, self._plo, self._phi = rows.rows, rows.gain, rows.lower, rows.upper
        self._rho: np.ndarray | None = None

    def repulsive_acceleration(self, s: StepInput) -> tuple[np.ndarray, float]:
        """``−K_GPM Σ_i (∂H_i/∂f_i) ∇f_i`` (n,) [rad/s²] of the position-type rows, and Σ H_i."""
        cs = s.constraints
        f, G = cs.tau[self._prows] / self._pgain, cs.A[self._prows]
        lo, hi, floor = self._plo, self._phi, self.distance_floor
        fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
        d = np.maximum(np.where(fin_lo, f - lo, np.where(fin_hi, hi - f, 1.0)), floor)
        if self._rho is None:
            self._rho = d.copy()
        two = fin_lo & fin_hi
        H = self._rho / d
        dH = np.where(fin_lo, -H / d, np.where(fin_hi, H / d, 0.0))
        if two.any():  # (10) on f, row by row
            d_lo, d_hi = np.maximum(f[two] - lo[two], floor), np.maximum(hi[two] - f[two], floor)
            r2 = 0.25 * (hi[two] - lo[two]) ** 2
            H[two] = r2 / (d_lo * d_hi)
            dH[two] = r2 * (d_lo - d_hi) / (d_lo * d_hi) ** 2
        H = np.where(fin_lo | fin_hi, H, 0.0)
        return -self.gain * (dH @ G), float(H.sum())

    def null_acceleration(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, float, float]:
        """q̈₀ (n,) of the module docstring, the index H and the velocity index H_v.

        ``q`` [rad], ``dq`` [rad/s], both (n,); q̈₀ in rad/s².
        """
        ddq0 = -self.null_damping * dq
        H = Hv = 0.0
        if self._iq.size:
            H, g = joint_limit_index(q[self._iq], self._qlo, self._qhi, self.distance_floor)
            ddq0[self._iq] -= self.gain * g
        if self._iv.size:
            iv = self._iv
            lo, hi = shaped_velocity_bounds(q[iv], self._vlo, self._vhi, self._vqlo, self._vqhi,
                                            self.horizon, self.max_acceleration)
            Hv, gv = joint_limit_index(dq[iv], lo, hi, self.distance_floor)
            a = self.max_acceleration
            ddq0[iv] -= np.clip(self.velocity_gain * gv, -a, a)
        return ddq0, H, Hv

    def step(self, s: StepInput) -> Command:
        J = s.J
        ddq0 = self._ddq0  # null_acceleration, compiled (redres_baselines.kernels)
        H, Hv = null_acceleration_into(s.q if self._positions is None else self._positions(s.q), s.dq, self._iq,
                                       self._qlo, self._qhi, self._iv, self._vlo, self._vhi, self._vqlo, self._vqhi,
                                       self.null_damping, self.gain, self.velocity_gain, self.horizon,
                                       self.max_acceleration, self.distance_floor, ddq0)
        extra = {}
        if self._prows.size:
            push, extra["repulsive_index"] = self.repulsive_acceleration(s)
            ddq0 = ddq0 + push
        b = clik_acceleration(s, self._kp, self._kd)
        correction, sigma, lam2 = damped_least_norm(J, b - J @ ddq0, threshold=self.damping_threshold,
                                                    damping_max=self.damping)
        ddq = ddq0 + correction  # = J⁺b + (I − J⁺J) q̈₀
        return Command(ddq, {
            "sigma_min": sigma, "damping": lam2, "index": H, "velocity_index": Hv, **extra,
            "null_accel_norm": float(np.sqrt(ddq0 @ ddq0)),
        })
