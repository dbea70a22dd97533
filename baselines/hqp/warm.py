"""A QP of the cascade solved from the previous step's active set, when that set is still optimal.

A control loop solves nearly the same QP every step, and its active rows
rarely change from one step to the next. For a strictly convex QP

    min ½ zᵀ P z + qᵀ z   s.t.   G z ≤ h,   A z = b

(P ≻ 0), a guess W of the active rows gives the equality-constrained
problem with G_W z = h_W, whose KKT system

    [[P, G_Wᵀ, Aᵀ], [G_W, 0, 0], [A, 0, 0]] (z, λ, μ) = (−q, h_W, b)

is solved exactly (LU). When every row then holds (``G z ≤ h`` within
:data:`PRIMAL_TOL` ``·(1 + |h|)``) and every multiplier λ ≥ 0 (within
:data:`DUAL_TOL`, relative), the KKT conditions of the QP hold and z is its
unique optimum: the answer of any back-end, to that
back-end's tolerance. Otherwise (a row entering or leaving the active set, a
singular system) :func:`solve_from_guess` returns None and the cascade calls
the back-end, whose active rows become the next guess. A wrong guess can
cost time, never the answer.
"""

from __future__ import annotations

import numpy as np

from redres.numerics import lapack
from redres.qp import QPSolution

from .kernels import warm_start_into

__all__ = ["PRIMAL_TOL", "DUAL_TOL", "solve_from_guess", "solve_from_guess_plain", "active_rows"]

#: Relative violation of a row up to which the guessed set's solution counts as feasible (the back-ends' 1e-9).
PRIMAL_TOL = 1e-9
#: Relative negative multiplier accepted on a guessed row (a row on its bound whose exact dual is ≈ 0).
DUAL_TOL = 1e-9


def active_rows(sol: QPSolution, G: np.ndarray | None, h: np.ndarray | None, tol: float) -> np.ndarray:
    """The guess a back-end's answer ``sol`` gives: indices of the rows of G whose dual exceeds
    ``tol·(1 + max z)`` (the cascade's activity rule) or that hold with equality (within
    :data:`PRIMAL_TOL`): a row on its bound with a dual at the back-end's round-off is active too."""
    if G is None or h is None or G.shape[0] == 0:
        return np.zeros(0, dtype=np.intp)
    on_bound = G.dot(sol.x) >= h - PRIMAL_TOL * (1.0 + np.abs(h))
    z = sol.z
    if z is not None and z.size:
        on_bound |= z > tol * (1.0 + z.max())
    return np.flatnonzero(on_bound)


def solve_from_guess(P: np.ndarray, q: np.ndarray, G: np.ndarray | None, h: np.ndarray | None,
                     A: np.ndarray | None, b: np.ndarray | None, W: np.ndarray) -> QPSolution | None:
    """The QP's optimum when the rows ``W`` (indices into G) are its active set, else None (module docstring).

    Shapes: P (nz, nz), q (nz,), G (m, nz), h (m,), A (p, nz), b (p,). The
    duals are returned as the back-ends return them: ``z`` (m,) ≥ 0, zero
    off W, and ``y`` (p,). One compiled call
    (:func:`~redres_baselines.hqp.kernels.warm_start_into`) of
    :func:`solve_from_guess_plain`'s steps (``tests/test_hqp.py`` checks the two agree).
    """
    nz = q.size
    G, h = (np.zeros((0, nz)), np.zeros(0)) if G is None or h is None else (G, h)
    A, b = (np.zeros((0, nz)), np.zeros(0)) if A is None or b is None else (A, b)
    k, p = W.size, A.shape[0]
    sol = np.empty(nz + k + p)
    try:
        status = warm_start_into(P, q, G, h, A, b, W, PRIMAL_TOL, DUAL_TOL, sol)
    except np.linalg.LinAlgError:  # dependent active rows: the back-end decides
        return None
    if status:
        return None
    duals = np.zeros(G.shape[0])
    duals[W] = sol[nz:nz + k]
    return QPSolution(sol[:nz], duals, sol[nz + k:] if p else None, None, "solved", "active-set warm start")


def solve_from_guess_plain(P: np.ndarray, q: np.ndarray, G: np.ndarray | None, h: np.ndarray | None,
                           A: np.ndarray | None, b: np.ndarray | None, W: np.ndarray) -> QPSolution | None:
    """:func:`solve_from_guess` in numpy, step by step: the reference form of the compiled one."""
    nz = q.size
    G, h = (np.zeros((0, nz)), np.zeros(0)) if G is None or h is None else (G, h)
    A, b = (np.zeros((0, nz)), np.zeros(0)) if A is None or b is None else (A, b)
    m, p = G.shape[0], A.shape[0]
    k = W.size
    size = nz + k + p
    K = np.zeros((size, size))
    K[:nz, :nz] = P
    rhs = np.empty(size)
    np.negative(q, out=rhs[:nz])
    if k:
        GW = G[W]
        K[nz:nz + k, :nz] = GW
        K[:nz, nz:nz + k] = GW.T
        rhs[nz:nz + k] = h[W]
    if p:
        K[nz + k:, :nz] = A
        K[:nz, nz + k:] = A.T
        rhs[nz + k:] = b
    try:
        sol = lapack.solve(K, rhs)
    except np.linalg.LinAlgError:  # dependent active rows: the back-end decides
        return None
    residual = K.dot(sol) - rhs  # an ill-conditioned system (nearly dependent rows): the back-end decides
    if not np.abs(residual).max() <= PRIMAL_TOL * (1.0 + np.abs(rhs).max()):
        return None
    z, lam = sol[:nz], sol[nz:nz + k]
    if k and not lam.min() >= -DUAL_TOL * (1.0 + np.abs(lam).max()):  # a row on its bound with λ ≈ 0 may stay
        return None
    if m:
        if not np.all(G.dot(z) <= h + PRIMAL_TOL * (1.0 + np.abs(h))):
            return None
    duals = np.zeros(m)
    duals[W] = lam
    return QPSolution(z, duals, sol[nz + k:] if p else None, None, "solved", "active-set warm start")
