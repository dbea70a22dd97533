"""The small dense solves, eigenvalues and SVDs of the control loop, through numba's LAPACK route.

``numpy.linalg.solve`` and ``eigvalsh`` spend most of their time at the sizes of
a control step (3×3 task Gram matrices, n×n joint-space systems with n ≤ 30) in
their Python wrappers (type checks, error-state context managers), 5–10 µs per
call against 1–3 µs for the LAPACK routine itself. These functions are compiled
(numba) calls of numba's ``np.linalg``:

- :func:`solve`: ``dgesv`` (LU with partial pivoting), the routine behind
  ``numpy.linalg.solve``;
- :func:`eigmin_sym`: the smallest eigenvalue from ``dsyevd`` without vectors
  on the lower triangle, the routine and triangle of ``numpy.linalg.eigvalsh``;
- :func:`svd`: the full SVD from ``dgesdd``, the routine of ``numpy.linalg.svd``;
- :func:`svd_rows`: the thin SVD's singular values and right singular vectors
  from ``dgesdd`` (an orthonormal basis of a matrix's row space; the hqp
  cascade's kept equalities).

One route, numba's: the compiled kernels (:mod:`.kernels`, the hqp cascade's)
can only reach LAPACK through numba, so the Python side uses the same route
rather than a second one (``scipy.linalg.lapack``); both would end in the
same LAPACK library (numba binds scipy's ``cython_lapack``, which is why scipy
is a dependency), but one route means one set of checks and errors: a
non-finite matrix or right-hand side raises ``numpy.linalg.LinAlgError``
before LAPACK runs, and so does a failed factorization or iteration.

No validation beyond that: callers pass float arrays of consistent shapes
built once per run.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["solve", "eigmin_sym", "svd", "svd_rows"]


@njit(cache=True)
def _solve(M, B):
    return np.linalg.solve(M, B)


@njit(cache=True)
def _eigvalsh(M):
    return np.linalg.eigvalsh(M)


@njit(cache=True)
def _svd(E, full):
    return np.linalg.svd(E, full_matrices=full)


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
        When M is exactly singular (as ``numpy.linalg.solve``), or M or B is not finite.
    """
    return _solve(M, B)


def eigmin_sym(M: np.ndarray) -> float:
    """The smallest eigenvalue of a symmetric M (k, k), from its lower triangle (LAPACK ``dsyevd``).

    Raises
    ------
    numpy.linalg.LinAlgError
        When the eigenvalue iteration does not converge, or M is not finite.
    """
    return float(_eigvalsh(M)[0])


def svd(E: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(U (m, m), S (min(m, n),), Vᵀ (n, n))`` of the full SVD of E (m, n) (LAPACK ``dgesdd``).

    Raises
    ------
    numpy.linalg.LinAlgError
        When the SVD does not converge, or E is not finite or empty.
    """
    return _svd(E, True)


def svd_rows(E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(S (k,), Vᵀ (k, n))`` of the thin SVD ``E = U S Vᵀ`` of E (m, n), k = min(m, n) (LAPACK ``dgesdd``).

    S is non-increasing; the rows of Vᵀ are orthonormal, the first rank(E) of them spanning E's row space.

    Raises
    ------
    numpy.linalg.LinAlgError
        When the SVD does not converge, or E is not finite or empty.
    """
    _, S, Vt = _svd(E, False)
    return S, Vt

