"""The proposed scheme: second-order virtual-joint weighted least norm (``vjwln``).

Proietti Pagnotta et al., Section 3. Every constraint row i is a virtual
joint ``v_i = c_i + τ_i`` that must stay in ``[lower_i, upper_i]``; its rate is
``v̇ = T_c q̈ + k_c + k_t`` (37) with ``T_c``'s constrained rows ``A = ∂c/∂q̇``
(the paper's (28)–(31) swap the roles of the two gradients: the rows of T_c
multiply q̈, so they are ∂c/∂q̇, and k_c = (∂c/∂q) q̇). The WLN solution
in virtual-joint space (40), with CLIK (42), is

    b   = ẍ_d − J̇q̇ + K_D ė + K_P e + J_v (k_c + k_t)
    v̇   = W⁻¹ J_vᵀ (J_v W⁻¹ J_vᵀ + λ² I)⁻¹ b,     J_v = J T_c^#
    q̈   = T_c^# (v̇ − k_c − k_t)                     (42) / (47)

where ``T_c^#`` is

- r ≤ n: the exact inverse of ``T_c = [A; K_cᵀ]``, ``K_c`` an orthonormal basis
  of the null space of ``A`` (the paper's completion (16)); then
  ``T_c⁻¹ = [A⁺, K_c]``. The completion rows have weight 1 and no drift, so
  the step depends on K_c only through the projector ``K_c K_cᵀ = I − A⁺A``
  (any basis gives the same q̈): it is computed in that form
  (:class:`~redres.tc_inverse.ExactProjector`), or, when A changes every
  step, from A⁺ alone with ``J P = J − (J A⁺) A``
  (:class:`~redres.tc_inverse.ExactRows`), without an SVD per step. The rows
  of A must be independent (Remark 1), else :class:`DependentConstraintsError`.
- r > n: the weighted left inverse (45) ``(T_cᵀ W_p T_c)⁻¹ T_cᵀ W_p`` with the
  weights (46) plus a small regularization (below)
  (:class:`~redres.tc_inverse.Weighted`). If the rows of A do not span the
  joint space, ``T_c`` is completed by the null space of A as above.

The form is chosen once, at :meth:`~VirtualJointWLNResolver.reset`; a step
then reads (43) → (40) with (42) / (47) → (37) → the step guard.

Every constraint type (positions via Proposition 1, velocities, mixed,
time-varying thresholds, task-space) takes this one path; nothing here looks
at the type of a constraint.

Tasks: any task (position, orientation, pose) through its error ``s.e``,
``s.de``; a :class:`~redres.tasks.TaskStack` only as one level with unit
weights (a concatenation of tasks, e.g. two tools). A stack of several
priority levels is refused (``task_stacks = "none"``): the paper derives
(40)–(47) for one task equation, and Theorem 1 keeps the virtual joints in
their bounds because W⁻¹ scales each virtual joint's share of *that*
equation's least-norm solution. A second level would move in the (weighted)
null space of the first, with rates the weights (43)–(46) were not read
from, and the paper neither defines those weights nor extends the proof;
putting a lower level in would therefore be a new method, not the paper's.

Choices where the paper is silent (documented in reports/REPRODUCTION.md):

1. *Direction in (43).* The weight needs the sign of v̇_i, which is the
   output of the same step. Theorem 1's proof writes ``v̇_i = w_i ν_i`` with
   ``ν = J_vᵀ (J_v W⁻¹ J_vᵀ)⁻¹ b``: for w_i > 0 the sign of v̇_i *is* the sign
   of ν_i, and ν_i still says where the row is pushed when w_i = 0. We use the
   previous step's ν (its sign does not depend on how strongly the row was
   suppressed). Using the previous v̇ instead chatters: a row stopped at its
   threshold (w = 0, v̇ = 0) reads as "not moving toward the limit", gets
   w = 1 at the next step and is driven through the threshold (seen while
   developing: tool A left the Case II sphere by 44 mm). On
   the first step of a run a predictor pass with all weights 1 gives ν.
   For r > n the command does not realize the WLN's v̇ (T_c T_c^# ≠ I): a
   row the WLN moves away from its limit can be carried toward it, read as
   w = 1 and hence W_p ≈ 0, the lowest priority in (45) (tool A left the
   sphere by 23 mm that way with joint boxes added, r = 15 > n = 14). So
   with ``realized_direction`` (default) a row's weight is the smaller of
   the weights read from ν and from the rate A q̈ + k the previous command
   realized; for r ≤ n the two agree.
2. *Two-sided rows.* A box is one virtual joint with two thresholds: moving
   down (v̇ < 0) the distance is ``v − lower``, moving up (v̇ > 0) it is
   ``upper − v``; ``w = 1 − (2/π) arctan(α/d) = (2/π) arctan(d/α)``, which is
   (43)–(44) written without the division (w = 0 at d ≤ 0).
3. *W_p regularization (r > n).* With every w_i = 1, (46) gives W_p = 0 and
   ``T_cᵀ W_p T_c`` is singular. We use ``W_p + ρ_p I`` (``wp_regularization``,
   default 1e-3): far from every limit ``T_c^#`` is the plain left
   pseudoinverse, and rows near a limit dominate as (46) intends (w = 0.5
   already gives w_p ≈ 0.59 ≫ ρ_p).
4. *Damping (Remark 4, eq. 13).* ``λ² = (1 − σ/ε) λ_max²`` when σ < ε, else 0,
   with σ the minimum eigenvalue of ``J_v W⁻¹ J_vᵀ`` (the σ_m of the paper's
   figures, σ̃²_min of (13)), ε = ``damping_threshold`` and λ_max = ``damping``.
   The paper gives one number, "λ = 1e-6", and compares σ_m with it; by
   default ε = λ_max = 1e-6. That damping only guards against round-off: when
   the constraints leave the task no room (σ_min → 0) the command can grow
   without bound, and a non-finite one raises a :class:`SolverError` that
   says why; a larger ``damping`` (e.g. 0.05 with ``damping_threshold``
   1e-3) degrades the tracking and keeps the constraints, as Section 4
   describes (tested on a URDF robot).
5. *Vanishing gradients.* A row with ‖A_i‖ ≤ ``grad_tol`` cannot be steered
   by q̈ at this instant (a sphere row within its ``center_tolerance`` of the
   centre, where its margin ``radius − ‖δ‖`` is largest). Such rows are set aside for that step (weight 1, not
   part of T_c) and counted in the diagnostic ``n_set_aside``.
6. *Step guard (discrete time).* Theorem 1 is continuous-time. One step
   moves row i by dt·w_i·|ν_i| ≤ dt (2/π)(d/α)|ν_i|, more than its distance d
   to the threshold once |ν_i| > πα/(2 dt) (157 for α = 0.1, dt = 1 ms),
   however far σ_min is from the damping threshold. With ``step_guard``
   (default) a row whose realized rate would use more than
   ``step_fraction`` (default ½) of its room within one step has its weight
   scaled by the ratio and the WLN is solved again; after 3 passes the rows
   still over their share are frozen (w = 0). It only acts when |ν| has
   passed that bound (never in Tables 3–5). Diagnostics: ``weights`` (final;
   1 − w is how much of a row's WLN motion is suppressed), ``step_scale``
   (the guard's factor per row), ``guard_passes``.
7. *Rows outside their bounds.* Theorem 1 assumes every virtual joint starts
   inside [lower, upper]. A row that is outside (a start in violation, or a
   distance row whose pair entered faster than the gain allows: see
   :class:`~redres.constraints.DistanceConstraint`) gets w = 0, which stops
   it but cannot bring it back. The diagnostic ``n_outside`` counts them per
   step, so that a violation can be told from a failure of the scheme.
8. *Limits on the command (beyond the paper).* The datasheet's acceleration,
   jerk and torque limits bound q̈ itself, which (34) cannot state. After the
   step, q̈ is projected onto them (:meth:`redres.command_bounds.CommandBounds.project`):
   the nearest q̈ in the discrete-time box of position, velocity, viability,
   acceleration and jerk, and within the torque rows (a clip, or a small QP
   when the torque rows bind). The box keeps the joint limits by itself, so
   the projection never trades a joint limit for the datasheet; task-space
   rows the projection moves are no longer guaranteed (the campaign's
   ``satisfied`` verdict measures that). Viability rows
   (:class:`~redres.constraints.ViabilityLimits`) are of the form (34) and go
   through the scheme as every row does.
"""

