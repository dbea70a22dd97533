"""Compiled kernels of the control step (numba).

vjwln's weights (43)–(44) and WLN solves (40)–(47), and the damped least
norm the other WLN-type methods share. A step on a 7-joint arm is a few dozen operations on arrays of 3 to 30
entries; through numpy each costs a call (about a µs), which made the step a
chain of per-call overheads. These kernels do the same arithmetic, in the
same order, in compiled loops and LAPACK calls (numba's ``np.linalg``), but
for the weighted path (45)–(47), which solves Tᵀ W_p T by Cholesky in loops
(:func:`_spd_solve`): the same answer to round-off. They
hold no state and validate nothing: the resolvers build consistent inputs
once per run and read their outputs. The vectors a kernel produces are written
into arrays its caller passes (fresh ones where the result leaves the
resolver): an array created inside a kernel costs about a µs to hand back to
Python, more than most kernels' arithmetic. The formulas, the choices behind them
and the equation numbers are in :mod:`redres.vjwln`'s and
:mod:`redres.numerics.linalg`'s docstrings; ``tests/test_fast_paths.py`` checks every
kernel against the plain numpy form of the same equations.

Compiled once per machine (numba's on-disk cache, ``cache=True``), then
loaded in a few milliseconds by every process.
"""

from __future__ import annotations

from math import atan, inf, pi, sqrt

import numpy as np
from numba import njit

__all__ = ["heading_weights", "projection_weights", "wln_exact", "wln_exact_rows", "wln_weighted", "realized_rate",
           "exact_inverse", "exact_pinv", "spans_joint_space", "damped_least_norm", "variable_damping",
           "double_integrator_step", "binding_and_residual"]

_TWO_OVER_PI = 2.0 / pi

#: W_p's entries are capped here: (46) is +inf at w = 0.
WP_MAX = 1e12


@njit(cache=True, inline="always")
def _heading_room(v: float, lower: float, upper: float, direction: float) -> float:
    """Distance to the threshold a row heads for: ``v − lower`` down, ``upper − v`` up, +inf at rest."""
    if direction < 0.0:
        return v - lower
    if direction > 0.0:
        return upper - v
    return inf


@njit(cache=True)
def heading_weights(v, lower, upper, nu, real, alpha, use_real, w):
    """Diagonal of W⁻¹ written into ``w`` (r,), eq. (43)–(44) for two-sided rows: ``(2/π) arctan(max(d, 0)/α)``.

    ``v``, ``lower``, ``upper``: the rows' virtual joints and thresholds (r,);
    ``nu`` (r,): the previous step's ν, whose signs are the directions; with
    ``use_real`` (the weighted path, r > n) d is the smaller of the distances
    read from ν and from ``real`` (r,), the previous realized rate. A row at
    rest (direction 0) heads for no threshold (weight 1).
    """
    for i in range(v.shape[0]):
        d = _heading_room(v[i], lower[i], upper[i], nu[i])
        if use_real:
            d = min(d, _heading_room(v[i], lower[i], upper[i], real[i]))
        w[i] = _TWO_OVER_PI * atan(max(d, 0.0) / alpha)


@njit(cache=True)
def variable_damping(sigma, threshold, damping_max):
    """λ² of eq. (13): ``(1 − σ/ε) λ_max²`` if σ < ε else 0 (σ = σ̃²_min, ε = threshold)."""
    if sigma >= threshold or damping_max == 0.0:
        return 0.0
    return (1.0 - max(sigma, 0.0) / threshold) * damping_max**2


@njit(cache=True)
def _damped_solve(gram, b, eps, damping_max):
    """``(M⁻¹ b, σ, λ²)`` with ``M = gram + λ² I`` and the variable damping (13) on σ = λ_min(gram)."""
    sigma = np.linalg.eigvalsh(gram)[0]
    lam2 = variable_damping(sigma, eps, damping_max)
    if lam2 > 0.0:
        gram = gram.copy()
        for i in range(gram.shape[0]):
            gram[i, i] += lam2
    return np.linalg.solve(gram, b), sigma, lam2


