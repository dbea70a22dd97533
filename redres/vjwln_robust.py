"""``vjwln-robust``: the proposed scheme with the safeguards it needs off the paper's path.

Beyond the paper. The step maths are :mod:`redres.vjwln`'s (this class is a
subclass; nothing is copied): the WLN in virtual-joint space (40) with CLIK
(42), the exact inverse of T_c for r ≤ n and the weighted inverse (45)–(47)
for r > n, the weights (43)–(44), the step guard (the discrete-time form of
(43): no row uses more than ``step_fraction`` of its room to a threshold
within one step). What changes is the damping of Remark 4:

*Damping scaled to the problem.* The paper's λ = 1e-6 only guards against
round-off. When enough rows are suppressed (w → 0) that the remaining ones no
longer span the task, σ_min of ``J_v W⁻¹ J_vᵀ`` → 0 and ν of (40) grows
without bound: Theorem 1's hypothesis is lost. The step guard still keeps
every row inside, but with an unbounded ν it does so by bang-bang weights and
commands of 10³ rad/s² (reports/ROBUSTNESS.md). Here the variable
damping (13) uses a threshold proportional to the size of the task Gram
matrix,

    ε = damping_ratio · tr(J Jᵀ)/m      (task units², J at the first step)
    λ² = (1 − σ/ε) ε   for σ < ε,  0 otherwise,

so the same ratio works for a single arm (tr(J Jᵀ)/3 ≈ 0.3 m²), the dual
arm's relative task (≈ 2.3 m²) or a URDF robot, without tuning. While σ ≥ ε
the step is exactly vjwln's; below it the tracking gives way in the
directions the free rows cannot reach (the damped least-squares compromise)
and ν stays bounded (‖ν‖ ≤ ‖J_v‖ ‖b‖ / λ²), so Theorem 1's argument holds
again with a finite η and the guard rarely has to freeze a row.

*Damping only where it is needed* (``gated``, default True). σ < ε alone
does not mean the step is in danger: with few degrees of redundancy (a
6-joint arm on a 3-D task) or an arm near a kinematic singularity σ sits
below ε with every weight near 1, and on runs where plain vjwln keeps every
constraint the damping then costs tracking for nothing (orders of magnitude
of IAE on some seeds: reports/ROBUSTNESS.md, section 6). What Remark 4's damping is there for is
the solution "growing unbounded". So each solve of (40) first takes vjwln's
own step (λ = ε = :data:`PAPER_DAMPING`, the paper's round-off guard), which
stands when σ ≥ ε (where (13) gives λ = 0 as well), or when it is finite and
every row's realized rate stays under the cap

    |v̇_i| = |A_i q̈ + k_i| ≤ ρ = γ πα/(2 dt)     (γ = ``step_fraction``)

the bound πα/(2 dt) of :func:`discrete_rate_bound` (157 for α = 0.1,
dt = 1 ms) times the guard's share γ (ρ = 78.5): at that rate one step moves a
row by γ πα/2, more than its share of the room of any row within πα/2 of
its threshold, the band where (43) suppresses it. Past ρ the undamped
step is the runaway (ν ∝ ‖b‖/σ_min, commands of 10³ rad/s²); the step is then
solved again with the damping (13) above, and the damping stays engaged
(hysteresis) until σ ≥ ε or the undamped rates fall below
``RELEASE_FRACTION`` ρ: switching it on and off at every step makes the
weights read alternating directions and the tracking worse than either form.
Keeping the rows within one step is left to the step guard, as in vjwln:
damping whenever the undamped step trips the guard costs the tracking where
the guard alone keeps every row. Inside the guard's passes the same rule
applies. ``gated=False`` damps whenever σ < ε (the form before).

Diagnostics (besides vjwln's ``weights``, ``step_scale``,
``guard_passes``, ``sigma_min``, ``damping``): ``binding`` (r,), 1 for each
row whose weight is below 0.1 (it holds the motion back), and
``task_residual`` = ‖J q̈ − (ẍ_d − J̇q̇ + K_D ė + K_P e)‖, the part of the CLIK
reference the step gives up (0 while the task is tracked exactly), and
``damping_spared``: 1 on a step whose command came from an undamped solve
with σ < ε (the gating left the damping out), else 0.
:func:`redres_studies.robustness.task_events` turns them into events that
name the binding rows and σ_min.
"""

from __future__ import annotations

import numpy as np

from .numerics.kernels import binding_and_residual
from .resolver import Command, StepInput
from .tc_inverse import TcInverse
from .tunables import CLIK_GAINS, Tunable
from .validation import flag, positive_number
from .vjwln import BINDING_WEIGHT, VirtualJointWLNResolver

__all__ = ["RobustVirtualJointWLNResolver", "PAPER_DAMPING", "RELEASE_FRACTION", "discrete_rate_bound"]

#: The gated damping, once engaged, lets go when the undamped rates are below this fraction of the cap.
RELEASE_FRACTION = 0.5

#: λ = ε of the undamped attempt: the paper's "λ = 1e-6" (vjwln's default), a guard against round-off only.
PAPER_DAMPING = 1e-6


