"""The compiled kernel of a distance row (numba): gradient, rate and drift of one pair from coal's witness points.

:class:`~redres.collision.NearestPairs` reads coal's result of a pair (the
distance, the unit normal n and the witness points p₁, p₂) and hands it to
:func:`pair_row_into` with views of Pinocchio's data: the world joint
Jacobians ``data.J`` (6, n), the joint placements ``data.oMi`` and drift
accelerations ``data.a`` (local frames, at q̈ = 0) as rows of (njoints, 12)
and (njoints, 6) arrays, and the geometry placements ``oMg`` (nobjects, 12).
A placement's row is its rotation in column-major order, then its
translation: ``R[i, j] = row[3 j + i]``, ``p = row[9:12]``; a motion's row
is ``[linear; angular]``. The mathematics (steps 2 and 3) are in
:mod:`redres.collision.distance`'s docstring; the arithmetic is that of the
plain form it replaces, in the same order, with 3-vectors as tuples of floats.
Like :mod:`redres.numerics.kernels`: compiled once per machine, no state, no
validation, outputs written into the caller's buffers;
``tests/test_collision_kernels.py`` checks it against the plain form.
"""

from __future__ import annotations

from numba import njit

__all__ = ["distance_terms_into", "pair_row_into"]

_CORE_FLOOR = 1e-9  # [m] floor of the core distance φ in the 1/φ terms
_RANK_TOL = 1e-10  # a 2x2 H with det < _RANK_TOL·tr² is taken as rank one (parallel segments)


@njit(cache=True, inline="always")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def _cross(a, b):
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@njit(cache=True, inline="always")
def _column(m, j, c):
    """Column c of the rotation of placement row j of ``m`` (c = 3: its translation), a 3-tuple."""
    return m[j, 3 * c], m[j, 3 * c + 1], m[j, 3 * c + 2]


@njit(cache=True)
def _world_drift(placements, drifts, j):
    """Joint j's drift acceleration in the world frame, ``oMi[j].act(a[j])``: (linear, angular) 3-tuples."""
    al0, al1, al2 = drifts[j, 0], drifts[j, 1], drifts[j, 2]
    an0, an1, an2 = drifts[j, 3], drifts[j, 4], drifts[j, 5]
    e0, e1, e2 = _column(placements, j, 0), _column(placements, j, 1), _column(placements, j, 2)
    ang = (e0[0] * an0 + e1[0] * an1 + e2[0] * an2, e0[1] * an0 + e1[1] * an1 + e2[1] * an2,
           e0[2] * an0 + e1[2] * an1 + e2[2] * an2)
    rl = (e0[0] * al0 + e1[0] * al1 + e2[0] * al2, e0[1] * al0 + e1[1] * al1 + e2[1] * al2,
          e0[2] * al0 + e1[2] * al1 + e2[2] * al2)
    pxw = _cross(_column(placements, j, 3), ang)
    return (rl[0] + pxw[0], rl[1] + pxw[1], rl[2] + pxw[2]), ang


@njit(cache=True)
def _quadratic_pinv(h11, h12, h22, w1, w2):
    """``wᵀ H⁺ w`` for the symmetric positive semi-definite 2×2 H = [[h11, h12], [h12, h22]]."""
    tr = h11 + h22
    if tr <= 0.0:
        return 0.0
    det = h11 * h22 - h12 * h12
    if det > _RANK_TOL * tr * tr:
        return (h22 * w1 * w1 - 2.0 * h12 * w1 * w2 + h11 * w2 * w2) / det
    return (h11 * w1 * w1 + 2.0 * h12 * w1 * w2 + h22 * w2 * w2) / (tr * tr)  # rank one: H⁺ = H / tr²


@njit(cache=True)
def _slide(half, frames, g, core, sign, n, ndot, omega):
    """Whether the witness of a segment of half length ``half`` slides (inside it); its u (3-tuple) and w.

    ``frames[g]`` the segment's placement (axis e: its local z), ``core`` its
    core point, ``sign`` −1 for object 1, +1 for object 2; u = sign·e and
    ``w = ṅᵀu + sign nᵀ(ω × e)`` with ``ndot`` = ṅ (module docstring of
    :mod:`redres.collision.distance`).
    """
    e = _column(frames, g, 2)
    o = _column(frames, g, 3)
    s = e[0] * (core[0] - o[0]) + e[1] * (core[1] - o[1]) + e[2] * (core[2] - o[2])
    u = (sign * e[0], sign * e[1], sign * e[2])
    if not abs(s) < half * (1.0 - 1e-9) - 1e-12:
        return False, u, 0.0
    return True, u, _dot(ndot, u) + sign * _dot(n, _cross(omega, e))