@njit(cache=True)
def damped_least_norm(J, y, winv, threshold, damping_max, out):
    """``W⁻¹ Jᵀ (J W⁻¹ Jᵀ + λ² I)⁻¹ y`` into ``out`` (n,), with the variable damping (13) on σ = λ_min(J W⁻¹ Jᵀ).

    ``J`` (m, n), ``y`` (m,), ``winv`` (n,) the diagonal of W⁻¹ (ones: the
    DLS / LN case), ``threshold`` ε and ``damping_max`` λ_max of (13). Returns ``(σ, λ²)``.
    """
    JW = J * winv
    x, sigma, lam2 = _damped_solve(JW @ J.T, y, threshold, damping_max)
    out[:] = JW.T @ x
    return sigma, lam2


@njit(cache=True)
def wln_exact(J, pinv, proj, w, k, reference, eps, damping_max, ddq, nu, dv):
    """The WLN step (40)/(42) for r ≤ n through T_c⁻¹ = [A⁺, K_c], written without K_c.

    Parameters: ``J`` (m, n) task Jacobian; ``pinv`` = A⁺ (n, r); ``proj`` =
    K_c K_cᵀ = I − A⁺A (n, n), the projector on ker A; ``w`` (r,) the
    diagonal of W⁻¹ on the constraint rows (the completion rows have weight 1);
    ``k`` (r,) = k_c + k_t; ``reference`` (m,) the CLIK acceleration; ``eps``,
    ``damping_max``: ε and λ_max of (13).

    With J_v = J [A⁺, K_c] and W⁻¹ = diag(w, I), everything the step needs
    depends on K_c only through K_c K_cᵀ (any orthonormal basis gives the same
    q̈):

        J_v W⁻¹ J_vᵀ = (J A⁺) diag(w) (J A⁺)ᵀ + J P Jᵀ,   b = reference + J A⁺ k,
        y = (J_v W⁻¹ J_vᵀ + λ² I)⁻¹ b,   ν = (J A⁺)ᵀ y,   v̇ = w ν,
        q̈ = A⁺ (v̇ − k) + P Jᵀ y.

    Writes q̈ (n,), ν (r,) and v̇ (r,) (of the constraint rows) into ``ddq``,
    ``nu``, ``dv``; returns ``(σ, λ²)``.
    """
    JA = J @ pinv
    JP = J @ proj
    gram = (JA * w) @ JA.T + JP @ J.T
    b = reference + JA @ k
    y, sigma, lam2 = _damped_solve(gram, b, eps, damping_max)
    nu[:] = y @ JA
    dv[:] = w * nu
    ddq[:] = pinv @ (dv - k) + y @ JP
    return sigma, lam2


@njit(cache=True)
def wln_exact_rows(J, A, pinv, w, k, reference, eps, damping_max, ddq, nu, dv):
    """:func:`wln_exact` without the projector: ``J P = J − (J A⁺) A`` (O(m r n), not O(m n²)).

    For rows A (r, n) that change every step (a task-space constraint), where
    forming ``P = I − A⁺A`` (n, n) each step costs more than the step; ``pinv``
    = A⁺ (n, r) from :func:`exact_pinv`. The products are loops (m, r ≤ a few:
    a BLAS call per product cost more than its arithmetic), the damped solve
    is :func:`wln_exact`'s. Other parameters and the returns as for :func:`wln_exact`.
    """
    m, n = J.shape
    r = A.shape[0]
    JA = np.zeros((m, r))  # J A⁺
    JP = np.empty((m, n))  # J P = J − (J A⁺) A
    b = np.empty(m)  # reference + J A⁺ k
    for i in range(m):
        for a in range(r):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * pinv[j, a]
            JA[i, a] = acc
        for j in range(n):
            acc = J[i, j]
            for a in range(r):
                acc -= JA[i, a] * A[a, j]
            JP[i, j] = acc
        acc = reference[i]
        for a in range(r):
            acc += JA[i, a] * k[a]
        b[i] = acc
    gram = np.empty((m, m))  # (J A⁺) diag(w) (J A⁺)ᵀ + J P Jᵀ, symmetric
    for i in range(m):
        for h in range(i + 1):
            acc = 0.0
            for a in range(r):
                acc += JA[i, a] * w[a] * JA[h, a]
            for j in range(n):
                acc += JP[i, j] * J[h, j]
            gram[i, h] = gram[h, i] = acc
    y, sigma, lam2 = _damped_solve(gram, b, eps, damping_max)
    for a in range(r):  # ν = (J A⁺)ᵀ y
        acc = 0.0
        for i in range(m):
            acc += y[i] * JA[i, a]
        nu[a] = acc
        dv[a] = w[a] * acc
    for j in range(n):  # q̈ = A⁺ (v̇ − k) + (J P)ᵀ y
        acc = 0.0
        for a in range(r):
            acc += pinv[j, a] * (dv[a] - k[a])
        for i in range(m):
            acc += y[i] * JP[i, j]
        ddq[j] = acc
    return sigma, lam2


