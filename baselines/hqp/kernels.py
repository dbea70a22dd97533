"""Compiled element-wise steps of the ``hqp`` cascade (numba).

A cascade step on a 7-joint arm handles vectors of 3 to 30 entries: through
numpy every comparison, bound and mask is a call of about a µs, and the
bookkeeping between the levels (which rows hold, which are violated, the bounds
passed on) was a chain of such calls. These kernels do the same element-wise
arithmetic, in the same order (so the same numbers), in compiled loops; the
matrix-vector products stay with BLAS (``ndarray.dot``) in the callers, so that
every row value r = C x is the one the straightforward form computes.

:func:`warm_start_into` is the warm start's KKT solve and its checks
(:mod:`redres_baselines.hqp.warm`): its residual and row values are loops,
as they only decide whether a guessed active set holds.

They validate nothing: :mod:`redres_baselines.hqp.cascade` and
:mod:`redres_baselines.hqp` call them with arrays built once per run from
checked levels. ``tests/test_cascade_kernels.py`` checks each against its numpy form.
Compiled once per machine (numba's on-disk cache).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["hqp_rows", "within", "below", "own_rows", "keep_rows", "mark_active", "kkt_solve",
           "count_violated", "slack_into", "warm_start_into"]


@njit(cache=True)
def hqp_rows(J, ddx_d, drift, de, e, kp, kd, A_c, kc, dtau, v, c_lower, c_upper, inv_dt, A, b, C, k, lower, upper):
    """Fill ``hqp``'s level data from one step's terms; return a sum of them (non-finite iff one is, or overflow).

    Task (m rows): ``A = J``, ``b = ẍ_d − J̇q̇ + K_D ė + K_P e`` (42) (the
    order of :func:`redres.resolver.clik_acceleration`). Constraints (r rows):
    ``C = A_c``, ``k = k_c + τ̇``, and the one-step (34) bounds
    ``lower = (c_lower − v)/dt − k``, ``upper = (c_upper − v)/dt − k``
    (``inv_dt`` = 1/dt). The sum covers A, b, C, k and v: the bounds are NaN
    only if v or k is (the thresholds are checked when the set is bound).
    """
    m, n = J.shape
    total = 0.0
    for i in range(m):
        b[i] = ddx_d[i] - drift[i] + kd[i] * de[i] + kp[i] * e[i]
        total += b[i]
        for j in range(n):
            A[i, j] = J[i, j]
            total += J[i, j]
    for i in range(A_c.shape[0]):
        for j in range(n):
            C[i, j] = A_c[i, j]
            total += A_c[i, j]
        k[i] = kc[i] + dtau[i]
        lower[i] = (c_lower[i] - v[i]) * inv_dt - k[i]
        upper[i] = (c_upper[i] - v[i]) * inv_dt - k[i]
        total += k[i] + v[i]
    return total


@njit(cache=True)
def within(r, lower, upper):
    """Whether ``lower_i ≤ r_i ≤ upper_i`` for every i (False on NaN); ±inf bounds hold for finite r."""
    for i in range(r.shape[0]):
        if not (lower[i] <= r[i] <= upper[i]):
            return False
    return True


@njit(cache=True)
def below(g, h):
    """Whether ``g_i ≤ h_i`` for every i (False on NaN)."""
    for i in range(g.shape[0]):
        if not g[i] <= h[i]:
            return False
    return True


@njit(cache=True)
def own_rows(C, lower, upper, iu, il, Gx, h):
    """A level's rows of ``G x ≤ h``: ``Gx = [C_u; −C_l]`` (nu + nl, n) and ``h = [u_u; −l_l]`` (nu + nl,).

    ``iu`` / ``il``: the rows of C with a finite upper / lower bound.
    """
    nu = iu.shape[0]
    for t in range(nu):
        i = iu[t]
        Gx[t, :] = C[i, :]
        h[t] = upper[i]
    for t in range(il.shape[0]):
        i = il[t]
        for j in range(C.shape[1]):
            Gx[nu + t, j] = -C[i, j]
        h[nu + t] = -lower[i]


@njit(cache=True)
def keep_rows(C, r, lower, upper, iu, il, inside, violated_tol, zero_row, margin, offset,
              violated, active, Gk, hk, owners, E):
    """How a level's inequality rows pass to the levels below (see :mod:`redres_baselines.hqp.cascade`).

    ``r`` = C x at the level's optimum x (unused when ``inside``: every row is
    then within its bounds). Row i is violated when ``|r_i − Π(r_i)| >
    violated_tol·(1 + |Π(r_i)|)`` (Π: the clip to [l_i, u_i]; never when
    ``inside``): ``violated[i]`` is set, so is ``active[offset + i]``, and its
    row C_i is appended to E (kept as an equality). Every other G row of
    ``[C_u; −C_l]`` whose C row has ``‖C_i‖² > zero_row`` is appended to
    ``Gk`` with the bound ``max(u_i, r_i)`` (upper side) or ``−min(l_i, r_i)``
    (lower side) (u_i, −l_i when ``inside``) widened by ``margin·(1 + |bound|)``
    in ``hk`` and ``offset + i`` in ``owners``.

    Returns ``(number of violated rows, number of rows appended to Gk)``.
    """
    m, n = C.shape
    n_violated = 0
    for i in range(m):
        bad = False
        if not inside:
            proj = min(max(r[i], lower[i]), upper[i])
            bad = abs(r[i] - proj) > violated_tol * (1.0 + abs(proj))
        violated[i] = bad
        if bad:
            active[offset + i] = True
            E[n_violated, :] = C[i, :]
            n_violated += 1
    nu = iu.shape[0]
    n_live = 0
    for t in range(nu + il.shape[0]):
        i = iu[t] if t < nu else il[t - nu]
        if violated[i]:
            continue
        norm2 = 0.0
        for j in range(n):
            norm2 += C[i, j] * C[i, j]
        if not norm2 > zero_row:  # a zero row constrains nothing
            continue
        if t < nu:
            bound = upper[i] if inside else max(upper[i], r[i])
            Gk[n_live, :] = C[i, :]
        else:
            bound = -lower[i] if inside else -min(lower[i], r[i])
            for j in range(n):
                Gk[n_live, j] = -C[i, j]
        hk[n_live] = bound + margin * (1.0 + abs(bound))
        owners[n_live] = offset + i
        n_live += 1
    return n_violated, n_live


@njit(cache=True)
def mark_active(active, z, offset, own, iu, il, fix_owner, tol):
    """Set the activity of a QP's rows from its duals z (rows: [own upper; own lower; inherited]).

    A row is active when its dual exceeds ``tol·(1 + max z)``. ``own``: the QP
    has rows of its own (level rows ``offset + i`` of the flat mask, ``iu`` /
    ``il`` its rows with a finite upper / lower bound); ``fix_owner``: the flat
    index of each inherited row (may be empty). Every row named is first reset.
    """
    threshold = tol * (1.0 + z.max())
    start = 0
    if own:
        nu, nl = iu.shape[0], il.shape[0]
        for i in range(nu):
            active[offset + iu[i]] = False
        for i in range(nl):
            active[offset + il[i]] = False
        for t in range(nu):
            if z[t] > threshold:
                active[offset + iu[t]] = True
        for t in range(nl):
            if z[nu + t] > threshold:
                active[offset + il[t]] = True
        start = nu + nl
    for t in range(fix_owner.shape[0]):
        active[fix_owner[t]] = False
    for t in range(fix_owner.shape[0]):
        if z[start + t] > threshold:
            active[fix_owner[t]] = True


@njit(cache=True)
def kkt_solve(Px, rhs, N, d, K, B):
    """x of the KKT system ``[[P_x, Nᵀ], [N, 0]] [x; λ] = [rhs; d]`` (LAPACK gesv).

    ``K`` (n + p, n + p) with ``K[n:, n:]`` = 0 and ``B`` (n + p,) are the
    caller's work arrays (overwritten).
    """
    n = Px.shape[0]
    K[:n, :n] = Px
    K[:n, n:] = N.T
    K[n:, :n] = N
    B[:n] = rhs
    B[n:] = d
    return np.linalg.solve(K, B)[:n]


@njit(cache=True)
def count_violated(w, r, tol):
    """The number of rows with ``|w_i| > tol·(1 + |r_i − w_i|)`` (w: slacks, r: row values C x)."""
    count = 0
    for i in range(w.shape[0]):
        if abs(w[i]) > tol * (1.0 + abs(r[i] - w[i])):
            count += 1
    return count


@njit(cache=True)
def slack_into(r, lower, upper, out):
    """``out = r − Π_[lower, upper](r)``: the inequality part of a level's slack."""
    for i in range(r.shape[0]):
        out[i] = r[i] - min(max(r[i], lower[i]), upper[i])


