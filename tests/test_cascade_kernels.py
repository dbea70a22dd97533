"""The compiled steps of the hqp cascade (baselines/hqp/kernels.py) against their numpy forms.

Each kernel does element-wise arithmetic in the order of the numpy expression
it replaces, so the comparisons are exact (``assert_array_equal``), except the
KKT solve (LAPACK through numba vs. through scipy: compared to 1e-12).
"""

from __future__ import annotations

import numpy as np
import pytest

from redres.numerics import lapack
from redres.resolver import StepInput, clik_acceleration
from redres_baselines.hqp import kernels
from redres_baselines.hqp.cascade import _NO_ROWS, _VIOLATED, _ZERO_ROW
from redres_baselines.hqp.levels import Level, level_slack

SEEDS = range(40)


def _bounds(rng, m, centre):
    """Bounds around ``centre`` (m,): some rows inside, some outside, some one-sided, free or with l = u."""
    lower = centre - rng.uniform(-0.5, 1.5, m)
    upper = np.maximum(centre + rng.uniform(-0.5, 1.5, m), lower)
    lower[rng.random(m) < 0.2] = -np.inf
    upper[rng.random(m) < 0.2] = np.inf
    return lower, upper


def _level(rng, m, n, zero_rows=True):
    C = rng.standard_normal((m, n))
    if zero_rows and m > 1 and rng.random() < 0.5:
        C[int(rng.integers(m))] = 0.0  # a row that constrains nothing
    lower, upper = _bounds(rng, m, C @ rng.standard_normal(n))
    return Level.inequality(C, lower, upper).check(n)


@pytest.mark.parametrize("seed", SEEDS)
def test_hqp_rows_equal_clik_and_the_one_step_bounds(seed):
    rng = np.random.default_rng(seed)
    m, n, r = int(rng.integers(1, 7)), int(rng.integers(2, 9)), int(rng.integers(0, 12))
    J, drift, x, x_d, dx_d, ddx_d = (rng.standard_normal(s) for s in ((m, n), m, m, m, m, m))
    s = StepInput(0.0, np.zeros(n), rng.standard_normal(n), x, J, drift, x_d, dx_d, ddx_d, None)
    kp, kd = rng.uniform(1, 20, m), rng.uniform(1, 20, m)
    A_c = rng.standard_normal((r, n))
    kc, dtau, v = rng.standard_normal(r), rng.standard_normal(r), rng.standard_normal(r)
    c_lower, c_upper = _bounds(rng, r, v)
    inv_dt = 1.0 / rng.uniform(1e-4, 1e-2)
    A, b, C, k, lower, upper = np.empty((m, n)), np.empty(m), np.empty((r, n)), np.empty(r), np.empty(r), np.empty(r)
    total = kernels.hqp_rows(J, ddx_d, drift, s.de, s.e, kp, kd, A_c, kc, dtau, v, c_lower, c_upper, inv_dt,
                             A, b, C, k, lower, upper)
    np.testing.assert_array_equal(A, J)
    np.testing.assert_array_equal(b, clik_acceleration(s, kp, kd))
    np.testing.assert_array_equal(C, A_c)
    np.testing.assert_array_equal(k, kc + dtau)
    np.testing.assert_array_equal(lower, (c_lower - v) * inv_dt - (kc + dtau))
    np.testing.assert_array_equal(upper, (c_upper - v) * inv_dt - (kc + dtau))
    assert np.isfinite(total)
    for bad in (J, A_c, v, dtau) if r else (J, ddx_d):
        if bad.size:
            bad.flat[int(rng.integers(bad.size))] = np.nan
            assert not np.isfinite(kernels.hqp_rows(J, ddx_d, drift, s.de, s.e, kp, kd, A_c, kc, dtau, v, c_lower,
                                                    c_upper, inv_dt, A, b, C, k, lower, upper))
            bad[np.isnan(bad)] = 0.0


@pytest.mark.parametrize("seed", SEEDS)
def test_bound_checks_equal_the_numpy_comparisons(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 15))
    r = rng.standard_normal(m)
    lower, upper = _bounds(rng, m, np.zeros(m))
    for values in (r, np.zeros(m), np.where(rng.random(m) < 0.1, np.nan, r)):
        assert kernels.within(values, lower, upper) == bool((values <= upper).all() and (lower <= values).all())
        assert kernels.below(values, upper) == bool((values <= upper).all())
    assert kernels.within(lower, lower, upper)  # on the bounds (where finite): inside


