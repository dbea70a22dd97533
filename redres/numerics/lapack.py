"""Direct LAPACK calls for the small dense systems of the control loop.

``numpy.linalg.solve`` and ``eigvalsh`` spend most of their time at the sizes of
a control step (3×3 task Gram matrices, n×n joint-space systems with n ≤ 30) in
their Python wrappers (type checks, error-state context managers), 5–10 µs per
call against 1–3 µs for the LAPACK routine itself. The same routines are called
here through :mod:`scipy.linalg.lapack`:

- :func:`solve`: ``dgesv`` (LU with partial pivoting), the routine behind
  ``numpy.linalg.solve``;
- :func:`eigmin_sym`: the smallest eigenvalue from ``dsyevd`` without vectors
  on the lower triangle, the routine and triangle of ``numpy.linalg.eigvalsh``;
- :func:`svd`: the full SVD from ``dgesdd``, the routine of ``numpy.linalg.svd``;
- :func:`svd_rows`: the thin SVD's singular values and right singular vectors
  from ``dgesdd`` (an orthonormal basis of a matrix's row space; the hqp
  cascade's kept equalities).

No validation beyond LAPACK's own status: callers pass float arrays of
consistent shapes built once per run.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

__all__ = ["solve", "eigmin_sym", "svd", "svd_rows"]

_gesv = lapack.dgesv
_syevd = lapack.dsyevd
_gesdd = lapack.dgesdd


def solve(M: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``M⁻¹ B`` for a square M (k, k) and B (k,) or (k, p), by LU (LAPACK ``dgesv``).

    Parameters
    ----------
    M : (k, k) float array (not modified).
    B : (k,) or (k, p) float array (not modified).

    Returns
    -------
    X with the shape of B (Fortran-ordered when 2-D).

    Raises
    ------
    numpy.linalg.LinAlgError
        When M is exactly singular (as ``numpy.linalg.solve``).
    """
    x, info = _gesv(M, B)[2:]
    if info:
        raise np.linalg.LinAlgError(f"Singular matrix (LAPACK dgesv: U[{info - 1}, {info - 1}] = 0)")
    return x


def eigmin_sym(M: np.ndarray) -> float:
    """The smallest eigenvalue of a symmetric M (k, k), from its lower triangle (LAPACK ``dsyevd``).

    Raises
    ------
    numpy.linalg.LinAlgError
        When the eigenvalue iteration does not converge (LAPACK info > 0).
    """
    w, _, info = _syevd(M, compute_v=0, lower=1)
    if info:
        raise np.linalg.LinAlgError(f"Eigenvalues did not converge (LAPACK dsyevd info {info})")
    return float(w[0])


def svd(E: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(U (m, m), S (min(m, n),), Vᵀ (n, n))`` of the full SVD of E (m, n) (LAPACK ``dgesdd``).

    Raises
    ------
    numpy.linalg.LinAlgError
        When the SVD does not converge (LAPACK info > 0).
    """
    return _checked_gesdd(E, full=True)


def svd_rows(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(S (k,), Vᵀ (k, n))`` of the thin SVD ``E = U S Vᵀ`` of E (m, n), k = min(m, n) (LAPACK ``dgesdd``).

    S is non-increasing; the rows of Vᵀ are orthonormal, the first rank(E) of them spanning E's row space.

    Raises
    ------
    numpy.linalg.LinAlgError
        When the SVD does not converge (LAPACK info > 0).
    """
    _, S, Vt = _checked_gesdd(E, full=False)
    return S, Vt


def _checked_gesdd(E: np.ndarray, full: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(U, S, Vᵀ)`` of ``dgesdd`` (full or thin); LinAlgError when it does not converge."""
    U, S, Vt, info = _gesdd(E, compute_uv=1, full_matrices=int(full))
    if info:
        raise np.linalg.LinAlgError(f"SVD did not converge (LAPACK dgesdd info {info})")
    return U, S, Vt
