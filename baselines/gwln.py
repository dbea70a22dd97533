"""``gwln``: general weighted least norm (Xiang, Zhong, Wei, IEEE T-RO 2010), first order.

Every position-type constraint row i is a *virtual joint* ``q_v,i = H_i(q)``
that must stay in ``[h_lo,i, h_hi,i]`` (14). With ``G = ∂H/∂q`` (r, n) and
``K`` (n − r, n) an orthonormal basis of the null space of G, the
transformation (15)–(16) is

    q̇_v = T q̇,   T = [G; K]  (n, n),   T⁻¹ = [G⁺, Kᵀ]

(the completion by an orthonormal K makes ``K G⁺ = 0``, so ``[G⁺, Kᵀ]`` is the
exact inverse). The WLN of eq. (18) in virtual-joint space with first-order
CLIK, and the variable damping (13):

    J_v = J T⁻¹ (m, n)
    q̇_v = W⁻¹ J_vᵀ (J_v W⁻¹ J_vᵀ + λ² I)⁻¹ (ẋ_d + K_P e)        (18), (12)
    q̇  = T⁻¹ q̇_v                                    [rad/s], returned (order 1)

λ² = (1 − σ/ε) λ_max² when σ < ε (σ = smallest eigenvalue of J_v W⁻¹ J_vᵀ,
ε = ``damping_threshold``, λ_max = ``damping``), the convention of
:mod:`redres.vjwln`; default λ_max = 1e-6 as in the paper.

Weights (11) on the virtual joints (Chan–Dubey): with the criterion H_c of
(10) written on each virtual joint,

    w_i = 1 + |∂H_c/∂q_v,i|  if Δ|∂H_c/∂q_v,i| ≥ 0 (moving toward a limit), else 1,

Δ the change since the previous step (on the first step Δ = 0, so the
weight applies: the literal reading of (11)); the free rows (K) have w = 1.
For a two-sided row ``∂H_c/∂v = ¼ R² (2v − hi − lo)/((hi − v)²(v − lo)²)``;
for a one-sided row (one infinite threshold, e.g. the sphere) (10) has no
finite range, and we use its near-limit form ``H_c = ρ/(4 d)``,
``|∂H_c/∂v| = ρ/(4 d²)`` with d the distance to the finite threshold and ρ
(``one_sided_range``; default: the row's distance to its threshold at the
first step, so w = 1 + 1/(4ρ) there). Distances are floored at
``distance_floor`` (units of the virtual joint), keeping w finite when a
discrete step overshoots.

Constraint translations (the heart of the comparison), by the kind a block
declares (:class:`~redres.constraints.ConstraintKind`), never by its class:
every position-type block (``JOINT_POSITION`` or ``POSITION``) is a set of
virtual joints ``H = f = τ/k`` with ``G = A`` and the raw thresholds, so a
new position-type constraint needs no edit here. The Proposition-1 gains of
the constraint objects are *not* used for the motion (GWLN works on H
itself). The built-in blocks:

- :class:`~redres.constraints.JointPositionLimits`: one virtual joint per
  joint, ``H = q_j`` with the raw two-sided bounds ``.bounds``; G is a row
  selection (constant, T cached).
- :class:`~redres.constraints.SphereConstraint`: the block's own form, read
  from its terms (τ/k and A): ``H = radius − ‖p − centre‖ ≥ 0`` [m], the
  paper's distance form (50), ``G = −uᵀ J_p`` with u the unit direction from
  the centre. Within the block's ``center_tolerance`` of the centre (the run
  starts there) the block reports G = 0: a row with ``‖G_i‖ ≤ grad_tol``
  cannot be a coordinate of T, so it is set aside for that step (it is then
  at ≥ 98 % of its largest margin); counted in ``n_set_aside``. Whatever
  form the core uses, H = τ/k and G = A = ∂c/∂q̇ = ∂f/∂q hold for every
  Proposition-1 block, so GWLN follows it.
- :class:`~redres.constraints.PositionConstraint`: ``H = f(q)`` with its raw
  ``.bounds`` and its gradient.
- :class:`~redres.constraints.JointVelocityLimits`: a first-order method
  commands q̇ directly and q̇ is not a function of q, so it is not a virtual
  joint. ``velocity_limits="raise"`` (default) refuses the run
  (``supports()`` False). ``velocity_limits="scale"`` is a documented
  approximation: the computed q̇ is multiplied by the largest κ ∈ [0, 1] that
  puts it inside the velocity box (direction kept, the task slowed down;
  reported as ``velocity_scale``). No per-joint clipping.
- :class:`~redres.constraints.FunctionConstraint` (kind ``GENERAL``): not a
  function of q alone, unsupported.

r ≤ n is required (T must be square): more virtual joints raise
:class:`~redres.errors.UnsupportedConstraintError` (the run is reported
``unsupported``: GWLN cannot express the set-up); dependent gradient rows raise
:class:`~redres.errors.DependentConstraintsError`.

Diagnostics: ``sigma_min``, ``damping`` (λ²), ``weights`` (r,) (the w_i of
W_v, 1 for set-aside rows), ``n_set_aside``, ``velocity_scale`` (1 without
velocity limits).
"""

