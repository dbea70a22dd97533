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

Diagnostics (besides vjwln's ``weights``, ``step_scale``,
``guard_passes``, ``sigma_min``, ``damping``): ``binding`` (r,), 1 for each
row whose weight is below 0.1 (it holds the motion back), and
``task_residual`` = ‖J q̈ − (ẍ_d − J̇q̇ + K_D ė + K_P e)‖, the part of the CLIK
reference the step gives up (0 while the task is tracked exactly).
:func:`redres_studies.robustness.task_events` turns them into events that
name the binding rows and σ_min.
"""

from __future__ import annotations

import numpy as np

from .numerics.kernels import binding_and_residual
from .resolver import Command, StepInput
from .tunables import CLIK_GAINS, Tunable
from .validation import positive_number
from .vjwln import BINDING_WEIGHT, VirtualJointWLNResolver

__all__ = ["RobustVirtualJointWLNResolver"]


class RobustVirtualJointWLNResolver(VirtualJointWLNResolver):
    """vjwln with problem-scaled variable damping and the step guard (module docstring).

    Keyword-only parameters: ``kp``, ``kd``, ``alpha``, ``wp_regularization``,
    ``grad_tol``, ``inverse``, ``step_fraction`` as in
    :class:`~redres.vjwln.VirtualJointWLNResolver`; ``damping_ratio`` > 0
    (default 1e-2): ε and λ_max² of (13) relative to tr(J Jᵀ)/m.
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
    ):
        super().__init__(kp=kp, kd=kd, alpha=alpha, wp_regularization=wp_regularization,
                         grad_tol=grad_tol, inverse=inverse, step_guard=True, step_fraction=step_fraction)
        self.damping_ratio = positive_number(damping_ratio, "vjwln-robust: damping_ratio")

    def step(self, s: StepInput) -> Command:
        """The step of vjwln, with ε and λ_max scaled to the task at the first step."""
        if self._predict:  # first step of a run: scale ε and λ_max to this task
            scale = float(np.einsum("ij,ij->", s.J, s.J)) / s.J.shape[0]
            self._eps = self.damping_ratio * max(scale, np.finfo(float).tiny)
            self._damping_max = float(np.sqrt(self._eps))
        command = super().step(s)
        diag = command.diagnostics
        weights = diag["weights"]
        binding = np.empty(weights.shape[0])  # a fresh array per step, as every diagnostic
        diag["task_residual"] = binding_and_residual(weights, BINDING_WEIGHT, s.J, command.value, self._reference,
                                                     binding)
        diag["binding"] = binding
        return command
