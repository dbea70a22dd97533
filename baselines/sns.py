"""``sns``: saturation in the null space (Flacco, De Luca, Khatib, IEEE T-RO 2015),
acceleration level, single task with task scaling.

Each step the joint limits are shaped into a box on the joint accelerations
``Q̈_min ≤ q̈ ≤ Q̈max`` (n,) [rad/s²], and the iterative SNS algorithm
(:func:`sns_solve`) finds q̈ with

    J q̈ = s ẍ_r − J̇q̇,    ẍ_r = ẍ_d + K_D ė + K_P e   (CLIK (42)),   s ∈ [0, 1]

inside the box: it starts from the least-norm solution, and while a joint
would leave its box it (i) computes the largest task scale s that the current
set of saturated joints allows and remembers the best one, (ii) saturates the
*most critical* joint (the one that limits s) at the bound it hits, removing
its column from J (J W, W = diag of 0/1) and feeding its saturated
acceleration q̈_N through the null space of the remaining joints,

    q̈ = q̈_N + (J W)⁺ (s ẍ_r − J̇q̇ − J q̈_N).

When a full solution exists with s = 1 it is returned; when the remaining
joints no longer span the task (rank (J W) < m) the best scaled solution met
so far is returned (``scale`` < 1: the task direction is kept, its magnitude
reduced; the drift J̇q̇ is compensated, not scaled, as in Flacco's
acceleration-level algorithm).

Constraint translation (the heart of the comparison). With T = dt (the
control step, from the problem), A = ``max_acceleration`` [rad/s²]
(default 10, about ten times the peak acceleration of the paper's Case I
trajectory, so it acts only as a physical safety bound and in the braking
distance):

- :class:`~redres.constraints.JointPositionLimits` (raw ``.bounds``; the
  Proposition-1 gain is not used): the double integrator reaches
  ``q + T q̇ + ½T² q̈`` after one step, so
  ``Q̈ ∈ [2(q_min − q − T q̇)/T², 2(q_max − q − T q̇)/T²]`` ("position" box);
  and the braking distance bounds the velocity
  ``−√(2A(q − q_min)) ≤ q̇ ≤ √(2A(q_max − q))``, used with the velocity limits.
- :class:`~redres.constraints.JointVelocityLimits`: over one step,
  ``Q̈ ∈ [(V_min − q̇)/T, (V_max − q̇)/T]`` with V the velocity limits
  intersected with the braking velocities above ("velocity" box).
- acceleration: ``Q̈ ∈ [−A, A]`` for every joint (``max_acceleration = inf``
  removes it and the braking term).
- The three boxes are intersected *with priority* position > velocity >
  acceleration: a lower-priority interval is clipped into the higher-priority
  one, so when they do not overlap the higher-priority bound wins (e.g. a
  joint that must brake harder than A to respect a position limit does so).
  The diagnostic ``bounds_conflict`` counts the joints where that happened.
  Several blocks on one joint are intersected first.
- Every block whose kind (:class:`~redres.constraints.ConstraintKind`) is not
  a joint box (task-space spheres, distances, any function of q or the
  general form): SNS is a joint-space method by design (it saturates joints
  one at a time), so these are not expressible here (``supports()`` is
  False: the run is refused with
  :class:`~redres.errors.UnsupportedConstraintError`). The generalized
  Cartesian SNS is not implemented.

Limits on the command (the datasheet's), when the problem has them
(:mod:`redres.command_bounds`): blocks of kind ``JOINT_ACCELERATION``,
``JOINT_JERK`` and ``JOINT_VIABILITY`` replace the shaped box above by the
discrete-time box of :func:`redres.command_bounds.viable_box`: the same
position and velocity terms, the viability term exact for the discrete plant
(instead of the braking velocity read at the current position), each joint's
own acceleration limit in place of A, and the jerk bound around the previous
command. Torque limits are rows coupling the joints, which SNS's saturation
of one joint at a time cannot express: a ``JOINT_TORQUE`` block is refused.

Infeasible steps (diagnostic ``fallback``): 0 = normal. 1 = no s ∈ [0, 1]
fits the box even with only the drift compensated (J q̈ = −J̇q̇ is not
reachable, e.g. while several joints brake); SNS is then re-run with the
drift scaled together with the task, J q̈ = s (ẍ_r − J̇q̇). 2 = that fails too:
the bounds are hard and the task is given up for the step, the last
iterate is projected on the box (reported, never silent).

Self-motion: as in LN (and in Flacco's basic algorithm) no secondary
acceleration is added by default; ``null_damping`` K_N [1/s] (default 0)
adds q̈₀ = −K_N q̇ in the null space of the unsaturated joints.

Diagnostics: ``scale`` (s), ``saturated`` ((n,) 1.0 for saturated joints),
``n_saturated``, ``iterations``, ``feasible`` (1.0 if the returned q̈ is in
the box), ``sigma_min`` (smallest eigenvalue of (J W)(J W)ᵀ at the returned
W), ``ddq_lower``/``ddq_upper`` (the shaped box), ``bounds_conflict``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from redres.command_bounds import CommandBounds
from redres.constraints import ConstraintKind
from redres.numerics.lapack import eigmin_sym, solve
from redres.resolver import Command, Problem, RedundancyResolver, StepInput, clik_acceleration
from redres.tunables import CLIK_GAINS, Tunable
from redres.validation import check_gain, gain_vector, positive_number

from .kernels import acceleration_bounds_into, inside_box, sns_solve_into

__all__ = ["SNSResolver", "SNSResult", "sns_solve", "sns_solve_compiled", "acceleration_bounds", "task_scaling"]


@dataclass
class SNSResult:
    """Output of :func:`sns_solve`: q̈ (n,), the scale s, the saturated mask (n,) and more."""

    ddq: np.ndarray
    scale: float
    saturated: np.ndarray
    iterations: int
    feasible: bool
    sigma_min: float | None  # None when the task was lost at the first iteration


def task_scaling(a: np.ndarray, c: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 free: np.ndarray, tol: float = 1e-12) -> tuple[float, int]:
    """Largest s ∈ [0, 1] with ``lower ≤ s a + c ≤ upper`` on the ``free`` joints.

    Returns ``(s, j)``: s = −1 when no s ∈ [0, 1] is feasible, j the most
    critical joint (the free joint whose bound limits s from above; −1 if none).
    """
    a, c, lo, hi = a[free], c[free], lower[free], upper[free]
    idx = np.flatnonzero(free)
    moving = np.abs(a) > tol
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = (lo - c) / a
        s2 = (hi - c) / a
    s_lo = np.where(moving, np.minimum(s1, s2), np.where((c >= lo - 1e-9) & (c <= hi + 1e-9), -np.inf, np.inf))
    s_hi = np.where(moving, np.maximum(s1, s2), np.where((c >= lo - 1e-9) & (c <= hi + 1e-9), np.inf, -np.inf))
    smin = max(0.0, float(np.max(s_lo))) if s_lo.size else 0.0
    if s_hi.size:
        k = int(np.argmin(s_hi))
        smax, j = float(s_hi[k]), int(idx[k])
    else:
        smax, j = np.inf, -1
    smax = min(smax, 1.0)
    if smin > smax + 1e-12:
        return -1.0, j
    return smax, j


def sns_solve(J: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
              offset: np.ndarray | None = None, ddq0: np.ndarray | None = None,
              rank_tol: float = 1e-10, tol: float = 1e-9) -> SNSResult:
    """The SNS algorithm with task scaling (single task, any level).

    Finds u (n,) with ``J u = s b + offset`` (J (m, n), b and offset (m,);
    offset defaults to 0), ``lower ≤ u ≤ upper`` (n,), s ∈ [0, 1] as large as
    the algorithm finds. ``ddq0`` (n,) is an optional secondary vector
    projected in the null space of the unsaturated joints. A joint is
    saturated when it would leave its box by more than ``tol``; the task is
    considered lost when the smallest eigenvalue of (J W)(J W)ᵀ drops below
    ``rank_tol``.
    """
    m, n = J.shape
    offset = np.zeros(m) if offset is None else offset
    free = np.ones(n, dtype=bool)
    uN = np.zeros(n) if ddq0 is None else ddq0.copy()  # saturated values / secondary term
    best = None  # (s, free, a, c, sigma)
    s_last: tuple[np.ndarray, np.ndarray, float] | None = None  # (a, c, sigma) of the last iterate
    rhs = np.empty((m, 2))
    for it in range(1, n + 2):
        JW = J * free
        M = JW @ JW.T
        sigma = eigmin_sym(M) if m else 0.0
        if sigma < rank_tol:
            break
        rhs[:, 0] = b
        rhs[:, 1] = offset - J @ uN
        Y = solve(M, rhs)
        P = JW.T @ Y  # (n, 2): (J W)⁺ b, (J W)⁺ (offset − J u_N)
        a = P[:, 0]
        c = uN + P[:, 1]  # saturated rows of (J W)⁺ are zero: they keep u_N
        u = a + c
        s_last = (a, c, sigma)
        if inside_box(u, lower, upper, tol):  # lower − tol ≤ u ≤ upper + tol
            return SNSResult(u, 1.0, ~free, it, True, sigma)
        s, j = task_scaling(a, c, lower, upper, free)
        if s >= 0.0 and (best is None or s > best[0]):
            best = (s, free.copy(), a, c, sigma)
        if j < 0 or not free[j]:
            break
        free[j] = False
        uN[j] = upper[j] if a[j] > 0 else lower[j]
    if best is not None:
        s, fr, a, c, sigma = best
        return SNSResult(s * a + c, s, ~fr, it, True, sigma)
    # no s ∈ [0, 1] was feasible for any saturation set tried: report it, with
    # the last iterate at zero scale (the caller decides what to do with it)
    if s_last is None:  # the task was lost at the first iteration
        u, sigma_last = (np.zeros(n) if ddq0 is None else ddq0.copy()), None
    else:
        u, sigma_last = s_last[1], s_last[2]
    return SNSResult(u, 0.0, ~free, it, False, sigma_last)


def sns_solve_compiled(J: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
                       offset: np.ndarray, ddq0: np.ndarray | None = None, rank_tol: float = 1e-10,
                       tol: float = 1e-9) -> SNSResult:
    """:func:`sns_solve` in one compiled call (:func:`~redres_baselines.kernels.sns_solve_into`), the step's form.

    The same iteration, products and LAPACK routines as the plain form (which
    ``tests/test_sns.py`` checks it against); ``offset`` (m,) is required.
    """
    n = J.shape[1]
    u, saturated = np.empty(n), np.empty(n, dtype=np.bool_)
    scale, iterations, feasible, sigma, lost = sns_solve_into(J, b, offset, lower, upper,
                                                              np.zeros(n) if ddq0 is None else ddq0, rank_tol, tol,
                                                              u, saturated)
    return SNSResult(u, scale, saturated, iterations, feasible, None if lost else sigma)


def acceleration_bounds(q, dq, q_min, q_max, dq_min, dq_max, dt: float, max_acceleration: float):
    """Flacco's shaped acceleration box (see the module docstring); all (n,), ±inf allowed.

    Returns ``(lower, upper, conflict)`` with ``conflict`` the mask of joints where
    a lower-priority box did not overlap a higher-priority one.
    """
    A = max_acceleration
    with np.errstate(invalid="ignore"):
        pos_lo = 2.0 * (q_min - q - dt * dq) / dt**2
        pos_hi = 2.0 * (q_max - q - dt * dq) / dt**2
        v_lo = np.maximum(dq_min, -np.sqrt(2.0 * A * np.maximum(q - q_min, 0.0)))
        v_hi = np.minimum(dq_max, np.sqrt(2.0 * A * np.maximum(q_max - q, 0.0)))
    vel_lo = (v_lo - dq) / dt
    vel_hi = (v_hi - dq) / dt
    # priority intersection: clip the lower-priority interval into the higher one
    # (np.clip(x, a, b) is minimum(maximum(x, a), b), written out: the ufuncs without its wrapper)
    lo = np.minimum(np.maximum(vel_lo, pos_lo), pos_hi)
    hi = np.minimum(np.maximum(vel_hi, pos_lo), pos_hi)
    conflict = (vel_lo > pos_hi) | (vel_hi < pos_lo)
    lo2 = np.minimum(np.maximum(-A, lo), hi)
    hi2 = np.minimum(np.maximum(A, lo), hi)
    conflict |= (-A > hi) | (A < lo)
    return lo2, hi2, conflict


class SNSResolver(RedundancyResolver):
    """Acceleration-level SNS with task scaling (Flacco et al. 2015).

    Keyword-only parameters: ``kp``, ``kd`` (CLIK gains, paper 15 and 7),
    ``max_acceleration`` A > 0 [rad/s²] (default 10; inf allowed),
    ``null_damping`` K_N ≥ 0 [1/s] (default 0), ``rank_tol`` > 0 (smallest
    admissible eigenvalue of (J W)(J W)ᵀ, default 1e-10), ``tol`` > 0 [rad/s²]
    (bound tolerance, default 1e-9).
    """

    name = "sns"
    order = 2
    #: joint-space by design
    constraint_kinds = frozenset((ConstraintKind.JOINT_POSITION, ConstraintKind.JOINT_VELOCITY,
                                  ConstraintKind.JOINT_VIABILITY, ConstraintKind.JOINT_ACCELERATION,
                                  ConstraintKind.JOINT_JERK))
    description = "Saturation in the null space (Flacco et al. 2015), acceleration level, task scaling"
    tunables = (*CLIK_GAINS, Tunable("max_acceleration", 1.0, 100.0, "log"), Tunable("null_damping", 0.0, 20.0))

    def __init__(self, *, kp=15.0, kd=7.0, max_acceleration: float = 10.0, null_damping: float = 0.0,
                 rank_tol: float = 1e-10, tol: float = 1e-9):
        positive_number(max_acceleration, "sns: max_acceleration [rad/s^2]", allow_inf=True)
        positive_number(null_damping, "sns: null_damping (K_N) [1/s]", allow_zero=True)
        positive_number(rank_tol, "sns: rank_tol")
        positive_number(tol, "sns: tol [rad/s^2]")
        self.kp, self.kd = check_gain(kp, "sns: kp"), check_gain(kd, "sns: kd")
        self.max_acceleration, self.null_damping = float(max_acceleration), float(null_damping)
        self.rank_tol, self.tol = float(rank_tol), float(tol)

    def reset(self, problem: Problem) -> None:
        super().reset(problem)
        m, _n = problem.task.dim, problem.robot.n
        self._kp = gain_vector(self.kp, m, "sns: kp")
        self._kd = gain_vector(self.kd, m, "sns: kd")
        boxes = problem.constraints.joint_boxes()
        self._qlo, self._qhi = boxes.q_lower, boxes.q_upper
        self._vlo, self._vhi = boxes.dq_lower, boxes.dq_upper
        self._dt = problem.dt
        robot = problem.robot  # q (nq,) → one position per joint when continuous joints make nq ≠ nv
        self._positions = None if robot.vector_space else robot.joint_positions
        self._command = CommandBounds.of(problem.constraints, robot, problem.dt)

    def step(self, s: StepInput) -> Command:
        conflict: int | np.ndarray  # joints in conflict: a count (the command's box) or a mask
        if self._command is not None:  # the datasheet's limits (module docstring)
            lower, upper, conflict = self._command.box(s.q, s.dq)
        else:
            q = s.q if self._positions is None else self._positions(s.q)
            n = s.dq.size  # acceleration_bounds, compiled (fresh arrays: the diagnostics keep them)
            lower, upper, mask = np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_)
            acceleration_bounds_into(q, s.dq, self._qlo, self._qhi, self._vlo, self._vhi, self._dt,
                                     self.max_acceleration, lower, upper, mask)
            conflict = mask
        full = clik_acceleration(s, self._kp, self._kd)  # ẍ_r − J̇q̇
        ref = full + s.Jdot_dq  # ẍ_r: the part that is scaled
        ddq0 = -self.null_damping * s.dq if self.null_damping else None
        res = sns_solve_compiled(s.J, ref, lower, upper, offset=-s.Jdot_dq, ddq0=ddq0, rank_tol=self.rank_tol,
                                 tol=self.tol)
        fallback = 0
        if not res.feasible:
            # even s = 0 (only the drift J̇q̇ compensated) fits no saturation set:
            # scale the drift with the task, J q̈ = s (ẍ_r − J̇q̇)
            fallback = 1
            res = sns_solve_compiled(s.J, full, lower, upper, offset=np.zeros(full.size), ddq0=ddq0,
                                     rank_tol=self.rank_tol, tol=self.tol)
            if not res.feasible:
                # the bounds are hard, the task is lost for this step: the last
                # iterate projected on the box (reported as fallback 2)
                fallback = 2
                res.ddq = np.clip(res.ddq, lower, upper)
        sat = res.saturated.astype(float)
        if self._command is not None:
            self._command.remember(res.ddq)
        return Command(res.ddq, {
            "scale": res.scale, "saturated": sat, "n_saturated": float(sat.sum()),
            "iterations": float(res.iterations), "feasible": float(res.feasible), "sigma_min": res.sigma_min,
            "ddq_lower": lower, "ddq_upper": upper, "bounds_conflict": float(np.sum(conflict)),
            "fallback": float(fallback),
        })