from __future__ import annotations

import numpy as np

from redres.constraints import Constraint, ConstraintKind
from redres.errors import DependentConstraintsError, UnsupportedConstraintError
from redres.numerics.linalg import damped_least_norm, pinv_null
from redres.resolver import Command, Problem, RedundancyResolver, StepInput, clik_velocity
from redres.tunables import Tunable
from redres.validation import check_gain, choice, gain_vector, positive_number

__all__ = ["GWLNResolver", "chan_dubey_gradient", "transformation"]


def chan_dubey_gradient(v, lower, upper, rho, floor: float = 1e-9) -> np.ndarray:
    """|∂H_c/∂v| (r,) of the criterion on the virtual joints (module docstring).

    ``v``, ``lower``, ``upper`` (±inf allowed), ``rho`` (used by one-sided rows): (r,).
    """
    fin_lo, fin_hi = np.isfinite(lower), np.isfinite(upper)
    d_lo = np.maximum(np.where(fin_lo, v - lower, 1.0), floor)
    d_hi = np.maximum(np.where(fin_hi, upper - v, 1.0), floor)
    two = fin_lo & fin_hi
    R2 = np.where(two, (np.where(two, upper - lower, 0.0)) ** 2 * 0.25, 0.0)
    g = np.zeros_like(v, dtype=float)
    g[two] = np.abs(R2[two] * (d_lo[two] - d_hi[two]) / (d_lo[two] * d_hi[two]) ** 2)
    lo_only = fin_lo & ~fin_hi
    hi_only = fin_hi & ~fin_lo
    g[lo_only] = rho[lo_only] / (4.0 * d_lo[lo_only] ** 2)
    g[hi_only] = rho[hi_only] / (4.0 * d_hi[hi_only] ** 2)
    return g


def transformation(G: np.ndarray, names=None) -> tuple[np.ndarray, np.ndarray]:
    """``(T, T⁻¹)`` of (16) for gradient rows G (r, n), r ≤ n; K orthonormal.

    Raises :class:`DependentConstraintsError` if the rows of G are dependent.
    """
    r, n = G.shape
    if r == 0:
        return np.eye(n), np.eye(n)
    Gpinv, null, rank, _ = pinv_null(G)
    if rank < r:
        who = f" ({names})" if names is not None else ""
        raise DependentConstraintsError(
            f"gwln: the gradients of the virtual joints{who} are linearly dependent "
            f"(rank {rank} < {r}); T(q) of (16) would be singular"
        )
    return np.vstack([G, null.T]), np.hstack([Gpinv, null])