@njit(cache=True, inline="always")
def _projection_weight(w: float) -> float:
    """One entry of W_p, eq. (46): ``(1 − w)² / (0.1 (w² + 8 w))``, capped at ``WP_MAX`` (+inf at w = 0)."""
    wc = max(w, 1e-13)
    return min((1.0 - wc) ** 2 / (0.1 * (wc * wc + 8.0 * wc)), WP_MAX)


@njit(cache=True)
def projection_weights(w):
    """Diagonal of W_p (r,), eq. (46), of the weights w (r,)."""
    out = np.empty(w.shape[0])
    for i in range(w.shape[0]):
        out[i] = _projection_weight(w[i])
    return out


@njit(cache=True)
def wln_weighted(J, T, w, k, n_free, reference, wp_regularization, eps, damping_max, ddq, nu, dv):
    """The WLN step (40) for r > n through the weighted left inverse (45)–(47).

    ``T`` = [A; K_cᵀ] (r + n_free, n): the constraint rows, then the completion
    rows (weight 1, no drift, W_p = 0 before the regularization); ``w``, ``k``
    (r,) as in :func:`wln_exact`; ``wp_regularization`` = ρ_p of W_p + ρ_p I.

        W_p = (1 − w)² / (0.1 (w² + 8 w))  (46), capped at WP_MAX,
        T_c^# = (Tᵀ W_p T)⁻¹ Tᵀ W_p  (45),   J_v = J T_c^#,
        ν = J_vᵀ (J_v W⁻¹ J_vᵀ + λ² I)⁻¹ (reference + J_v k),   v̇ = W⁻¹ ν,
        q̈ = T_c^# (v̇ − k)  (47).

    Writes q̈ (n,), ν (r,) and v̇ (r,) (of the constraint rows) into ``ddq``,
    ``nu``, ``dv``; returns ``(σ, λ²)``.
    """
    r = w.shape[0]
    m, n = J.shape
    rows = r + n_free
    winv = np.ones(rows)
    kk = np.zeros(rows)
    wp = np.full(rows, wp_regularization)
    for i in range(r):
        winv[i] = w[i]
        kk[i] = k[i]
        wp[i] += _projection_weight(w[i])
    # the products are loops: at these sizes (n ≤ a few dozen) a BLAS call costs more than its arithmetic
    TW = np.empty((n, rows))  # Tᵀ W_p
    gram_t = np.empty((n, n))  # Tᵀ W_p T, symmetric positive definite (ρ_p > 0, T of full column rank)
    for a in range(n):
        for i in range(rows):
            TW[a, i] = T[i, a] * wp[i]
        for c in range(a + 1):
            acc = 0.0
            for i in range(rows):
                acc += TW[a, i] * T[i, c]
            gram_t[a, c] = gram_t[c, a] = acc
    T_map = _spd_solve(gram_t, TW)  # T_c^# (n, rows), (45)
    J_v = np.empty((m, rows))
    b = np.empty(m)  # reference + J_v k
    for i in range(m):
        for c in range(rows):
            acc = 0.0
            for a in range(n):
                acc += J[i, a] * T_map[a, c]
            J_v[i, c] = acc
        acc = reference[i]
        for c in range(r):
            acc += J_v[i, c] * kk[c]
        b[i] = acc
    gram = np.empty((m, m))  # J_v W⁻¹ J_vᵀ
    for i in range(m):
        for h in range(i + 1):
            acc = 0.0
            for c in range(rows):
                acc += J_v[i, c] * winv[c] * J_v[h, c]
            gram[i, h] = gram[h, i] = acc
    y, sigma, lam2 = _damped_solve(gram, b, eps, damping_max)
    rate = np.empty(rows)  # v̇ − k, v̇ = W⁻¹ ν, ν = J_vᵀ y
    for c in range(rows):
        acc = 0.0
        for i in range(m):
            acc += y[i] * J_v[i, c]
        if c < r:
            nu[c] = acc
            dv[c] = winv[c] * acc
        rate[c] = winv[c] * acc - kk[c]
    for a in range(n):  # q̈ = T_c^# (v̇ − k), (47)
        acc = 0.0
        for c in range(rows):
            acc += T_map[a, c] * rate[c]
        ddq[a] = acc
    return sigma, lam2


