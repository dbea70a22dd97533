"""The one front door to quadratic-programming back-ends (through qpsolvers).

Every QP redres solves goes through :func:`solve_qp` (built on qpsolvers'
public ``Problem`` / ``solve_problem``):

    minimize    ½ xᵀ P x + qᵀ x
    subject to  G x ≤ h,   A x = b,   lb ≤ x ≤ ub

with dense NumPy arrays (P (n, n) symmetric positive semidefinite — definite
for ``quadprog`` —, q (n,), G (p, n), h (p,), A (m, n), b (m,), lb/ub (n,)).
The back-end is chosen by name among :data:`SOLVERS` that are installed
(:func:`available_solvers`); ``proxqp`` is the default.

Tolerances. Each back-end gets default settings (:data:`DEFAULT_SETTINGS`)
chosen so that the back-ends agree on the same problem: interior-point and
augmented-Lagrangian solvers are asked for ~1e-9 absolute accuracy, OSQP (first
order, ADMM) for what it reaches reliably with polishing; the active-set
solvers (``daqp``, ``quadprog``) are exact up to round-off. Keyword settings
given to :func:`solve_qp` override the defaults. :data:`CROSS_CHECK_TOLERANCE`
is the single place that says how close two back-ends' solutions ``x`` must be
(max-abs difference, on well-conditioned problems with O(1) data); the tests
read it from here.

Answer. :func:`solve_qp` returns a :class:`QPSolution`: the primal ``x``,
the duals of the inequality rows ``z`` (p,) (≥ 0, > 0 on an active row), of
the equalities ``y`` and of the box ``z_box``, the status, the back-end's name
and its iteration count when it reports one.

Limits. No call can hang: every back-end runs under an iteration limit
(:data:`DEFAULT_SETTINGS`: ProxQP ``max_iter``, OSQP ``max_iter`` and
``time_limit``, DAQP ``iter_limit``, Clarabel ``max_iter`` and ``time_limit``,
PIQP ``max_iter``; quadprog's Goldfarb–Idnani method is finite by
construction), and non-finite data never reach a back-end: NaN anywhere in
P, q, G, h, A, b (or in lb/ub) raises :class:`~redres.errors.NonFiniteError`
naming the array and the entry, before the call.

Unconstrained QPs (no G, A, lb, ub) with P ≻ 0 are solved exactly by a
Cholesky factorization for every back-end name: qpsolvers sends some
back-ends' unconstrained problems to SciPy's LSQR with a cost check that can
reject well-posed problems, and the answer is the same linear solve.

Failures. An unknown or not-installed name raises
:class:`~redres.errors.UnknownSolverError` listing the installed back-ends
(:func:`check_solver`, the one solver-name check of redres: ``hqp`` and
``pink`` use it too). A
back-end that raises, reports no solution, or returns a non-finite ``x`` raises
:class:`~redres.errors.SolverError` whose ``problem`` is the
:class:`qpsolvers.Problem` handed to it and whose ``detail`` is the
:class:`qpsolvers.Solution` (or the exception, also chained with ``from``).
ProxQP's infeasibility certificates are held to its default 1e-4, loose
beside the 1e-9 asked of its answers: a problem it calls infeasible is
solved once more with both certificate tolerances at 1e-9
(:func:`_proxqp_confirm`) before it is reported, which turns its false
alarms on feasible, badly scaled problems into solutions (tested on one).

Cost. This sits inside 1 kHz control loops: matrices stay dense (only
``osqp`` and ``clarabel``, whose interfaces need CSC, get converted here),
the :class:`qpsolvers.Problem` is built directly from the caller's arrays
(no copies), and the finiteness check is one reduction per array (callers
that check their own data once per step, like the ``hqp`` cascade, pass
``check_finite=False``). The default back-end with its default settings
(dense data, no ``lb``/``ub``) is called directly, ``proxsuite.proxqp.dense.solve``
with the arguments qpsolvers would pass it (the same answer, tested; ProxQP's
own round-off varies between identical calls), skipping the front door's
``Problem``/``Solution`` objects; so is ``daqp`` (``daqp.solve``, the same
answer as through qpsolvers, tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers

from .errors import NonFiniteError, SolverError, UnknownSolverError

__all__ = [
    "SOLVERS",
    "DEFAULT_SOLVER",
    "DEFAULT_SETTINGS",
    "CROSS_CHECK_TOLERANCE",
    "available_solvers",
    "check_solver",
    "QPSolution",
    "solve_qp",
]

#: Back-ends redres supports, in order of preference (the first is the default).
SOLVERS: tuple[str, ...] = ("proxqp", "osqp", "daqp", "quadprog", "clarabel", "piqp")

DEFAULT_SOLVER = "proxqp"

#: Per-back-end settings passed unless overridden (names are the back-ends' own).
DEFAULT_SETTINGS: dict[str, dict[str, Any]] = {
    # ProxQP: augmented Lagrangian; dense back-end (problems here are tiny).
    "proxqp": {"backend": "dense", "eps_abs": 1e-9, "eps_rel": 0.0, "compute_preconditioner": False,
               "max_iter": 10000},
    # OSQP: ADMM; tight tolerance plus solution polishing (an active-set
    # refinement that usually recovers ~1e-9 when it succeeds).
    "osqp": {"eps_abs": 1e-8, "eps_rel": 0.0, "polishing": True, "max_iter": 20000, "time_limit": 1.0,
             "raise_error": False},
    # DAQP: dual active set, exact up to round-off.
    "daqp": {"iter_limit": 10000},
    # quadprog: Goldfarb–Idnani dual active set, exact; needs P ≻ 0.
    "quadprog": {},
    # Clarabel: interior point.
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "max_iter": 200,
                 "time_limit": 1.0},
    # PIQP: proximal interior point.
    "piqp": {"eps_abs": 1e-10, "eps_rel": 0.0, "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0,
             "max_iter": 250},
}

#: Max-abs difference allowed between a back-end's x and an independent
#: reference (the cross-check tests, cascades of up to a few levels with O(1)
#: data). ``cvxpy`` is the independent formulation used as reference there.
CROSS_CHECK_TOLERANCE: dict[str, float] = {
    "proxqp": 1e-5,
    "osqp": 1e-3,
    "daqp": 1e-5,
    "quadprog": 1e-5,
    "clarabel": 1e-5,
    "piqp": 1e-5,
    "cvxpy": 1e-5,
}

#: Back-ends whose qpsolvers interface works on scipy.sparse CSC matrices.
_SPARSE_ONLY = frozenset({"osqp", "clarabel"})

_available: list[str] | None = None


def _dense(P, G, A) -> bool:
    return isinstance(P, np.ndarray) and (G is None or isinstance(G, np.ndarray)) and (
        A is None or isinstance(A, np.ndarray))


def _csc(M):
    import scipy.sparse as spa

    return M if spa.issparse(M) else spa.csc_matrix(M)


def available_solvers() -> list[str]:
    """The installed back-ends among :data:`SOLVERS`, in that order."""
    global _available
    if _available is None:
        installed = set(qpsolvers.available_solvers)
        _available = [s for s in SOLVERS if s in installed]
    return list(_available)


def check_solver(solver: Any) -> str:
    """``solver`` if it names an installed back-end among :data:`SOLVERS`.

    Parameters
    ----------
    solver : the back-end name.

    Raises
    ------
    UnknownSolverError
        Listing the installed back-ends.
    """
    installed = _available if _available is not None else available_solvers()  # (no copy once known)
    if not isinstance(solver, str) or solver not in installed:
        raise UnknownSolverError(solver, available_solvers())
    return solver


@dataclass
class QPSolution:
    """What :func:`solve_qp` returns.

    - ``x`` (n,): the primal solution;
    - ``z`` (p,) or None: duals of ``G x ≤ h`` (≥ 0; > 0 only on active rows);
    - ``y`` (m,) or None: duals of ``A x = b``;
    - ``z_box`` (n,) or None: duals of ``lb ≤ x ≤ ub`` (< 0 on lb, > 0 on ub);
    - ``status``: "solved", or "closed-form" for the exact unconstrained solve;
    - ``solver``: the back-end's name; ``iterations``: its count, None if unknown.
    """

    x: np.ndarray
    z: np.ndarray | None
    y: np.ndarray | None
    z_box: np.ndarray | None
    status: str
    solver: str
    iterations: int | None = None


def _check_data(arrays: tuple) -> None:
    """Refuse NaN (and inf outside the bounds) before it reaches a back-end (one sum per array)."""
    for name, M, inf_ok in arrays:
        if M is None:
            continue
        total = np.add.reduce(M, None) if isinstance(M, np.ndarray) else M.sum()
        if np.isfinite(total) or (inf_ok and not np.isnan(total)):
            continue
        dense = M.toarray() if hasattr(M, "toarray") else np.asarray(M)
        bad = np.isnan(dense) if inf_ok else ~np.isfinite(dense)
        if not bad.any():  # ±inf in a bound vector summing to NaN: only the mix is harmless
            continue
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise NonFiniteError(
            f"QP data {name} must be {'free of NaN' if inf_ok else 'finite'}, got {dense[where]} at index "
            f"{where[0] if len(where) == 1 else where}; a NaN in a task or constraint term reached the QP"
        )


def solve_qp(
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray | None = None,
    h: np.ndarray | None = None,
    A: np.ndarray | None = None,
    b: np.ndarray | None = None,
    lb: np.ndarray | None = None,
    ub: np.ndarray | None = None,
    *,
    solver: str = DEFAULT_SOLVER,
    check_finite: bool = True,
    **settings: Any,
) -> QPSolution:
    """Solve ``min ½xᵀPx + qᵀx  s.t.  Gx ≤ h, Ax = b, lb ≤ x ≤ ub``.

    Parameters
    ----------
    P (n, n), q (n,), G (p, n), h (p,), A (m, n), b (m,), lb (n,), ub (n,) :
        the problem; empty constraint blocks may be ``None`` (or arrays with
        zero rows, which are dropped). ``h``, ``lb``, ``ub`` may hold ±inf.
    solver : a name from :func:`available_solvers`.
    check_finite : refuse NaN in the data (default). ``False`` only for a
        caller that has checked the data it builds the problem from (the
        ``hqp`` cascade checks its levels once per step).
    settings : override :data:`DEFAULT_SETTINGS` for that back-end.

    Returns
    -------
    QPSolution
        x, the duals, the status, the back-end's name and iteration count.

    Raises
    ------
    UnknownSolverError
        For a name that is not installed.
    NonFiniteError
        For NaN in the data (nothing is sent to the back-end).
    SolverError
        With the problem data and the back-end's answer, when the back-end fails.
    """
    check_solver(solver)
    if G is not None and G.shape[0] == 0:
        G = h = None
    if A is not None and A.shape[0] == 0:
        A = b = None
    if check_finite:
        _check_data((("P", P, False), ("q", q, False), ("G", G, False), ("h", h, True), ("A", A, False),
                     ("b", b, False), ("lb", lb, True), ("ub", ub, True)))
    if G is None and A is None and lb is None and ub is None:
        x = _unconstrained(P, q)
        if x is not None:
            return QPSolution(x, None, None, None, "closed-form", solver, None)
    if lb is None and ub is None and not settings and _dense(P, G, A):
        if solver == "proxqp":
            return _proxqp_dense(P, q, G, h, A, b)
        if solver == "daqp":
            return _daqp_dense(P, q, G, h, A, b)
    if solver in _SPARSE_ONLY:  # they need CSC matrices: convert here, not with a warning
        P = _csc(P)
        G = None if G is None else _csc(G)
        A = None if A is None else _csc(A)
    problem = qpsolvers.Problem(P, q, G, h, A, b, lb, ub)
    kwargs = DEFAULT_SETTINGS[solver]
    if settings:
        kwargs = {**kwargs, **settings}
    try:
        solution = qpsolvers.solve_problem(problem, solver, initvals=None, verbose=False, **kwargs)
    except Exception as exc:
        raise SolverError(
            f"QP back-end {solver!r} raised {type(exc).__name__}: {exc}",
            problem=problem,
            detail=exc,
        ) from exc
    x = solution.x
    if not solution.found or x is None:
        raise SolverError(
            f"QP back-end {solver!r} found no solution ({_status(solution)}; "
            f"{q.shape[0]} variables, {0 if G is None else G.shape[0]} inequalities, "
            f"{0 if A is None else A.shape[0]} equalities)",
            problem=problem,
            detail=solution,
        )
    if not np.all(np.isfinite(x)):
        raise SolverError(
            f"QP back-end {solver!r} returned a non-finite solution {x}",
            problem=problem,
            detail=solution,
        )
    return QPSolution(x, _dual(solution.z), _dual(solution.y), _dual(solution.z_box), "solved", solver,
                      _iterations(solution))


def _proxqp_dense(P, q, G, h, A, b) -> QPSolution:
    """ProxQP's dense solver called directly, as qpsolvers calls it with the default settings.

    The same call (``proxsuite.proxqp.dense.solve`` with ``G x ≤ h`` as
    ``−inf ≤ G x ≤ h``, no warm start, :data:`DEFAULT_SETTINGS`), hence the same
    answer, without building the :class:`qpsolvers.Problem` and
    :class:`qpsolvers.Solution` around it (tens of µs per call at these sizes).
    Failures are reported like :func:`solve_qp`'s, with a :class:`qpsolvers.Problem`.
    """
    proxqp = _proxqp()
    lower = None if h is None else _minus_inf(h.shape[0])
    try:
        result = proxqp.dense.solve(P, q, A, b, G, lower, h, verbose=False, **_PROXQP_DENSE)
    except Exception as exc:
        raise SolverError(f"QP back-end 'proxqp' raised {type(exc).__name__}: {exc}",
                          problem=qpsolvers.Problem(P, q, G, h, A, b), detail=exc) from exc
    solved = proxqp.QPSolverOutput.PROXQP_SOLVED
    if result.info.status != solved and result.info.status in _proxqp_infeasible(proxqp):  # (not per solve)
        result = _proxqp_confirm(proxqp, P, q, A, b, G, lower, h)
    x, info = result.x, result.info
    if info.status != solved:
        solution = qpsolvers.Solution(qpsolvers.Problem(P, q, G, h, A, b))
        solution.extras = {"info": result.info}
        raise SolverError(
            f"QP back-end 'proxqp' found no solution ({_status(solution)}; {q.shape[0]} variables, "
            f"{0 if G is None else G.shape[0]} inequalities, {0 if A is None else A.shape[0]} equalities)",
            problem=solution.problem, detail=solution,
        )
    if not math.isfinite(x.dot(x)) and not np.all(np.isfinite(x)):  # (the dot may overflow)
        solution = qpsolvers.Solution(qpsolvers.Problem(P, q, G, h, A, b))
        solution.extras = {"info": result.info}
        raise SolverError(f"QP back-end 'proxqp' returned a non-finite solution {x}",
                          problem=solution.problem, detail=solution)
    return QPSolution(x, _dual(result.z), _dual(result.y), None, "solved", "proxqp", int(info.iter))


def _daqp_dense(P, q, G, h, A, b) -> QPSolution:
    """DAQP called directly, as qpsolvers calls it with the default settings.

    The same call (``daqp.solve`` on the rows [G; A] with upper bounds [h; b],
    lower bounds −1e30 and the equality rows flagged by sense 5, no start
    point, :data:`DEFAULT_SETTINGS`), hence the same answer, without the
    :class:`qpsolvers.Problem` / :class:`qpsolvers.Solution` around it. The
    multipliers of the rows are ``z`` (inequalities, ≥ 0) and ``y``
    (equalities). Failures are reported like :func:`solve_qp`'s.
    """
    import daqp

    mi = 0 if G is None else G.shape[0]
    me = 0 if A is None else A.shape[0]
    if mi and me:
        rows, upper = np.concatenate((G, A)), np.concatenate((h, b))
    else:
        rows, upper = (G, h) if mi else (A, b)
    sense = np.zeros(mi + me, dtype=np.intc)
    sense[mi:] = 5  # equality rows
    try:
        x, _, exitflag, info = daqp.solve(P, q, rows, upper, np.full(mi + me, -1e30), sense, primal_start=None,
                                          **DEFAULT_SETTINGS["daqp"])
    except Exception as exc:
        raise SolverError(f"QP back-end 'daqp' raised {type(exc).__name__}: {exc}",
                          problem=qpsolvers.Problem(P, q, G, h, A, b), detail=exc) from exc
    if exitflag <= 0 or not np.all(np.isfinite(x)):
        solution = qpsolvers.Solution(qpsolvers.Problem(P, q, G, h, A, b))
        solution.extras = {"exitflag": exitflag, **info}
        what = f"found no solution (exit flag {exitflag}; " if exitflag <= 0 else "returned a non-finite solution ("
        raise SolverError(f"QP back-end 'daqp' {what}{q.shape[0]} variables, {mi} inequalities, {me} equalities)",
                          problem=solution.problem, detail=solution)
    lam = info["lam"]
    return QPSolution(x, _dual(lam[:mi]), _dual(lam[mi:]), None, "solved", "daqp", int(info["iterations"]))


#: :data:`DEFAULT_SETTINGS` of ProxQP as keyword arguments of ``proxqp.dense.solve`` (the back-end is the call).
_PROXQP_DENSE = {k: v for k, v in DEFAULT_SETTINGS["proxqp"].items() if k != "backend"}


#: ProxQP's tolerance on an infeasibility certificate when :func:`_proxqp_confirm` re-solves.
PROXQP_INFEASIBILITY_TOL = 1e-9


def _proxqp_infeasible(proxqp) -> tuple:
    out = proxqp.QPSolverOutput
    return out.PROXQP_PRIMAL_INFEASIBLE, out.PROXQP_DUAL_INFEASIBLE


def _proxqp_confirm(proxqp, P, q, A, b, G, lower, h):
    """ProxQP again, on a problem it called infeasible, with certificates held to 1e-9 (its default: 1e-4).

    ``proxqp.dense.solve`` (and qpsolvers through it) cannot set the
    certificate tolerances, and ProxQP's default ``eps_primal_inf = 1e-4`` is
    loose beside ``eps_abs = 1e-9`` on rows scaled by 1/dt (entries up to
    ~1e4): on such a feasible problem (the hqp cascade at step 4272 of the
    bench's cons-56 scenario, strictly feasible by 2e-4, solved by every other
    back-end) it stopped after 6 iterations with a primal "certificate". The
    same solve through ProxQP's ``QP`` object, which takes every setting,
    with both certificate tolerances at :data:`PROXQP_INFEASIBILITY_TOL`,
    decides; a truly infeasible problem is reported infeasible again. Only
    this failure path pays for it: every problem ProxQP solves at once keeps
    its answer.
    """
    n_eq, n_in = (0 if A is None else A.shape[0]), (0 if G is None else G.shape[0])
    qp = proxqp.dense.QP(q.shape[0], n_eq, n_in)
    settings = qp.settings
    for key, value in _PROXQP_DENSE.items():
        if key != "compute_preconditioner":
            setattr(settings, key, value)
    settings.verbose = False
    settings.eps_primal_inf = settings.eps_dual_inf = PROXQP_INFEASIBILITY_TOL
    qp.init(P, q, A, b, G, lower, h, compute_preconditioner=_PROXQP_DENSE["compute_preconditioner"])
    qp.solve()
    return qp.results


def _dual(v) -> np.ndarray | None:
    if isinstance(v, np.ndarray):  # (the back-ends' usual answer: no conversion)
        return None if v.size == 0 else v if v.dtype == np.float64 else v.astype(float)
    return None if v is None or np.size(v) == 0 else np.asarray(v, dtype=float)


_MINUS_INF: dict[int, np.ndarray] = {}
_PROXQP: list = []


def _proxqp():
    """``proxsuite.proxqp``, imported at the first call (an import statement per QP costs µs)."""
    if not _PROXQP:
        from proxsuite import proxqp

        _PROXQP.append(proxqp)
    return _PROXQP[0]


def _minus_inf(p: int) -> np.ndarray:
    """A read-only (p,) array of −inf (ProxQP's lower bounds of ``G x ≤ h``), one per size."""
    out = _MINUS_INF.get(p)
    if out is None:
        out = _MINUS_INF[p] = np.full(p, -np.inf)
        out.setflags(write=False)
    return out


def _iterations(solution) -> int | None:
    """The back-end's iteration count, when it reports one."""
    extras = getattr(solution, "extras", None) or {}
    info = extras.get("info")
    count = getattr(info, "iter", None)
    if count is None:
        count = extras.get("iterations")
        if count is not None:
            count = np.ravel(count)[0]
    return None if count is None else int(count)


def _unconstrained(P, q) -> np.ndarray | None:
    """The minimiser x = −P⁻¹q, by Cholesky, when P ≻ 0 (else None: the back-end decides)."""
    if not isinstance(P, np.ndarray):
        return None
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return None
    y = np.linalg.solve(L, -q)
    return np.linalg.solve(L.T, y)


def _status(solution) -> str:
    """A short description of a back-end's status, when it gives one."""
    info = (getattr(solution, "extras", None) or {}).get("info")
    status = getattr(info, "status", None)
    if status is None:
        status = getattr(info, "status_val", None)
    return f"status {status}" if status is not None else "solution.found is False"
