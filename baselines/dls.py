"""``dls``: second-order damped least squares with variable damping (reference).

    q̈ = Jᵀ (J Jᵀ + λ² I)⁻¹ b,   b = ẍ_d − J̇q̇ + K_D ė + K_P e         (4) + (7) + CLIK (42)

which is the minimiser of ``‖J q̈ − b‖² + λ² ‖q̈‖²`` (5) written at the
acceleration level. The damping is the variable damping of eq. (13)
(Chiaverini; Egeland; Kanestrom),

    λ² = (1 − σ/ε) λ_max²   if σ < ε,   else 0,

with σ = σ_min(J)² the smallest eigenvalue of JJᵀ (m²/rad² for a position
task), ε = ``damping_threshold`` in the same units, and λ_max = ``damping``
(the units of J's singular values). This is the convention of every method
in redres (vjwln, gpm, gwln): the threshold is on the eigenvalue of the Gram
matrix. The default ε = 0.0025 is a threshold of 0.05 on σ_min(J) itself.
With ``damping = 0`` the method is the pure LN of :mod:`redres_baselines.ln`.

Constraint translation: none. DLS is an unconstrained reference method
(``enforces_constraints = False``): it accepts every constraint type
(joint position / velocity boxes, spheres, position and function
constraints) and only the simulator measures them. The self-motion is not
damped (q̈₀ = 0 in (7)), exactly like LN.

With a :class:`~redres.tasks.TaskStack` of several levels (``task_stacks =
"priority"``) the levels are resolved by nested null-space projection with
each level's inverse damped by (13) (:func:`redres.priority.nested_least_norm`).

Diagnostics per step: ``sigma_min`` = smallest eigenvalue of JJᵀ (the same
quantity LN and vjwln report, σ̃²_min), ``sigma_min_J`` = its square root
(the σ_min of (13)), ``damping`` = λ² used.
"""

from __future__ import annotations

import numpy as np

from redres.constraints import ConstraintKind
from redres.numerics.linalg import damped_least_norm
from redres.priority import nested_least_norm, stack_rows
from redres.resolver import Command, Problem, RedundancyResolver, StepInput, clik_acceleration
from redres.tunables import CLIK_GAINS, Tunable
from redres.validation import check_gain, gain_vector, positive_number

__all__ = ["DLSResolver"]


class DLSResolver(RedundancyResolver):
    """Second-order damped least squares CLIK with the variable damping (13).

    Parameters (keyword-only):

    - ``kp``, ``kd``: CLIK gains K_P [1/s²], K_D [1/s], scalars or (m,) diagonals
      (paper: 15, 7).
    - ``damping``: λ_max ≥ 0 of (13), in the units of J's singular values
      (default 0.05).
    - ``damping_threshold``: ε > 0 of (13), on σ_min(J)² = λ_min(JJᵀ)
      (default 0.0025, i.e. σ_min(J) < 0.05): the damping is active only there.
    """

    name = "dls"
    order = 2
    constraint_kinds = frozenset(ConstraintKind.builtin())  # the general form (34) whole, so every built-in kind
    description = "Damped least squares: second-order CLIK with variable damping (13), constraints ignored (reference)"
    tunables = (*CLIK_GAINS, Tunable("damping", 1e-3, 0.5, "log"), Tunable("damping_threshold", 1e-5, 0.1, "log"))
    enforces_constraints = False
    task_stacks = "priority"

    def __init__(self, *, kp=15.0, kd=7.0, damping: float = 0.05, damping_threshold: float = 0.0025):
        positive_number(damping, "dls: damping (lambda_max)", allow_zero=True)
        positive_number(damping_threshold, "dls: damping_threshold (epsilon, on sigma_min(J)^2)")
        self.kp, self.kd = check_gain(kp, "dls: kp"), check_gain(kd, "dls: kd")
        self.damping, self.damping_threshold = float(damping), float(damping_threshold)

    def reset(self, problem: Problem) -> None:
        super().reset(problem)
        m = problem.task.dim
        self._kp = gain_vector(self.kp, m, "dls: kp")
        self._kd = gain_vector(self.kd, m, "dls: kd")
        levels = stack_rows(problem.task)
        self._levels = levels if len(levels) > 1 or not np.all(levels[0][1] == 1.0) else None

    def step(self, s: StepInput) -> Command:
        b = clik_acceleration(s, self._kp, self._kd)
        if self._levels is not None:
            ddq, sigma, lam2 = nested_least_norm(s.J, b, self._levels, threshold=self.damping_threshold,
                                                 damping_max=self.damping)
        else:
            ddq, sigma, lam2 = damped_least_norm(  # σ = σ_min(J)² = λ_min(JJᵀ)
                s.J, b, threshold=self.damping_threshold, damping_max=self.damping)
        return Command(ddq, {"sigma_min": sigma, "sigma_min_J": float(np.sqrt(max(sigma, 0.0))), "damping": lam2})