@njit(cache=True)
def _spd_solve(G, B):
    """``G⁻¹ B`` for a symmetric positive definite G (n, n) and B (n, p): Cholesky G = L Lᵀ, in loops.

    When a pivot is not positive (G not numerically positive definite, or not
    finite) it is LAPACK's LU (``np.linalg.solve``), which raises
    ``LinAlgError`` for a singular or non-finite G.
    """
    n, p = B.shape
    L = np.zeros((n, n))
    for j in range(n):
        d = G[j, j]
        for h in range(j):
            d -= L[j, h] * L[j, h]
        if not d > 0.0:
            return np.linalg.solve(G, B)
        pivot = sqrt(d)
        L[j, j] = pivot
        for i in range(j + 1, n):
            acc = G[i, j]
            for h in range(j):
                acc -= L[i, h] * L[j, h]
            L[i, j] = acc / pivot
    X = B.copy()
    for c in range(p):
        for i in range(n):  # L Y = B
            acc = X[i, c]
            for h in range(i):
                acc -= L[i, h] * X[h, c]
            X[i, c] = acc / L[i, i]
        for i in range(n - 1, -1, -1):  # Lᵀ X = Y
            acc = X[i, c]
            for h in range(i + 1, n):
                acc -= L[h, i] * X[h, c]
            X[i, c] = acc / L[i, i]
    return X


@njit(cache=True)
def realized_rate(A, ddq, k, v, lower, upper, reach, real):
    """The rate ``v̇ = A q̈ + k`` (37) each row gets (r,), the guard's gate and the rows outside their bounds.

    The step guard's cheap gate: a row can use more than its share of the room
    within one step only if ``v + reach v̇`` leaves [lower, upper]
    (``reach`` = dt / step_fraction). Also counts the rows whose virtual joint
    is already outside [lower, upper] (Theorem 1 assumes none: the weights
    can stop such a row, not bring it back). Writes v̇ into ``real`` (r,); returns ``(gate, outside)``.
    """
    real[:] = A @ ddq + k
    gate = False
    outside = 0
    for i in range(real.shape[0]):
        x = v[i] + reach * real[i]
        if x < lower[i] or x > upper[i]:
            gate = True
        if v[i] < lower[i] or v[i] > upper[i]:
            outside += 1
    return gate, outside


@njit(cache=True)
def exact_inverse(A, rcond):
    """``(A⁺ (n, r), I − A⁺A (n, n), ok)`` of independent rows A (r, n) from the Gram matrix A Aᵀ.

    ``ok`` is False when λ_min(A Aᵀ) < rcond · λ_max(A Aᵀ): the rows may be
    dependent, and the caller decides with an SVD (this test only screens).
    """
    r, n = A.shape
    gram = A @ A.T
    lam = np.linalg.eigvalsh(gram)
    if not lam[0] >= rcond * lam[r - 1]:
        return np.zeros((n, r)), np.zeros((n, n)), False
    pinv = np.linalg.solve(gram, A).T
    proj = np.eye(n) - pinv @ A
    return pinv, proj, True