@pytest.mark.parametrize("seed", SEEDS)
def test_own_rows_are_the_finite_sides_of_the_level(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    level = _level(rng, int(rng.integers(1, 12)), n)
    iu, il = level.iu, level.il
    G = np.full((iu.size + il.size + 3, n + 2), 7.0)  # a view with other rows and columns around it
    h = np.full(iu.size + il.size + 3, 7.0)
    kernels.own_rows(level.C, level.lower, level.upper, iu, il, G[:iu.size + il.size, :n], h)
    np.testing.assert_array_equal(G[:iu.size + il.size, :n], np.concatenate((level.C[iu], -level.C[il])))
    np.testing.assert_array_equal(h[:iu.size + il.size], np.concatenate((level.upper[iu], -level.lower[il])))
    assert np.all(G[iu.size + il.size:] == 7.0) and np.all(G[:, n:] == 7.0) and np.all(h[iu.size + il.size:] == 7.0)


def _kept_rows_numpy(level, x, inside, margin, offset):
    """The rows a level passes below, as the cascade wrote them with numpy (see keep_rows' docstring)."""
    C, lo, up, iu, il = level.C, level.lower, level.upper, level.iu, level.il
    Gx = np.concatenate((C[iu], -C[il]))
    if inside:
        violated = np.zeros(C.shape[0], dtype=bool)
        h = np.concatenate((up[iu], -lo[il]))
        hk = h + margin * (1.0 + np.abs(h))
    else:
        r = C @ x
        proj = np.minimum(np.maximum(r, lo), up)
        violated = np.abs(r - proj) > _VIOLATED * (1.0 + np.abs(proj))
        hk = np.concatenate((np.maximum(up[iu], r[iu]), -np.minimum(lo[il], r[il])))
        hk += margin * (1.0 + np.abs(hk))
    live = np.einsum("ij,ij->i", Gx, Gx) > _ZERO_ROW
    live &= ~np.concatenate((violated[iu], violated[il]))
    owners = offset + np.concatenate((iu, il))
    return violated, Gx[live], hk[live], owners[live], C[violated]


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("inside", [False, True])
def test_kept_rows_equal_the_numpy_bookkeeping(seed, inside):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 8)), int(rng.integers(1, 12))
    level = _level(rng, m, n)
    x = rng.standard_normal(n)
    nb, offset = level.iu.size + level.il.size, int(rng.integers(0, 5))
    violated, Gk, hk, owners, E = (np.zeros(m, bool), np.zeros((nb, n)), np.zeros(nb), np.zeros(nb, np.intp),
                                   np.zeros((m, n)))
    active = np.zeros(offset + m + 2, dtype=bool)
    n_violated, n_live = kernels.keep_rows(level.C, level.C @ x, level.lower, level.upper, level.iu, level.il,
                                           inside, _VIOLATED, _ZERO_ROW, 1e-9, offset, violated, active,
                                           Gk, hk, owners, E)
    ref = _kept_rows_numpy(level, x, inside, 1e-9, offset)
    np.testing.assert_array_equal(violated, ref[0])
    assert n_violated == ref[0].sum() and n_live == ref[1].shape[0]
    np.testing.assert_array_equal(Gk[:n_live], ref[1])
    np.testing.assert_array_equal(hk[:n_live], ref[2])
    np.testing.assert_array_equal(owners[:n_live], ref[3])
    np.testing.assert_array_equal(E[:n_violated], ref[4])
    np.testing.assert_array_equal(np.flatnonzero(active), offset + np.flatnonzero(ref[0]))