@njit(cache=True)
def warm_start_into(P, q, G, h, A, b, W, primal_tol, dual_tol, out):
    """:func:`~redres_baselines.hqp.warm.solve_from_guess_plain` compiled: the KKT solve of the guessed active set.

    P (nz, nz), q (nz,), G (m, nz), h (m,), A (p, nz), b (p,) (m, p may be 0),
    W (k,) the guessed rows of G. Writes (z, λ, μ) (nz + k + p,) into ``out``
    and returns 0 when the guess is the QP's active set (residual, λ ≥ 0 and
    G z ≤ h within the tolerances, as the plain form checks them); 1: an
    ill-conditioned system, 2: a negative multiplier, 3: a violated row. A
    singular system raises ``LinAlgError`` (LAPACK gesv), as the plain form's solve.
    """
    nz, m, p, k = q.shape[0], G.shape[0], A.shape[0], W.shape[0]
    size = nz + k + p
    K = np.zeros((size, size))
    rhs = np.empty(size)
    for i in range(nz):
        for j in range(nz):
            K[i, j] = P[i, j]
        rhs[i] = -q[i]
    for t in range(k):
        row = W[t]
        for j in range(nz):
            K[nz + t, j] = K[j, nz + t] = G[row, j]
        rhs[nz + t] = h[row]
    for t in range(p):
        for j in range(nz):
            K[nz + k + t, j] = K[j, nz + k + t] = A[t, j]
        rhs[nz + k + t] = b[t]
    sol = np.linalg.solve(K, rhs)
    worst, scale = 0.0, 0.0
    for i in range(size):  # the residual of the solve: an ill-conditioned system is the back-end's to decide
        acc = -rhs[i]
        for j in range(size):
            acc += K[i, j] * sol[j]
        worst = max(worst, abs(acc))
        scale = max(scale, abs(rhs[i]))
        out[i] = sol[i]
    if not worst <= primal_tol * (1.0 + scale):
        return 1
    if k:
        lowest, largest = np.inf, 0.0
        for t in range(k):
            lowest = min(lowest, sol[nz + t])
            largest = max(largest, abs(sol[nz + t]))
        if not lowest >= -dual_tol * (1.0 + largest):  # a row on its bound with λ ≈ 0 may stay
            return 2
    for i in range(m):
        acc = 0.0
        for j in range(nz):
            acc += G[i, j] * sol[j]
        if not acc <= h[i] + primal_tol * (1.0 + abs(h[i])):
            return 3
    return 0
