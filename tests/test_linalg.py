"""Tests of redres.numerics.linalg: SVD split (pseudo-inverse, null space) and the damped least norm."""

import numpy as np
import pytest

from redres.numerics.linalg import damped_least_norm, pinv_null


def _kkt(Q, A, y):
    """min ½ uᵀ Q u s.t. A u = y via the KKT system, solved with lstsq (independent of the code)."""
    n, m = Q.shape[0], A.shape[0]
    K = np.block([[Q, A.T], [A, np.zeros((m, m))]])
    return np.linalg.lstsq(K, np.concatenate([np.zeros(n), y]), rcond=None)[0][:n]


@pytest.mark.parametrize("shape", [(1, 4), (3, 7), (5, 5), (2, 9)])
def test_pinv_null_is_an_exact_completion(shape, rng):
    A = rng.normal(size=shape)
    split = pinv_null(A)
    r, n = shape
    assert split.rank == r
    np.testing.assert_allclose(split.pinv, np.linalg.pinv(A), atol=1e-12)
    K = split.null
    assert K.shape == (n, n - r)
    np.testing.assert_allclose(A @ K, 0.0, atol=1e-12)
    np.testing.assert_allclose(K.T @ K, np.eye(n - r), atol=1e-12)
    # [A; Kᵀ] [A⁺, K] = I: the completion (16) is invertible with this inverse
    T = np.vstack([A, K.T])
    np.testing.assert_allclose(T @ np.hstack([split.pinv, K]), np.eye(n), atol=1e-11)


def test_pinv_null_reports_the_rank_of_dependent_rows(rng):
    B = rng.normal(size=(2, 6))
    A = np.vstack([B, B[0] + 2 * B[1]])  # third row dependent
    split = pinv_null(A)
    assert split.rank == 2
    assert split.null.shape == (6, 4)
    np.testing.assert_allclose(A @ split.null, 0.0, atol=1e-12)
    np.testing.assert_allclose(split.pinv, np.linalg.pinv(A, rcond=1e-10), atol=1e-10)
    # the left singular vector of the zero singular value involves all three rows
    assert np.all(np.abs(split.U[:, 2]) > 1e-3)


@pytest.mark.parametrize("seed", range(4))
def test_undamped_least_norm_is_the_least_norm_qp(seed):
    rng = np.random.default_rng(seed)
    J, y = rng.normal(size=(3, 7)), rng.normal(size=3)
    x, sigma, lam2 = damped_least_norm(J, y)
    assert lam2 == 0.0
    assert sigma == pytest.approx(np.linalg.svd(J, compute_uv=False)[-1] ** 2, rel=1e-10)
    np.testing.assert_allclose(x, _kkt(np.eye(7), J, y), atol=1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_weighted_least_norm_is_the_weighted_qp(seed):
    rng = np.random.default_rng(seed)
    J, y = rng.normal(size=(3, 7)), rng.normal(size=3)
    winv = rng.uniform(0.05, 1.0, 7)
    x, _, _ = damped_least_norm(J, y, winv=winv)
    np.testing.assert_allclose(x, _kkt(np.diag(1 / winv), J, y), atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_damped_solution_is_regularised_least_squares_with_the_damping_of_eq13(seed):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(3, 7)) * np.array([[1.0], [1.0], [0.05]])  # one small singular value
    y = rng.normal(size=3)
    sigma = np.linalg.svd(J, compute_uv=False)[-1] ** 2
    eps, lam_max = 4.0 * sigma, 0.3
    x, s, lam2 = damped_least_norm(J, y, threshold=eps, damping_max=lam_max)
    assert s == pytest.approx(sigma, rel=1e-9)
    assert lam2 == pytest.approx((1 - sigma / eps) * lam_max**2, rel=1e-9)
    # min ‖J x − y‖² + λ²‖x‖²  ⇔  lstsq on [J; λ I] x = [y; 0]  (5)
    lam = np.sqrt(lam2)
    ref = np.linalg.lstsq(np.vstack([J, lam * np.eye(7)]), np.concatenate([y, np.zeros(7)]), rcond=None)[0]
    np.testing.assert_allclose(x, ref, atol=1e-10)
    # above the threshold: no damping at all
    x0, _, lam0 = damped_least_norm(J, y, threshold=0.5 * sigma, damping_max=lam_max)
    assert lam0 == 0.0
    np.testing.assert_allclose(J @ x0, y, atol=1e-9)