def discrete_rate_bound(alpha: float, dt: float) -> float:
    """πα/(2 dt): the largest |ν_i| for which one step of (43) cannot cross a threshold.

    With v̇_i = w_i ν_i and w_i = (2/π) arctan(d/α) ≤ (2/π) d/α, one step moves the
    row by at most dt (2/π)(d/α)|ν_i|, which is below its distance d exactly when
    |ν_i| < πα/(2 dt) (157 in the row's units/s for α = 0.1, dt = 1 ms). Theorem 1
    needs ν bounded; its discrete counterpart needs it bounded by this.
    """
    return float(np.pi * alpha / (2.0 * dt))


class RobustVirtualJointWLNResolver(VirtualJointWLNResolver):
    """vjwln with problem-scaled variable damping and the step guard (module docstring).

    Keyword-only parameters: ``kp``, ``kd``, ``alpha``, ``wp_regularization``,
    ``grad_tol``, ``inverse``, ``step_fraction`` as in
    :class:`~redres.vjwln.VirtualJointWLNResolver`; ``damping_ratio`` > 0
    (default 1e-2): ε and λ_max² of (13) relative to tr(J Jᵀ)/m; ``gated``
    (default True): the damping only while the undamped step's rates run away
    (module docstring); ``rate_cap`` [row units/s, e.g. rad/s² for a velocity
    row]: the cap on them (default None: γ πα/(2 dt), 78.5 for the defaults).
    """

    name = "vjwln-robust"
    description = "vjwln with problem-scaled damping and a discrete-time step guard (beyond the paper)"
    tunables = (*CLIK_GAINS, Tunable("alpha", 0.01, 1.0, "log"), Tunable("damping_ratio", 1e-4, 1.0, "log"),
                Tunable("step_fraction", 0.05, 0.95))

    def __init__(
        self,
        *,
        kp: float | np.ndarray = 15.0,
        kd: float | np.ndarray = 7.0,
        alpha: float = 0.1,
        damping_ratio: float = 1e-2,
        wp_regularization: float = 1e-3,
        grad_tol: float = 1e-9,
        inverse: str = "auto",
        step_fraction: float = 0.5,
        gated: bool = True,
        rate_cap: float | None = None,
    ):
        super().__init__(kp=kp, kd=kd, alpha=alpha, wp_regularization=wp_regularization,
                         grad_tol=grad_tol, inverse=inverse, step_guard=True, step_fraction=step_fraction)
        self.damping_ratio = positive_number(damping_ratio, "vjwln-robust: damping_ratio")
        self.gated = flag(gated, "vjwln-robust: gated")
        if rate_cap is not None:
            positive_number(rate_cap, "vjwln-robust: rate_cap")
        self.rate_cap = rate_cap

    def step(self, s: StepInput) -> Command:
        """The step of vjwln, with ε and λ_max scaled to the task at the first step."""
        if self._predict:  # first step of a run: scale ε and λ_max to this task
            scale = float(np.einsum("ij,ij->", s.J, s.J)) / s.J.shape[0]
            self._eps = self.damping_ratio * max(scale, np.finfo(float).tiny)
            self._damping_max = float(np.sqrt(self._eps))
            self._engaged = False  # the gated damping's state (hysteresis)
            self._rate_cap = self.rate_cap if self.rate_cap is not None else \
                self.step_fraction * discrete_rate_bound(self.alpha, self.problem.dt)
        self._spared = 0.0
        command = super().step(s)
        diag = command.diagnostics
        diag["damping_spared"] = self._spared
        weights = diag["weights"]
        binding = np.empty(weights.shape[0])  # a fresh array per step, as every diagnostic
        diag["task_residual"] = binding_and_residual(weights, BINDING_WEIGHT, s.J, command.value, self._reference,
                                                     binding)
        diag["binding"] = binding
        return command

    def _wln(self, s: StepInput, tc: TcInverse, k_all, reference, w):
        """The WLN (40) with the damping (13) only while the undamped step's rates run away.

        vjwln's step first (λ = ε = :data:`PAPER_DAMPING`); it stands when σ ≥ ε
        (then (13) gives λ = 0 too), or when it is finite and every realized
        rate |v̇_i| = |A_i q̈ + k_i| is at most the cap ρ (``RELEASE_FRACTION`` ρ
        while the damping is engaged: the hysteresis). Otherwise (and with no
        constraint row to read) the step with this run's ε and λ_max (Remark 4),
        and the damping stays engaged.
        Returns (q̈, ν (r,), diagnostics) as vjwln's.
        """
        if not self.gated:
            return super()._wln(s, tc, k_all, reference, w)
        try:
            ddq, nu, dv, sigma, lam2 = tc.solve(s.J, w, k_all, reference, PAPER_DAMPING, PAPER_DAMPING)
        except np.linalg.LinAlgError:  # exactly singular: the damped step decides
            ddq, sigma = np.full(s.J.shape[1], np.nan), 0.0
        self._spared = 0.0  # the final command's solve decides the diagnostic
        if sigma >= self._eps:
            self._engaged = False
            return ddq, nu, {"sigma_min": sigma, "damping": lam2, "dv_virtual": dv}
        cs = s.constraints
        cap = self._rate_cap * (RELEASE_FRACTION if self._engaged else 1.0)
        if not cs.size or not np.isfinite(ddq).all() or np.abs(cs.A @ ddq + k_all).max() > cap:
            self._engaged = True
            return super()._wln(s, tc, k_all, reference, w)
        self._engaged, self._spared = False, 1.0
        return ddq, nu, {"sigma_min": sigma, "damping": lam2, "dv_virtual": dv}
