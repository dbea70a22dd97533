"""Compiled element-wise steps of the ``hqp`` cascade (numba).

A cascade step on a 7-joint arm handles vectors of 3 to 30 entries: through
numpy every comparison, bound and mask is a call of about a µs, and the
bookkeeping between the levels (which rows hold, which are violated, the bounds
passed on) was a chain of such calls. These kernels do the same element-wise
arithmetic, in the same order (so the same numbers), in compiled loops; the
matrix-vector products stay with BLAS (``ndarray.dot``) in the callers, so that
every row value r = C x is the one the straightforward form computes.

They validate nothing: :mod:`redres_baselines.hierarchy` and
:mod:`redres_baselines.hqp` call them with arrays built once per run from
checked levels. ``tests/test_fast_paths.py`` checks each against its numpy form.
Compiled once per machine (numba's on-disk cache).
"""

from __future__ import annotations

from numba import njit

__all__ = ["hqp_rows", "within", "below", "own_rows", "keep_rows", "slack_into"]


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
def keep_rows(C, r, lower, upper, iu, il, inside, violated_tol, zero_row, margin, hk, violated, live):
    """How a level's inequality rows pass to the levels below (see :mod:`redres_baselines.hierarchy`).

    ``r`` = C x at the level's optimum x (unused when ``inside``: every row is
    then within its bounds). Row i is violated when ``|r_i − Π(r_i)| >
    violated_tol·(1 + |Π(r_i)|)`` (Π: the clip to [l_i, u_i]; never when
    ``inside``). The G rows ``[C_u; −C_l]`` get the bounds ``hk = [max(u, r);
    −min(l, r)]`` (``[u; −l]`` when ``inside``) widened by ``margin·(1 + |hk|)``,
    and ``live`` is False for a G row whose C row is violated or has
    ``‖C_i‖² ≤ zero_row``. Writes ``hk``, ``live`` (nu + nl,) and ``violated``
    (m,); returns ``(number violated, number live)``.
    """
    m, n = C.shape
    n_violated = 0
    for i in range(m):
        bad = False
        if not inside:
            proj = min(max(r[i], lower[i]), upper[i])
            bad = abs(r[i] - proj) > violated_tol * (1.0 + abs(proj))
        violated[i] = bad
        n_violated += bad
    nu = iu.shape[0]
    n_live = 0
    for t in range(nu + il.shape[0]):
        i = iu[t] if t < nu else il[t - nu]
        if t < nu:
            bound = upper[i] if inside else max(upper[i], r[i])
        else:
            bound = -lower[i] if inside else -min(lower[i], r[i])
        hk[t] = bound + margin * (1.0 + abs(bound))
        norm2 = 0.0
        for j in range(n):
            norm2 += C[i, j] * C[i, j]
        live[t] = norm2 > zero_row and not violated[i]
        n_live += live[t]
    return n_violated, n_live


@njit(cache=True)
def slack_into(r, lower, upper, out):
    """``out = r − Π_[lower, upper](r)``: the inequality part of a level's slack."""
    for i in range(r.shape[0]):
        out[i] = r[i] - min(max(r[i], lower[i]), upper[i])
