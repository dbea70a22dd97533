"""Small dense linear algebra shared by the resolvers (SVD splits, damped least norm).

- :func:`pinv_null`: one SVD of a row block A (r, n) gives its pseudo-inverse
  A⁺ (n, r), an orthonormal basis K (n, n − rank) of its null space and its
  numerical rank. ``[A⁺, K]`` is the exact inverse of ``T = [A; Kᵀ]`` when the
  rows of A are independent: the null-space completion (16) used by the
  virtual-joint methods (``vjwln``, ``gwln``).
- :func:`damped_least_norm`: ``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹ y`` with the
  variable damping (13) (:func:`redres.numerics.kernels.variable_damping`) — the weighted (WLN),
  damped (DLS) and plain (LN) least-norm solutions in one place.

Cost: one SVD (LAPACK called directly, :mod:`redres.numerics.lapack`) or one compiled
m×m solve (:mod:`redres.numerics.kernels`); no validation (callers pass consistent
shapes built once per run).
"""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

import numpy as np

from .kernels import damped_least_norm as _compiled
from .lapack import svd

__all__ = ["SVDSplit", "pinv_null", "damped_least_norm", "RANK_RTOL"]

#: Singular values below ``RANK_RTOL · max(r, n) · ε · σ_max`` count as zero.
RANK_RTOL = 1e3


class SVDSplit(NamedTuple):
    """The parts of one SVD ``A = U S Vᵀ`` of A (r, n)."""

    pinv: np.ndarray  # A⁺ (n, r)
    null: np.ndarray  # orthonormal basis of ker A (n, n − rank)
    rank: int
    U: np.ndarray  # (r, r): left singular vectors (which rows are dependent)


def pinv_null(A: np.ndarray) -> SVDSplit:
    """A⁺, an orthonormal null-space basis and the rank of A (r, n), r ≥ 1, from one SVD.

    The rank counts singular values above ``RANK_RTOL · max(r, n) · ε · σ_max``
    (NumPy's default ``matrix_rank`` tolerance, ×1e3 to absorb the round-off
    of Jacobians computed by kinematics).
    """
    r, n = A.shape
    U, S, Vt = svd(A)  # LAPACK dgesdd, as np.linalg.svd
    tol = max(r, n) * np.finfo(float).eps * S[0] * RANK_RTOL
    rank = int(np.sum(S > tol))
    pinv = Vt[:rank].T @ (U[:, :rank].T / S[:rank, None])
    return SVDSplit(pinv, Vt[rank:].T, rank, U)


def damped_least_norm(J: np.ndarray, y: np.ndarray, *, winv: np.ndarray | None = None,
                      threshold: float = 0.0, damping_max: float = 0.0) -> tuple[np.ndarray, float, float]:
    """``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹ y`` with the variable damping (13).

    Parameters
    ----------
    J : (m, n) task (or virtual-joint) Jacobian.
    y : (m,) right-hand side (a CLIK reference).
    winv : (n,) diagonal of W⁻¹ (None: W = I, the DLS/LN case).
    threshold : ε of (13), on σ = λ_min(J W⁻¹ Jᵀ) (the units of J², e.g. m²/rad²).
    damping_max : λ_max of (13) (the units of J); 0 gives the undamped solution.

    Returns
    -------
    (x (n,), σ, λ²)

    Raises
    ------
    numpy.linalg.LinAlgError
        When J W⁻¹ Jᵀ + λ² I is exactly singular, or J or y is not finite.

    Compiled (:func:`redres.numerics.kernels.damped_least_norm`).
    """
    x = np.empty(J.shape[1])
    sigma, lam2 = _compiled(J, y, _ones(J.shape[1]) if winv is None else winv, float(threshold),
                            float(damping_max), x)
    return x, float(sigma), float(lam2)


@cache
def _ones(n: int) -> np.ndarray:
    """A read-only (n,) array of ones (W = I), made once per size."""
    ones = np.ones(n)
    ones.flags.writeable = False
    return ones