@njit(cache=True)
def _sliding(k, half, geoms, frames, n, cores, omegas, ndot, phi):
    """``wᵀ H⁺ w`` of the witness points of pair k that slide inside a segment (H = Uᵀ P U / φ)."""
    count = 0
    ua = ub = (0.0, 0.0, 0.0)
    wa = wb = 0.0
    for side in range(2):
        if half[k, side] == 0.0:
            continue
        inside, u, w = _slide(half[k, side], frames, geoms[k, side], cores[side], 2.0 * side - 1.0, n, ndot,
                              omegas[side])
        if inside:
            if count == 0:
                ua, wa = u, w
            else:
                ub, wb = u, w
            count += 1
    if count == 0:
        return 0.0
    sa = _dot(ua, n)
    pa = (ua[0] - sa * n[0], ua[1] - sa * n[1], ua[2] - sa * n[2])  # P u
    if count == 1:
        h = _dot(pa, pa) / phi
        return wa * wa / h if h > 0.0 else 0.0
    sb = _dot(ub, n)
    pb = (ub[0] - sb * n[0], ub[1] - sb * n[1], ub[2] - sb * n[2])
    return _quadratic_pinv(_dot(pa, pa) / phi, _dot(pa, pb) / phi, _dot(pb, pb) / phi, wa, wb)