class GWLNResolver(RedundancyResolver):
    """First-order general weighted least norm (Xiang et al. 2010), eq. (14)–(18).

    Keyword-only parameters: ``kp`` (first-order CLIK gain [1/s], default 15),
    ``damping`` λ_max ≥ 0 (default 1e-6), ``damping_threshold`` ε > 0 (default
    1e-6), ``grad_tol`` > 0 (rows with ‖∂H/∂q‖ below it are set aside, 1e-9),
    ``distance_floor`` > 0 (1e-9), ``one_sided_range`` ρ > 0 or None (see the
    module docstring), ``velocity_limits`` "raise" or "scale".
    """

    name = "gwln"
    order = 1
    #: velocity boxes: see supports()
    constraint_kinds = frozenset((ConstraintKind.JOINT_POSITION, ConstraintKind.JOINT_VELOCITY,
                                  ConstraintKind.POSITION))
    description = "General weighted least norm (Xiang, Zhong, Wei 2010): first-order WLN on virtual joints"
    tunables = (Tunable("kp", 1.0, 100.0, "log"), Tunable("damping", 1e-8, 0.1, "log"),
                Tunable("damping_threshold", 1e-8, 0.1, "log"))

    def __init__(self, *, kp=15.0, damping: float = 1e-6, damping_threshold: float = 1e-6,
                 grad_tol: float = 1e-9, distance_floor: float = 1e-9, one_sided_range: float | None = None,
                 velocity_limits: str = "raise"):
        positive_number(damping, "gwln: damping (lambda_max)", allow_zero=True)
        positive_number(damping_threshold, "gwln: damping_threshold (epsilon, on sigma = lambda_min)")
        positive_number(grad_tol, "gwln: grad_tol")
        positive_number(distance_floor, "gwln: distance_floor")
        if one_sided_range is not None:
            positive_number(one_sided_range, "gwln: one_sided_range")
        choice(velocity_limits, ("raise", "scale"), "gwln: velocity_limits")
        self.kp = check_gain(kp, "gwln: kp")
        self.damping, self.damping_threshold = float(damping), float(damping_threshold)
        self.grad_tol, self.distance_floor = float(grad_tol), float(distance_floor)
        self.one_sided_range = None if one_sided_range is None else float(one_sided_range)
        self.velocity_limits = velocity_limits

    def supports(self, constraint: Constraint) -> bool:
        """The declared kinds; joint velocity boxes only with ``velocity_limits="scale"``."""
        if not super().supports(constraint):
            return False
        return constraint.kind != ConstraintKind.JOINT_VELOCITY or self.velocity_limits == "scale"

    def reset(self, problem: Problem) -> None:
        super().reset(problem)
        cs, n = problem.constraints, problem.robot.n
        self._kp = gain_vector(self.kp, problem.task.dim, "gwln: kp")
        boxes = cs.joint_boxes()
        self._vel_lo, self._vel_hi = boxes.dq_lower, boxes.dq_upper
        position = cs.position_rows()  # every virtual joint; the velocity boxes are scaled apart
        self._rows = position.rows
        r = self._rows.size
        if r > n:
            raise UnsupportedConstraintError(
                f"gwln: {r} virtual joints for a robot with {n} joints; GWLN needs r <= n "
                f"(T(q) of (16) must be square). Use a method that handles r > n (e.g. vjwln)."
            )
        self._gain, self._lo, self._hi = position.gain, position.lower, position.upper  # raw thresholds
        self._names = position.names
        self._has_vel = bool(np.isfinite(self._vel_lo).any() or np.isfinite(self._vel_hi).any())
        self._constant = position.constant_gradient
        self._cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (keep, T, T⁻¹)
        self._g_prev: np.ndarray | None = None
        self._rho: np.ndarray | None = None

    def virtual_joints(self, s: StepInput) -> tuple[np.ndarray, np.ndarray]:
        """``(H (r,), G = ∂H/∂q (r, n))`` at the step's state (raw units)."""
        cs = s.constraints
        H = cs.tau[self._rows] / self._gain
        G = cs.A[self._rows]
        return H, G

    def step(self, s: StepInput) -> Command:
        n = s.dq.size
        H, G = self.virtual_joints(s)
        r = H.size
        if self._cache is not None:
            keep, T, Tinv = self._cache
        else:
            keep = np.einsum("ij,ij->i", G, G) > self.grad_tol**2
            T, Tinv = transformation(G[keep], [nm for nm, k in zip(self._names, keep, strict=True) if k])
            if self._constant:
                self._cache = (keep, T, Tinv)
        if self._rho is None:
            d0 = np.minimum(np.abs(H - self._lo), np.abs(self._hi - H))
            self._rho = (np.full(r, self.one_sided_range) if self.one_sided_range
                         else np.maximum(d0, self.distance_floor))
        g = chan_dubey_gradient(H, self._lo, self._hi, self._rho, self.distance_floor)
        if self._g_prev is None:
            self._g_prev = g
        w = np.where(g - self._g_prev >= 0.0, 1.0 + g, 1.0)
        w[~keep] = 1.0
        self._g_prev = g
        rk = int(keep.sum())
        winv = np.concatenate([1.0 / w[keep], np.ones(n - rk)])
        dqv, sigma, lam2 = damped_least_norm(s.J @ Tinv, clik_velocity(s, self._kp), winv=winv,
                                             threshold=self.damping_threshold, damping_max=self.damping)
        dq = Tinv @ dqv
        kappa = 1.0
        if self._has_vel:
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(dq > 0, self._vel_hi / dq, np.where(dq < 0, self._vel_lo / dq, np.inf))
            kappa = float(np.clip(np.min(ratio), 0.0, 1.0))
            dq = kappa * dq
        return Command(dq, {"sigma_min": sigma, "damping": lam2, "weights": w,
                            "n_set_aside": float(r - rk), "velocity_scale": kappa})
