"""Strict task priority by nested null-space projection, for resolvers that take a task stack.

For levels k = 1..p with rows ``A_k q̈ = b_k`` (a :class:`~redres.tasks.TaskStack`'s
level rows of J and of the CLIK reference, scaled by √w per row), the nested
least-norm solution (Siciliano and Slotine 1991; the recursive form of
Baerlocher and Boulic 2004) is

    q̈_0 = 0,   Z_0 = I (n, n)
    q̈_k = q̈_{k−1} + Z_{k−1} (A_k Z_{k−1})⁺ (b_k − A_k q̈_{k−1})
    Z_k = Z_{k−1} · ker(A_k Z_{k−1})         (orthonormal basis of what is left)

so level k acts only in the null space of the levels above it: it never
changes A_j q̈ for j < k. ``Z_{k−1} (A_k Z_{k−1})⁺`` is (A_k N_{k−1})⁺ with the
projector N = Z Zᵀ, written with the basis to keep every matrix small. A
level that cannot be met (fewer free directions than rows) is met in the
least-squares sense, the minimum-norm solution among the best ones: this is
the solution of the lexicographic least-squares problem, i.e. the hierarchical
QP of ``hqp`` without inequality rows and without regularization.

The damped variant replaces each ``(A_k Z)⁺`` by the damped inverse with the
variable damping (13) on that level's smallest singular value (σ_min² of
A_k Z, 0 when the level has fewer free directions than rows); the bases Z
are still exact.
"""

from __future__ import annotations

import numpy as np

from .numerics.kernels import variable_damping
from .numerics.linalg import RANK_RTOL
from .tasks import Task, TaskStack

__all__ = ["stack_rows", "nested_least_norm"]


def stack_rows(task: Task) -> list[tuple[slice, np.ndarray]]:
    """Each priority level's rows of the task and their √weights: one level for a plain task."""
    if isinstance(task, TaskStack):
        sw = np.sqrt(task.row_weights)
        return [(lv.rows, sw[lv.rows].copy()) for lv in task.levels]
    return [(slice(0, task.dim), np.ones(task.dim))]


def nested_least_norm(J: np.ndarray, b: np.ndarray, levels: list[tuple[slice, np.ndarray]], *,
                      threshold: float = 0.0, damping_max: float = 0.0) -> tuple[np.ndarray, float, float]:
    """The nested (strict priority) least-norm solution of the module docstring.

    Parameters
    ----------
    J : (m, n) stacked Jacobian; ``b`` (m,) stacked reference (e.g. CLIK).
    levels : from :func:`stack_rows`: each level's rows and their √weights.
    threshold, damping_max : ε and λ_max of (13); 0 gives the exact (LN) solution.

    Returns
    -------
    (q̈ (n,), σ, λ²): σ = σ_min² of the first level (the ``sigma_min`` of LN and
    DLS), λ² the first level's damping.
    """
    n = J.shape[1]
    x = np.zeros(n)
    Z = None  # None: the identity
    sigma0, lam0 = np.nan, 0.0
    eps = np.finfo(float).eps
    for k, (rows, sw) in enumerate(levels):
        A = J[rows] * sw[:, None]
        y = b[rows] * sw - A @ x
        AZ = A if Z is None else A @ Z
        if AZ.shape[1] == 0:
            break  # no freedom left for this or any lower level
        U, S, Vt = np.linalg.svd(AZ)
        rank = int(np.sum(S > max(AZ.shape) * eps * S[0] * RANK_RTOL)) if S.size and S[0] > 0 else 0
        smin2 = float(S[-1] ** 2) if S.size == AZ.shape[0] else 0.0  # fewer directions than rows: 0
        lam2 = variable_damping(smin2, threshold, damping_max) if damping_max > 0.0 else 0.0
        if k == 0:
            sigma0, lam0 = smin2, lam2
        s = S[:rank]
        inv = s / (s * s + lam2)
        z = Vt[:rank].T @ (inv * (U[:, :rank].T @ y))
        x += z if Z is None else Z @ z
        null = Vt[rank:].T
        Z = null if Z is None else Z @ null
    return x, sigma0, lam0