@njit(cache=True)
def pair_row_into(k, r, d, normal, p1, p2, radius, half, analytic, joints, geoms, supports, J, dq,
                  placements, drifts, frames, motion, distance, gradient, rate, drift):
    """Row ``r`` of a distance block from coal's result of candidate pair ``k``: d, ∇d, ḋ and d̈ at q̈ = 0.

    Parameters
    ----------
    k, r : the pair (index of the candidate tables) and the row written.
    d : coal's distance [m]; ``normal`` (3,) n, from object 1 to object 2;
        ``p1``, ``p2`` (3,) the witness points [m].
    radius, half : (pairs, 2) the objects' core radii and half lengths [m]
        (:func:`~redres.collision.shape_core`); ``analytic`` (pairs,) bool.
    joints, geoms : (pairs, 2) int, each object's joint and geometry index.
    supports : (pairs, 2, n) 1.0 on the velocity coordinates of the joints
        that move each object, else 0.0.
    J : (6, n) the world joint Jacobians [linear; angular]; ``dq`` (n,) q̇.
    placements, drifts : (njoints, 12) ``oMi``, (njoints, 6) ``a`` (local,
        at q̈ = 0) [m/s², rad/s²]; ``frames`` (nobjects, 12) ``oMg``.
    motion : (nobjects, 6) [ṗ; p̈] of the objects fixed in the world
        [m/s, m/s²] (zero unless the object moves along a path).
    distance, rate, drift : (rows,), ``gradient`` (rows, n): the outputs,
        row r written [m, m/rad, m/s, m/s²].
    """
    n = (normal[0], normal[1], normal[2])
    r1, r2 = radius[k, 0], radius[k, 1]
    c1 = (p1[0] - r1 * n[0], p1[1] - r1 * n[1], p1[2] - r1 * n[2])
    c2 = (p2[0] + r2 * n[0], p2[1] + r2 * n[1], p2[2] + r2 * n[2])
    x1, x2 = _cross(c1, n), _cross(c2, n)
    # ∇d = (nᵀJ_v + (c₂ × n)ᵀJ_ω) s₂ − (nᵀJ_v + (c₁ × n)ᵀJ_ω) s₁; V_i = Σ s_i q̇ ⁰J: the objects' [v_O; ω]
    lin1 = lin2 = ang1 = ang2 = (0.0, 0.0, 0.0)
    ddist = 0.0
    for col in range(dq.shape[0]):
        s1, s2 = supports[k, 0, col], supports[k, 1, col]
        if s1 == 0.0 and s2 == 0.0:
            gradient[r, col] = 0.0
            continue
        jl = (J[0, col], J[1, col], J[2, col])
        ja = (J[3, col], J[4, col], J[5, col])
        g = (_dot(n, jl) + _dot(x2, ja)) * s2 - (_dot(n, jl) + _dot(x1, ja)) * s1
        gradient[r, col] = g
        ddist += g * dq[col]
        m1, m2 = s1 * dq[col], s2 * dq[col]
        lin1 = (lin1[0] + m1 * jl[0], lin1[1] + m1 * jl[1], lin1[2] + m1 * jl[2])
        ang1 = (ang1[0] + m1 * ja[0], ang1[1] + m1 * ja[1], ang1[2] + m1 * ja[2])
        lin2 = (lin2[0] + m2 * jl[0], lin2[1] + m2 * jl[1], lin2[2] + m2 * jl[2])
        ang2 = (ang2[0] + m2 * ja[0], ang2[1] + m2 * ja[1], ang2[2] + m2 * ja[2])
    wc1, wc2 = _cross(ang1, c1), _cross(ang2, c2)
    v1 = (lin1[0] + wc1[0], lin1[1] + wc1[1], lin1[2] + wc1[2])  # the core points' velocities ċ
    v2 = (lin2[0] + wc2[0], lin2[1] + wc2[1], lin2[2] + wc2[2])
    # nᵀ(a₂ − a₁): a = a_O + α × c + ω × ċ, nᵀ(α × c) = αᵀ(c × n); a moving obstacle translates (ω = 0)
    acc = moving = 0.0
    if joints[k, 0]:
        a_lin, a_ang = _world_drift(placements, drifts, joints[k, 0])
        acc -= _dot(n, a_lin) + _dot(x1, a_ang) + _dot(n, _cross(ang1, v1))
    else:
        g1 = geoms[k, 0]
        v1 = (motion[g1, 0], motion[g1, 1], motion[g1, 2])
        acc -= n[0] * motion[g1, 3] + n[1] * motion[g1, 4] + n[2] * motion[g1, 5]
        moving -= _dot(n, v1)
    if joints[k, 1]:
        a_lin, a_ang = _world_drift(placements, drifts, joints[k, 1])
        acc += _dot(n, a_lin) + _dot(x2, a_ang) + _dot(n, _cross(ang2, v2))
    else:
        g2 = geoms[k, 1]
        v2 = (motion[g2, 0], motion[g2, 1], motion[g2, 2])
        acc += n[0] * motion[g2, 3] + n[1] * motion[g2, 4] + n[2] * motion[g2, 5]
        moving += _dot(n, v2)
    if analytic[k]:
        phi = max(d + r1 + r2, _CORE_FLOOR)
        dd = (v2[0] - v1[0], v2[1] - v1[1], v2[2] - v1[2])
        nd = _dot(n, dd)
        perp = (dd[0] - nd * n[0], dd[1] - nd * n[1], dd[2] - nd * n[2])  # P δ̇
        acc += _dot(perp, perp) / phi
        if half[k, 0] != 0.0 or half[k, 1] != 0.0:
            ndot = (perp[0] / phi, perp[1] / phi, perp[2] / phi)
            acc -= _sliding(k, half, geoms, frames, n, (c1, c2), (ang1, ang2), ndot, phi)
    distance[r], rate[r], drift[r] = d, ddist + moving, acc


@njit(cache=True)
def distance_terms_into(distance, gradient, rate, drift, d_safe, gain, c, A, kc, tau, dtau):
    """Proposition 1's terms of distance rows ``f = d − d_safe ≥ 0`` with gain k, into the stacked buffers.

    ``distance``, ``rate``, ``drift`` (rows,) d, ḋ, d̈ at q̈ = 0 and
    ``gradient`` (rows, n) ∇d (:class:`~redres.collision.NearestPairs`' rows);
    written: ``c = ḋ``, ``A = ∇d``, ``k_c = d̈₀``, ``τ = k (d − d_safe)``,
    ``τ̇ = k ḋ`` (see :class:`~redres.constraints.DistanceConstraint`).
    """
    for i in range(distance.shape[0]):
        c[i] = rate[i]
        kc[i] = drift[i]
        tau[i] = gain * (distance[i] - d_safe)
        dtau[i] = gain * rate[i]
        for j in range(gradient.shape[1]):
            A[i, j] = gradient[i, j]