from __future__ import annotations

from math import isfinite
from typing import ClassVar

import numpy as np

from .command_bounds import CommandBounds
from .constraints import ConstraintKind
from .errors import SolverError
from .numerics.kernels import heading_weights, realized_rate
from .numerics.kernels import projection_weights as _projection_weights
from .resolver import Command, Problem, RedundancyResolver, StepInput, clik_acceleration
from .tc_inverse import ExactProjector, ExactRows, TcInverse, Weighted
from .tunables import CLIK_GAINS, Tunable
from .validation import check_gain, choice, flag, fraction, gain_vector, positive_number

__all__ = ["VirtualJointWLNResolver", "virtual_weights", "projection_weights"]


def virtual_weights(v, dv, lower, upper, alpha: float) -> np.ndarray:
    """Diagonal of W⁻¹, eq. (43)–(44), for two-sided rows (see module docstring).

    ``v``, ``dv`` (the direction), ``lower``, ``upper``: (r,) float arrays.
    Returns w in [0, 1]: ``(2/π) arctan(d/α)`` with d the distance to the
    threshold the row heads for, 1 for a row at rest (dv = 0) or heading for
    an infinite threshold.
    """
    w = np.empty(np.shape(v)[0])
    heading_weights(v, lower, upper, dv, dv, float(alpha), False, w)
    return w


