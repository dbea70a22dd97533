"""The variable damping of eq. (13) (Chiaverini, Egeland, Kanestrom).

Shared by every method that inverts a task Gram matrix (vjwln, DLS, GPM, GWLN).
"""

from __future__ import annotations

import numpy as np

from .lapack import eigmin_sym

__all__ = ["variable_damping", "damp_gram"]


def variable_damping(sigma: float, threshold: float, damping_max: float) -> float:
    """λ² of eq. (13): ``(1 − σ/ε) λ_max²`` if σ < ε else 0 (σ = σ̃²_min, ε = threshold)."""
    if sigma >= threshold or damping_max == 0.0:
        return 0.0
    return (1.0 - max(sigma, 0.0) / threshold) * damping_max**2


def damp_gram(M: np.ndarray, threshold: float, damping_max: float) -> tuple[np.ndarray, float, float]:
    """``(M + λ² I, σ, λ²)`` for a symmetric PSD Gram matrix M (m, m), σ = λ_min(M).

    σ is the smallest eigenvalue of M (= σ̃²_min of (13) when M = J W⁻¹ Jᵀ),
    compared with ``threshold`` (ε, in the units of σ), ``damping_max`` = λ_max.
    """
    sigma = eigmin_sym(M)  # LAPACK dsyevd, as np.linalg.eigvalsh, without its wrapper
    lam2 = variable_damping(sigma, threshold, damping_max)
    if lam2 > 0.0:
        M = M.copy()
        M.flat[:: M.shape[0] + 1] += lam2
    return M, sigma, lam2
