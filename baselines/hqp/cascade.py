"""The lexicographic cascade of QPs behind ``hqp`` (Kanoun, Lamiraux, Wieber 2011).

The cascade (:func:`solve_hierarchy`)
-------------------------------------
A hierarchy is a list of levels k = 1..p (highest priority first); each level
holds equality rows ``A_k x = b_k`` and/or inequality rows
``l_k ≤ C_k x ≤ u_k`` (±inf for a missing side). Level k's *slack* is

    w_k(x) = [ A_k x − b_k ;  C_k x − Π_[l_k, u_k](C_k x) ],

the residual of its equalities and the amount by which each inequality row is
outside its interval (> 0 above u, < 0 below l, 0 inside). Level k solves

    min_{x, w}  ½‖A_k x − b_k‖² + ½‖w‖² + ½ρ²‖x‖²                       (QP_k)
    s.t.        l_k ≤ C_k x − w ≤ u_k                   (its own inequality rows)
                the levels j < k kept at their optimal slacks w_j*

(the equality slack is eliminated into the cost, an inequality row gets one
slack variable). **How ρ² enters:** the same Tikhonov term ½ρ²‖x‖² =
½ρ²‖q̈‖² is added to the cost of *every* level (Proietti Pagnotta et al. give
only the value, ρ² = 0.01; putting it at every level, rather than only at the
last, is our reading of Kanoun et al.'s regularized cascade); it makes each QP_k strictly convex in (x, w) — a unique
solution at every level — and, on the task level, it is the damping of a
damped least-squares inverse: alone, the task level gives
``q̈ = Jᵀ(JJᵀ + ρ² I)⁻¹ b``. The optimal slacks w_k* are those of the
regularized problems; the lower levels then search among all x (not only the
regularized x_k) that reproduce w_k* (below). Consequence: even a
satisfiable inequality level ends with a small nonzero slack when keeping it
would cost ‖q̈‖ (for the paper's ρ² = 0.01: about 1e-2 rad/s² on the virtual
rates in Case I), and the task level is tracked with a damped residual.

"Kept at their optimal slacks" follows Kanoun et al.'s lexicographic
constraints, written row by row with x_k the solution of QP_k and
w_k* = w_k(x_k):

- an equality row of a higher level becomes the hard equality
  ``A_k x = A_k x_k`` (= b_k + w_k*: fixed at its optimal residual);
- an inequality row that had to be violated, |w_k,i*| > 1e-7·(1 + |bound|),
  becomes the hard equality ``C_k,i x = C_k,i x_k``: it stays at its optimal
  violated value u_i + w_i* (or l_i + w_i*);
- a satisfied row (w_k,i* = 0 up to round-off, active or not) stays an
  inequality with its own bounds, ``min(l_i, r_i) ≤ C_k,i x ≤ max(u_i, r_i)``
  (r = C_k x_k; this only absorbs the back-end's round-off).

This is Kanoun et al.'s ``A_j x ≤ b_j + w_j*`` made explicit row by row. With
ρ² = 0 the two readings coincide (a violated row of the optimal set is
necessarily at its violated value). With ρ² > 0, w_i* is a trade-off with
½ρ²‖x‖², and the inequality reading would let a lower level *reduce* an
accepted violation; we fix it instead, which also keeps the cascaded QPs
non-degenerate: in Kanoun's inequality form every violated row is tight at
x_k, and on random hierarchies the back-ends (ProxQP, quadprog, OSQP) then
regularly report feasible QPs as infeasible (seen while writing the tests).

So a lower level can never degrade a higher one (lexicographic order). The
accumulated hard equalities are kept as an orthonormal basis N of their row
space (SVD, rank-revealing) with right-hand side N x_k: dependent or
duplicated rows (two levels constraining the same direction, a singular task
Jacobian) never reach a back-end as an inconsistent or rank-deficient
equality system. Inherited inequality rows that vanish (the sphere's gradient
at its centre) constrain nothing and are not passed on. A row with one
infinite bound is one-sided (one G row); a row with two infinite bounds has a
free slack (0 at the optimum).

Closed forms. Most control steps leave every constraint row inside its
interval: the level's optimum without inequality rows (a least squares with
the inherited equalities, solved exactly) then keeps every row, and it is the
optimum of the level's QP (the same problem, all inequality duals 0); the
back-end is called only for a level where some row would be active or
violated. The orthonormal basis N is computed only when a level needs it (a
closed form with equalities, or a QP): a level without equality rows below a
closed form starts from that point, which already lies in the row space of the
kept equalities. The element-wise steps (bounds checks, the rows passed on,
slacks, the activity from the duals) are compiled
(:mod:`redres_baselines.hqp.kernels`); the products stay with BLAS.

Active rows. :func:`solve_hierarchy_detailed` also says which inequality
rows are active at the returned x, from the duals the back-end returns
(:class:`redres.qp.QPSolution`), not from distances to the bounds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from redres.errors import InputError
from redres.numerics import lapack
from redres.qp import DEFAULT_SOLVER, check_solver, solve_qp
from redres.validation import positive_number

from . import kernels
from . import warm as warm_start
from .buffers import CascadeBuffers
from .levels import Level, check_finite_levels, level_slack

__all__ = ["Level", "level_slack", "HierarchySolution", "solve_hierarchy", "solve_hierarchy_detailed"]

#: Relative singular-value threshold of the accumulated hard equalities.
_RANK_TOL = 1e-9
#: Squared norm under which an inherited inequality row counts as zero (dropped).
_ZERO_ROW = 1e-24
#: Relative slack above which an inequality row counts as violated (kept as an equality).
_VIOLATED = 1e-7
#: No rows (an empty index array for the kernels).
_NO_ROWS = np.zeros(0, dtype=np.intp)


@dataclass
class HierarchySolution:
    """What :func:`solve_hierarchy_detailed` returns.

    ``x`` (n,); ``slacks``: per level, w_k(x) (:func:`level_slack`); ``active``:
    per level, a bool mask (m_in,) of its inequality rows that are active at
    x — read from the duals of the latest QP sent to a back-end (a dual above
    ``active_tol`` relative to the largest one; every row still constraining x
    takes part in it), and True for a row kept at its violated value (beyond
    its bound).
    """

    x: np.ndarray
    slacks: list[np.ndarray]
    active: list[np.ndarray]


def solve_hierarchy(levels: Sequence[Level], n: int, **options) -> tuple[np.ndarray, list[np.ndarray]]:
    """``(x, slacks)`` of :func:`solve_hierarchy_detailed` (same parameters)."""
    sol = solve_hierarchy_detailed(levels, n, **options)
    return sol.x, sol.slacks


def solve_hierarchy_detailed(
    levels: Sequence[Level],
    n: int,
    *,
    rho2: float = 0.01,
    solver: str = DEFAULT_SOLVER,
    settings: dict | None = None,
    validate: bool = True,
    check_finite: bool = True,
    closed_form: bool = True,
    margin: float = 1e-9,
    active_tol: float = 1e-6,
    workspace: CascadeBuffers | None = None,
) -> HierarchySolution:
    """Solve the lexicographic cascade of QPs (module docstring) over x ∈ Rⁿ.

    ``levels``: highest priority first. ``rho2``: the regularization ρ² ≥ 0
    added as ½ρ²‖x‖² to every level (ρ² = 0 leaves x non-unique wherever the
    levels do not fix it; ``quadprog`` then refuses the QP, P must be ≻ 0).
    ``solver``: a back-end from :func:`redres.qp.available_solvers`;
    ``settings`` override its defaults. ``validate=False`` skips the shape/threshold checks (for callers that
    build consistent levels every step); ``check_finite=False`` skips the NaN
    check of the levels' data (for callers that check the data they fill the
    levels from). ``closed_form``: each QP_k is first
    solved without its inequality rows (own and inherited), an
    equality-constrained least squares solved exactly from its KKT system
    (:func:`_kkt`); when that x₀ keeps every inequality row
    (``G x₀ ≤ h`` with w = 0) it is QP_k's optimum — the KKT conditions of
    QP_k hold with every inequality dual 0, and QP_k is strictly convex —
    and no back-end is called (every row of that QP then counts as inactive);
    otherwise the back-end solves QP_k. ``False`` sends every level to the
    back-end. ``margin``: every inherited inequality bound is widened
    by ``margin·(1 + |bound|)`` — the back-ends' own accuracy — so that the
    accumulated round-off of the levels above cannot make a QP infeasible.

    Each QP_k has the variables z = (x, w_k), w_k one slack per inequality row
    of level k (a row with two infinite bounds keeps a free slack, 0 at the
    optimum), and is handed to :func:`redres.qp.solve_qp` as

        P = [[AᵀA + ρ²I, 0], [0, I]],  q = [−Aᵀb, 0],
        G = [[C_u, −I_u], [−C_l, I_l], [G_fix, 0]],  h = [u, −l, h_fix],
        [N, 0] z = N x_{k−1}

    (C_u / C_l: the rows with a finite upper / lower bound; G_fix, h_fix and
    N: the constraints inherited from the levels above). N is computed when a
    level needs it: a level without equality rows whose closed form is the
    point x_{k−1} of the level above (x_{k−1} from a closed form lies in the
    row space of the kept equalities, so its projection Nᵀ N x_{k−1} is
    x_{k−1}) and that keeps its rows needs no N.

    ``workspace``: a :class:`~redres_baselines.hqp.buffers.CascadeBuffers`
    kept by a caller that solves the same cascade every step (the QPs' arrays
    are then reused; same numbers). With ``closed_form`` it also keeps each
    level's active rows from its last back-end QP: a QP whose previous active
    set is still optimal (its KKT conditions checked) is solved from it
    exactly without the back-end (:mod:`redres_baselines.hqp.warm`).

    Returns a :class:`HierarchySolution`: x (n,), per level w_k(x) at the
    returned x (:func:`level_slack`, which equals each level's optimal slack
    w_k*) and the active inequality rows (from the duals, ``active_tol``).
    Raises :class:`~redres.errors.SolverError` if a back-end fails and
    :class:`~redres.errors.NonFiniteError` if NaN reaches the QP data.
    """
    if validate:
        positive_number(rho2, "rho2", allow_zero=True)
        if not levels:
            raise InputError("solve_hierarchy needs at least one level")
        check_solver(solver)
        for level in levels:
            level.check(n)
    if check_finite:
        check_finite_levels(levels)  # the data change every step: NaN must not reach a back-end
    settings = settings or {}
    warm = closed_form and workspace is not None  # a guess needs a previous call's workspace
    ws = CascadeBuffers() if workspace is None else workspace
    closed = closed_form and rho2 > 0
    N: np.ndarray | None = None  # orthonormal rows spanning the kept equalities folded so far
    groups: list[list[np.ndarray]] = []  # equality rows kept since, one group per level (folded in order)
    n_rows = 0  # rows of N and of the groups: an upper bound of their rank
    in_span = False  # x lies in the row space of the kept equalities (x from a closed form)
    G_fix: np.ndarray | None = None  # inherited inequalities G_fix x ≤ h_fix (set together)
    h_fix: np.ndarray | None = None
    x: Any = None  # (n,) once the first level is solved
    last = len(levels) - 1
    # activity of every inequality row of every level, flat; offsets[k] = first row of level k
    offsets = [0]
    for level in levels:
        offsets.append(offsets[-1] + level.m_in)
    active_flat = np.zeros(offsets[-1], dtype=bool)
    marked = False  # some row of active_flat set (a violated row)
    fix_owner: np.ndarray | None = None  # flat index (into active_flat) of each inherited inequality row
    last_duals: tuple[np.ndarray | None, int, Level | None, np.ndarray | None] | None = None
    kept_inside = -1  # the level whose own rows were checked inside their bounds at the returned x
    for k, level in enumerate(levels):
        if n_rows >= n:  # the kept equalities may fix x: fold them to know
            N, groups = _fold(N, groups), []
            n_rows = 0 if N is None else N.shape[0]
            if n_rows == n:
                break  # the levels above fix x completely: nothing is left to choose
        A, b, C, lo, up, iu, il = _arrays(level)
        nw, has_eq = level.m_in, level.m_eq > 0
        nz = n + nw
        nf = 0 if G_fix is None else G_fix.shape[0]
        nb = 0 if not nw else iu.size + il.size  # this level's G rows
        Px = rhs = beq = None
        z = None
        inside = False  # every inequality row of QP_k holds at the closed-form x (w = 0)
        if closed:  # the optimum without inequality rows (w = 0); exact for QP_k when it keeps every row
            if has_eq:
                Px, rhs = _gram(A, b, ws, k, n, rho2)
                if groups:
                    N, groups = _fold(N, groups), []
                if N is None:
                    z = lapack.solve(Px, rhs)
                else:
                    beq = N.dot(x)
                    z = _kkt(Px, rhs, N, beq, ws, k)
            elif in_span:  # x lies in the row space of the kept equalities: Nᵀ N x = x
                z = x
            else:
                if groups:
                    N, groups = _fold(N, groups), []
                if N is None:  # no equality kept: the least norm, 0
                    z = np.zeros(n)
                else:
                    beq = N.dot(x)
                    z = N.T.dot(beq)
            if nw or G_fix is not None:
                # l ≤ C z ≤ u (the rows G = [C_u; −C_l] of QP_k; ±inf sides hold), then G_fix z ≤ h_fix
                inside = not nw or kernels.within(C.dot(z), lo, up)
                if inside and G_fix is not None:
                    inside = kernels.below(G_fix.dot(z), h_fix)
                if not inside:
                    z = None  # some row would be violated or active: the back-end decides
                elif nb or nf:  # KKT of QP_k with every inequality dual 0 (none of these rows active)
                    last_duals = (None, offsets[k], level if nw else None, fix_owner)
        if z is None:
            if groups:
                N, groups = _fold(N, groups), []
            p = 0 if N is None else N.shape[0]
            P, qv, G_own, h_own, Aeq_own = ws.qp(k, n, nz, nf, p, rho2, has_eq, iu if nw else None,
                                                 il if nw else None)
            if has_eq:
                if Px is None or rhs is None:
                    Px, rhs = _gram(A, b, ws, k, n, rho2)
                P[:n, :n] = Px
                np.negative(rhs, out=qv[:n])
            G: np.ndarray | None = G_own
            h: np.ndarray | None = h_own
            if nw:
                kernels.own_rows(C, lo, up, iu, il, G_own[:nb, :n], h_own)
                if G_fix is not None:  # nf > 0
                    G_own[nb:, :n] = G_fix
                    h_own[nb:] = h_fix
            else:
                G, h = G_fix, h_fix
            Aeq: np.ndarray | None = None
            if N is not None:
                if beq is None:
                    beq = N.dot(x)
                if nw:
                    Aeq = Aeq_own
                    Aeq[:, :n] = N
                else:
                    Aeq = N
            sol = None
            if warm:  # the previous step's active rows, when they are still optimal (redres_baselines.hqp.warm)
                shape = (nz, 0 if G is None else G.shape[0], 0 if Aeq is None else Aeq.shape[0])
                guess = ws.guess(k, shape)
                if guess is not None:
                    sol = warm_start.solve_from_guess(P, qv, G, h, Aeq, beq, guess)
            if sol is None:
                sol = solve_qp(P, qv, G, h, Aeq, beq, solver=solver, check_finite=False, **settings)
                if warm:
                    ws.remember(k, shape, warm_start.active_rows(sol, G, h, active_tol))
            if sol.z is not None:  # the duals of the latest back-end QP (read once, below)
                last_duals = (sol.z, offsets[k], level if nw else None, fix_owner)
            x = sol.x[:n]
            in_span = False
            kept_inside = -1
        else:
            x = z
            in_span = True  # a closed form lies in the row space of the equalities kept after this level
            kept_inside = k if nw else -1
        if k == last:
            break
        # ---- keep this level at its optimal slack in the levels below: violated rows (none when inside) at
        # their optimal value C x = r, as equalities; satisfied rows within their bounds, min(l, r) ≤ C x ≤
        # max(u, r) (= l, u up to round-off); the equalities at their optimal residual A x = A x_k
        group = [A] if has_eq else []
        n_violated = 0
        if nw:
            violated, Gk, hk, owners, E = ws.passed_on(k, nw, nb, n)
            n_violated, n_live = kernels.keep_rows(C, lo if inside else C.dot(x), lo, up, iu, il, inside, _VIOLATED,
                                                   _ZERO_ROW, margin, offsets[k], violated, active_flat, Gk, hk,
                                                   owners, E)
            if n_violated:
                group.append(E[:n_violated].copy())
                marked = True
            if n_live:
                Gk, hk, owners = Gk[:n_live], hk[:n_live], owners[:n_live]
                G_fix = Gk if G_fix is None else np.concatenate((G_fix, Gk), axis=0)
                h_fix = hk if h_fix is None else np.concatenate((h_fix, hk))
                fix_owner = owners if fix_owner is None else np.concatenate((fix_owner, owners))
        if group:
            groups.append(group)
            n_rows += level.m_eq + n_violated  # (n_violated = 0 without inequality rows)
    if x is None:  # only with validate=False: the check above refuses an empty list
        raise InputError("solve_hierarchy needs at least one level")
    if last_duals is not None and (marked or last_duals[0] is not None):  # (else every row stays inactive)
        _read_active(active_flat, *last_duals, active_tol)
    active = [active_flat[offsets[k]:offsets[k + 1]] for k in range(len(levels))]
    return HierarchySolution(x, [_slack(level, x, k == kept_inside) for k, level in enumerate(levels)], active)


def _arrays(level: Level) -> tuple[Any, Any, Any, Any, Any, Any, Any]:
    """``(A, b, C, lower, upper, iu, il)`` of a level (set by :meth:`Level.check` where the level has that part)."""
    return level.A, level.b, level.C, level.lower, level.upper, level.iu, level.il


def _gram(A: np.ndarray, b: np.ndarray, ws: CascadeBuffers, k: int, n: int,
          rho2: float) -> tuple[np.ndarray, np.ndarray]:
    """``(AᵀA + ρ²I (n, n), Aᵀb (n,))`` of equality rows A x = b (P_x and −q_x of their level's QP)."""
    Px, diagonal = ws.gram(k, n)
    np.dot(A.T, A, out=Px)
    diagonal += rho2
    return Px, b.dot(A)


def _kkt(Px, rhs, N, d, ws: CascadeBuffers, k: int) -> np.ndarray:
    """argmin_x ½xᵀP_x x − rhsᵀx s.t. N x = d (x (n,)), P_x ≻ 0 (n, n), N (p, n) orthonormal rows.

    From the KKT system [[P_x, Nᵀ], [N, 0]] [x; λ] = [rhs; d].
    """
    K, B = ws.kkt(k, Px.shape[0], N.shape[0])
    return kernels.kkt_solve(Px, rhs, N, d, K, B)


def _fold(N: np.ndarray | None, groups: list[list[np.ndarray]]) -> np.ndarray | None:
    """The orthonormal rows spanning N's rows and the groups', one SVD per group (rank-revealing)."""
    for group in groups:
        parts = group if N is None else [N, *group]
        E = np.concatenate(parts, axis=0) if len(parts) > 1 else parts[0]
        S, Vt = lapack.svd_rows(E)
        rank = int(np.count_nonzero(S > _RANK_TOL * max(1.0, S[0])))
        N = Vt[:rank] if rank else None
    return N


def _slack(level: Level, x: np.ndarray, inside: bool) -> np.ndarray:
    """:func:`level_slack` of a checked level at x; its inequality part is 0 when found ``inside`` its bounds at x."""
    A, b, C, lo, up, _, _ = _arrays(level)
    m_eq, m_in = level.m_eq, level.m_in
    if not m_in:
        return A.dot(x) - b
    w = np.zeros(m_eq + m_in)
    if m_eq:
        np.subtract(A.dot(x), b, out=w[:m_eq])
    if not inside:
        kernels.slack_into(C.dot(x), lo, up, w[m_eq:])
    return w


def _read_active(active, z, offset, level, fix_owner, tol) -> None:
    """Update the flat activity mask from the duals z of one QP's rows [own upper; own lower; inherited].

    A row is active when its dual exceeds ``tol·(1 + max z)``: exact for the
    active-set back-ends (inactive duals are 0), and above the round-off of
    the interior-point ones (inactive duals ~1e-12). ``level`` is None when
    the QP has no inequality rows of its own.
    """
    if z is None:  # a level solved in closed form: no row of its QP is active
        if level is not None:
            active[offset:offset + level.m_in] = False
        if fix_owner is not None:
            active[fix_owner] = False
        return
    own = level is not None
    kernels.mark_active(active, z, offset, own, level.iu if own else _NO_ROWS, level.il if own else _NO_ROWS,
                        _NO_ROWS if fix_owner is None else fix_owner, tol)