def test_the_random_levels_hold_violated_zero_and_one_sided_rows():
    """The seeds above exercise what the bookkeeping distinguishes."""
    seen = {"violated": 0, "zero": 0, "one-sided": 0, "free": 0}
    for seed in SEEDS:
        rng = np.random.default_rng(seed)
        n, m = int(rng.integers(2, 8)), int(rng.integers(1, 12))
        level = _level(rng, m, n)
        x = rng.standard_normal(n)
        seen["violated"] += int(_kept_rows_numpy(level, x, False, 1e-9, 0)[0].sum())
        seen["zero"] += int(np.sum(np.all(level.C == 0.0, axis=1)))
        seen["one-sided"] += int(np.sum(np.isfinite(level.lower) != np.isfinite(level.upper)))
        seen["free"] += int(np.sum(~np.isfinite(level.lower) & ~np.isfinite(level.upper)))
    assert min(seen.values()) >= 5, seen


def _read_active_numpy(active, z, offset, level, fix_owner, tol):
    """The activity of a QP's rows from its duals, as the cascade wrote it with numpy."""
    on = z > tol * (1.0 + float(np.maximum.reduce(z)))
    start = 0
    if level is not None:
        nu, nl = level.iu.size, level.il.size
        active[offset:offset + level.m_in] = False
        active[offset + level.iu[on[:nu]]] = True
        active[offset + level.il[on[nu:nu + nl]]] = True
        start = nu + nl
    if fix_owner is not None:
        active[fix_owner] = False
        active[fix_owner[on[start:start + fix_owner.size]]] = True


@pytest.mark.parametrize("seed", SEEDS)
def test_activity_from_the_duals_equals_the_numpy_form(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    above = _level(rng, int(rng.integers(1, 8)), n)
    level = None if rng.random() < 0.3 else _level(rng, int(rng.integers(1, 8)), n)
    offset = above.m_in
    fix_owner = None if rng.random() < 0.3 else np.sort(rng.choice(above.m_in, int(rng.integers(1, above.m_in + 1)),
                                                                    replace=False))
    rows = (0 if level is None else level.iu.size + level.il.size) + (0 if fix_owner is None else fix_owner.size)
    if rows == 0:
        return
    z = np.where(rng.random(rows) < 0.5, 0.0, rng.uniform(0, 2, rows)) + rng.uniform(0, 1e-12, rows)
    start = rng.random(offset + (0 if level is None else level.m_in)) < 0.5  # earlier marks, some overwritten
    ref, out = start.copy(), start.copy()
    _read_active_numpy(ref, z, offset, level, fix_owner, 1e-6)
    own = level is not None
    kernels.mark_active(out, z, offset, own, level.iu if own else _NO_ROWS, level.il if own else _NO_ROWS,
                        _NO_ROWS if fix_owner is None else fix_owner, 1e-6)
    if level is not None:  # rows without a finite bound are never active, but the numpy form cleared them
        free = offset + np.setdiff1d(np.arange(level.m_in), np.concatenate((level.iu, level.il)))
        ref[free] = out[free]
    np.testing.assert_array_equal(out, ref)


@pytest.mark.parametrize("seed", SEEDS)
def test_kkt_solve_equals_the_assembled_system(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    p = int(rng.integers(1, n))
    A = rng.standard_normal((int(rng.integers(1, n + 1)), n))
    Px = A.T @ A + 0.01 * np.eye(n)
    N = np.linalg.svd(rng.standard_normal((p, n)), full_matrices=False)[2]
    rhs, d = rng.standard_normal(n), rng.standard_normal(p)
    K = np.zeros((n + p, n + p))
    K[:n, :n], K[:n, n:], K[n:, :n] = Px, N.T, N
    ref = lapack.solve(K, np.concatenate((rhs, d)))[:n]
    work_K, work_B = np.zeros((n + p, n + p)), np.zeros(n + p)
    np.testing.assert_allclose(kernels.kkt_solve(Px, rhs, N, d, work_K, work_B), ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(N @ kernels.kkt_solve(Px, rhs, N, d, work_K, work_B), d, atol=1e-10)


@pytest.mark.parametrize("seed", SEEDS)
def test_slack_and_violated_count_equal_the_numpy_forms(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    level = _level(rng, int(rng.integers(1, 12)), n)
    x = rng.standard_normal(n)
    r = level.C @ x
    w = np.full(level.m_in, 7.0)
    kernels.slack_into(r, level.lower, level.upper, w)
    np.testing.assert_array_equal(w, level_slack(level, x))
    assert kernels.count_violated(w, r, 1e-7) == np.count_nonzero(np.abs(w) > 1e-7 * (1.0 + np.abs(r - w)))