#: A row whose weight is below this binds (it is named in errors and diagnostics).
BINDING_WEIGHT = 0.1

#: Re-solves of the step guard before the rows still over their share are frozen.
_GUARD_PASSES = 3

#: Motions below this [units of v per step] are round-off, not a crossing.
_ROUND_OFF = 1e-12

def projection_weights(w) -> np.ndarray:
    """Diagonal of W_p, eq. (46): ``(1 − w)² / (0.1 (w² + 8 w))``, capped at ``WP_MAX`` (w (r,))."""
    return _projection_weights(np.asarray(w, dtype=float))


def _unlimited(s: StepInput, ddq: np.ndarray, diag: dict) -> np.ndarray:
    """q̈ as the step computed it: a problem without limits on the command."""
    return ddq


class VirtualJointWLNResolver(RedundancyResolver):
    """Proposed second-order virtual-joint WLN (eq. 42 for r ≤ n, eq. 47 for r > n)."""

    name = "vjwln"
    order = 2
    # the general form (34) whole (every built-in kind and viability); the limits on the command by projection
    constraint_kinds = frozenset((*ConstraintKind.builtin(), ConstraintKind.JOINT_VIABILITY, *ConstraintKind.command()))
    description = "Proposed: second-order virtual-joint weighted least norm (Proietti Pagnotta et al.)"
    tunables: ClassVar[tuple[Tunable, ...]] = (*CLIK_GAINS, Tunable("alpha", 0.01, 1.0, "log"),
                                               Tunable("step_fraction", 0.05, 0.95))

    def __init__(
        self,
        *,
        kp: float | np.ndarray = 15.0,
        kd: float | np.ndarray = 7.0,
        alpha: float = 0.1,
        damping: float = 1e-6,
        damping_threshold: float | None = None,
        wp_regularization: float = 1e-3,
        grad_tol: float = 1e-9,
        inverse: str = "auto",
        step_guard: bool = True,
        step_fraction: float = 0.5,
        realized_direction: bool = True,
    ):
        for pname, value in (("alpha", alpha), ("damping", damping),
                             ("wp_regularization", wp_regularization), ("grad_tol", grad_tol)):
            positive_number(value, f"vjwln: {pname}")
        if damping_threshold is not None:
            positive_number(damping_threshold, "vjwln: damping_threshold (epsilon, on sigma = lambda_min)")
        choice(inverse, ("auto", "exact", "weighted"), "vjwln: inverse")
        check_gain(kp, "vjwln: kp")
        check_gain(kd, "vjwln: kd")
        self.kp, self.kd = kp, kd
        self.alpha, self.damping, self.damping_threshold = alpha, damping, damping_threshold
        self.wp_regularization, self.grad_tol, self.inverse = wp_regularization, grad_tol, inverse
        self.step_guard = flag(step_guard, "vjwln: step_guard")
        self.step_fraction = fraction(step_fraction, "vjwln: step_fraction")
        self.realized_direction = flag(realized_direction, "vjwln: realized_direction")

    # ------------------------------------------------------------ set-up
    def reset(self, problem: Problem) -> None:
        """Set up a run: the gains, the damping, and the form of T_c^# (set up now when A is constant)."""
        super().reset(problem)
        m = problem.task.dim
        self._kp = gain_vector(self.kp, m, "vjwln: kp")
        self._kd = gain_vector(self.kd, m, "vjwln: kd")
        self._eps = self.damping if self.damping_threshold is None else self.damping_threshold
        self._damping_max = self.damping  # λ_max of (13); a subclass may rescale both per run
        self._predict = True  # the first step's directions come from a predictor pass
        self._nu_prev = self._real_prev = np.zeros(0)  # ν and the realized v̇ of the previous step (r,)
        self._reach = problem.dt / self.step_fraction
        cs = problem.constraints
        r, n = cs.size, problem.robot.n
        self._ones = np.ones(r)
        self._weighted = self.inverse == "weighted" or (self.inverse == "auto" and r > n)
        self._use_real = self._weighted and self.realized_direction  # (module docstring, 1)
        self._per_step = not cs.constant_gradient
        tol2 = self.grad_tol**2
        inverse: TcInverse
        if self._weighted:
            inverse = Weighted(n, tol2, self.wp_regularization)
        elif self._per_step and r:
            inverse = ExactRows(cs.A, tol2, ExactProjector(n, tol2))
        else:
            inverse = ExactProjector(n, tol2)
        self._inverse = inverse
        # The simulator evaluated the constraints at the start (check_start):
        # refuse dependent gradients now rather than at the first step.
        self._tc = inverse.prepare(cs.A, cs.row_names)
        # limits on the command itself (module docstring, 8): the projection after the step, when there are any
        self._command = CommandBounds(cs, problem.robot, problem.dt)
        self._limit_command = self._project if cs.command_blocks else _unlimited

    # ------------------------------------------------------------ step
    def step(self, s: StepInput) -> Command:
        """q̈ of the proposed scheme: (43) → (40) with (42) / (47) → (37) → the step guard."""
        cs = s.constraints
        tc = self._inverse.prepare(cs.A, cs.row_names) if self._per_step else self._tc  # T_c^# of these rows
        k_all = cs.kc + cs.dtau  # k = k_c + k_t
        reference = self._reference = clik_acceleration(s, self._kp, self._kd)  # ẍ_d − J̇q̇ + K_D ė + K_P e
        if self._predict:  # first step: a pass with all weights 1 gives the directions ν (module docstring, 1)
            nu = self._wln(s, tc, k_all, reference, self._ones)[1]
            self._remember(nu)
        w43 = self._direction_weights(cs)  # (43)–(44)
        if tc.aside.size:
            w43[tc.aside] = 1.0
        ddq, nu, diag = self._wln(s, tc, k_all, reference, w43)  # (40), q̈ by (42) / (47)
        # the rate v̇ = A q̈ + k each row gets (37), and the guard's cheap gate: a row
        # can be over its share only if v + (dt/γ) v̇ leaves [lower, upper]
        real = np.empty(cs.size)
        gate, outside = realized_rate(cs.A, ddq, k_all, cs.v, cs.lower, cs.upper, self._reach, real)
        w, passes = w43, 0
        if self.step_guard and gate:  # the discrete-time guard (module docstring, 6)
            ddq, nu, diag, w, real, passes = self._guard(s, tc, k_all, reference, w43, ddq, nu, diag, real)
        self._remember(nu, real)
        diag["weights"] = w  # final: (43) times the guard's factor
        diag["step_scale"] = np.divide(w, w43, out=np.ones_like(w), where=w43 > 0) if passes else self._ones
        diag["guard_passes"] = passes
        diag["n_set_aside"] = cs.size - tc.rk
        diag["n_outside"] = outside
        return Command(self._limit_command(s, ddq, diag), diag)  # module docstring, 8

    def _project(self, s: StepInput, ddq: np.ndarray, diag: dict) -> np.ndarray:
        """q̈ projected onto the limits on the command (module docstring, 8), with its diagnostics."""
        ddq, projection = self._command.project(s.q, s.dq, ddq)
        diag["command_change"] = projection.change
        diag["command_conflicts"] = projection.conflicts
        diag["command_infeasible"] = float(projection.infeasible)
        return ddq

    def _remember(self, nu: np.ndarray, real: np.ndarray | None = None) -> None:
        """Keep this step's ν and realized rate v̇ (r,) for the next step's directions in (43).

        Without ``real`` (the predictor pass), ν stands for both: the weights then read ν alone.
        """
        self._nu_prev = nu
        self._real_prev = nu if real is None else real
        self._predict = False

    def _direction_weights(self, cs) -> np.ndarray:
        """The weights (43) with the direction of the previous step (module docstring, 1).

        r > n: the realized rate differs from the WLN's (T_c T_c^# ≠ I), and a row
        the WLN moves away from its limit may still be carried toward it: the
        weight is the smaller of those read from ν and from the realized rate
        (the weight grows with the distance: that of the nearer heading threshold).
        """
        w = np.empty(cs.size)
        heading_weights(cs.v, cs.lower, cs.upper, self._nu_prev, self._real_prev, self.alpha, self._use_real, w)
        return w

    def _guard(self, s, tc, k_all, reference, w, ddq, nu, diag, real):
        """Discrete-time form of (43): bound each row's move within one step.

        No row may use more than ``step_fraction`` of its room to the threshold
        it heads for within one step dt.

        Theorem 1 holds in continuous time; with a step dt the weight read at v_k has
        not vanished when v_{k+1} is reached, and a row can cross as soon as
        ``dt |ν_i| > (π/2) α`` (module docstring, 6). A row that would take more than
        its share has its weight scaled down by the ratio and the WLN is solved again;
        after ``_GUARD_PASSES`` passes the rows still over their share are frozen
        (w = 0). Returns the final (q̈, ν, diagnostics, w, v̇, number of passes).
        """
        cs = s.constraints
        dt, gamma = self.problem.dt, self.step_fraction
        lo_room = np.maximum(cs.v - cs.lower, 0.0)
        hi_room = np.maximum(cs.upper - cs.v, 0.0)
        passes = 0
        while True:
            room = np.where(real < 0.0, lo_room, hi_room)
            move = dt * np.abs(real)
            over = move > gamma * room + _ROUND_OFF
            over[tc.aside] = False
            if not over.any():
                return ddq, nu, diag, w, real, passes
            if passes >= _GUARD_PASSES:
                if not (w[over] > 0.0).any():  # frozen and still carried (r > n): give up
                    return ddq, nu, diag, w, real, passes
                w = w.copy()
                w[over] = 0.0
            else:
                w = w.copy()
                w[over] *= gamma * room[over] / move[over]
            passes += 1
            ddq, nu, diag = self._wln(s, tc, k_all, reference, w)
            real = cs.A @ ddq + k_all

    def _wln(self, s: StepInput, tc: TcInverse, k_all, reference, w):
        """The WLN (40) through T_c^# with the weights w (r,), q̈ by (42) / (47): (q̈, ν (r,), diagnostics)."""
        try:
            ddq, nu, dv, sigma, lam2 = tc.solve(s.J, w, k_all, reference, self._eps, self._damping_max)
        except np.linalg.LinAlgError:  # a non-finite or exactly singular system
            raise self._not_finite(s, w, float("nan")) from None
        if not isfinite(ddq @ ddq) and not np.isfinite(ddq).all():  # (the dot may overflow)
            raise self._not_finite(s, w, sigma)
        return ddq, nu, {"sigma_min": sigma, "damping": lam2, "dv_virtual": dv}

    def _not_finite(self, s: StepInput, w: np.ndarray, sigma: float) -> SolverError:
        """The error for a command that is not finite, naming σ_min and the binding rows."""
        names = self.problem.constraints.row_names
        binding = [f"{names[i]} (w = {w[i]:.2g})" for i in np.flatnonzero(w < BINDING_WEIGHT)]
        return SolverError(
            f"vjwln: the command is not finite at t = {s.t:.4g} s: J_v W⁻¹ J_vᵀ is singular "
            f"(σ_min = {sigma:.3g}) and the damping (λ_max = {self._damping_max:g}) cannot bound the "
            f"solution, so the task and the constraints near their limits are incompatible here "
            f"(Theorem 1's hypothesis fails). Rows that bind: {', '.join(binding) or 'none'}. "
            f"Raise `damping` (e.g. 0.05 with damping_threshold 1e-3) to trade tracking for the "
            f"constraints (Remark 4), or use vjwln-robust.",
            problem={"t": s.t, "q": s.q.copy(), "dq": s.dq.copy(), "weights": w.copy(),
                     "sigma_min": sigma, "binding": binding},
        )