@njit(cache=True)
def exact_pinv(A, tol2, rcond, pinv):
    """``A⁺ = Aᵀ (A Aᵀ)⁻¹`` of the rows A (r, n) written into ``pinv`` (n, r); returns a status.

    0: done. 1: a row's squared norm is ≤ ``tol2`` (a vanishing gradient:
    the caller sets it aside), 2: λ_min(A Aᵀ) < rcond · λ_max(A Aᵀ) (the rows
    may be dependent: the caller decides with an SVD); ``pinv`` is then left
    as it was. The per-step form of :func:`exact_inverse`, without the projector.
    """
    r, n = A.shape
    gram = np.empty((r, r))  # A Aᵀ
    for i in range(r):
        for h in range(i + 1):
            acc = 0.0
            for j in range(n):
                acc += A[i, j] * A[h, j]
            gram[i, h] = gram[h, i] = acc
        if not gram[i, i] > tol2:
            return 1
    if r == 1:  # A⁺ = Aᵀ / ‖A‖²
        for j in range(n):
            pinv[j, 0] = A[0, j] / gram[0, 0]
        return 0
    lam = np.linalg.eigvalsh(gram)
    if not lam[0] >= rcond * lam[r - 1]:
        return 2
    pinv[:, :] = np.linalg.solve(gram, A).T
    return 0


@njit(cache=True)
def spans_joint_space(A, rcond):
    """Whether the rows A (r, n), r ≥ n, clearly span the joint space: λ_min(AᵀA) ≥ rcond · λ_max(AᵀA).

    Then the weighted path needs no completion of T_c (K_c is empty). False
    only screens: the caller decides with an SVD.
    """
    lam = np.linalg.eigvalsh(A.T @ A)
    return lam[0] >= rcond * lam[lam.shape[0] - 1]


@njit(cache=True)
def spanning_rows_into(A, tol2, rcond, T):
    """Copy the rows A (r, n), r ≥ n, into ``T`` (r, n) when they can be T_c as they are; returns a status.

    0: copied: every row's squared norm is above ``tol2`` and the rows clearly
    span the joint space (:func:`spans_joint_space`). 1: a row's gradient
    vanishes (the caller sets it aside), 2: the screen fails (the caller
    completes T_c from an SVD); ``T`` is then left as it was. The per-step
    form of the weighted path's set-up for rows that change every step.
    """
    r, n = A.shape
    for i in range(r):
        acc = 0.0
        for j in range(n):
            acc += A[i, j] * A[i, j]
        if not acc > tol2:
            return 1
    if not spans_joint_space(A, rcond):
        return 2
    T[:, :] = A
    return 0


@njit(cache=True)
def double_integrator_step(q, dq, u, dt, half_dt2, start, q_next, dq_next):
    """One step of the double integrator on a vector space into ``q_next``, ``dq_next``: ``(‖q̇⁺‖², ‖q⁺ − start‖²)``.

    ``q⁺ = q + dt q̇ + half_dt2 q̈`` and ``q̇⁺ = q̇ + dt q̈`` (q, q̇, u = q̈, start
    (n,); half_dt2 = ½ dt², or 0 for explicit Euler), each entry rounded as
    numpy rounds ``q + dt * dq + half_dt2 * u``, written into ``q_next``, ``dq_next`` (n,)
    (the caller's fresh arrays). The squared norms are for the loop's divergence
    checks (NaN when an entry is).
    """
    n = q.shape[0]
    vv = dd = 0.0
    for i in range(n):
        qi = q[i] + dt * dq[i] + half_dt2 * u[i]
        vi = dq[i] + dt * u[i]
        q_next[i], dq_next[i] = qi, vi
        vv += vi * vi
        dd += (qi - start[i]) * (qi - start[i])
    return vv, dd


@njit(cache=True)
def binding_and_residual(weights, threshold, J, ddq, reference, binding):
    """``vjwln-robust``'s diagnostics: ``binding`` (r,) 1.0 where ``weights`` < ``threshold`` else 0.0 (NaN: 0.0).

    Returns ‖J q̈ − reference‖ (J (m, n), q̈ (n,), reference (m,)), each row's
    residual summed as ``−reference_i + Σ_j J_ij q̈_j``.
    """
    for i in range(weights.shape[0]):
        binding[i] = 1.0 if weights[i] < threshold else 0.0
    total = 0.0
    m, n = J.shape
    for i in range(m):
        r = -reference[i]
        for j in range(n):
            r += J[i, j] * ddq[j]
        total += r * r
    return sqrt(total)
