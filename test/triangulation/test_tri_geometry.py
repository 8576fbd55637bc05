import cv2
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from synth import ring_site

from triangulation.geometry import (
    CLOSED_FORM_MIN_BATCH,
    dlt_basis,
    dlt_from_basis,
    dlt_triangulate,
    epipolar_distance,
    fundamental_matrix,
    point_covariance,
    refine_points,
)

SITE = ring_site(4)
P = np.array([c.projection_matrix for c in SITE.cameras])


def project(X):
    return np.array([c.project(X[None])[0] for c in SITE.cameras])


@settings(max_examples=100, deadline=None)
@given(st.floats(1.6, 2.4), st.floats(-0.4, 0.4), st.floats(0.0, 0.8))
def test_epipolar_constraint_and_exact_dlt(x, y, z):
    X = np.array([x, y, z])
    uv = project(X)
    for a in range(4):
        for b in range(4):
            if a != b:
                F = fundamental_matrix(P[a], P[b])
                assert epipolar_distance(F, uv[a], uv[b]) < 1e-6
    est = dlt_triangulate(P[None], uv[None], np.ones((1, 4), dtype=bool))[0]
    assert np.allclose(est, X, atol=1e-7)


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 2.0))
def test_dlt_from_basis_equals_the_dlt(seed, noise_px):
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(1.7, 2.3, 5), rng.uniform(-0.3, 0.3, 5),
                         rng.uniform(0.0, 0.6, 5)])
    uv = np.stack([project(x) for x in X]) + rng.normal(0.0, noise_px, (5, 4, 2))
    mask = rng.random((5, 4)) < 0.7
    mask[0] = [True, False, False, False]  # one view: no point
    ours = dlt_from_basis(dlt_basis(P), np.where(mask[..., None], uv, 1e9), mask)
    plain = dlt_triangulate(np.broadcast_to(P, (5, 4, 3, 4)), uv, mask)
    assert np.array_equal(np.isnan(ours), np.isnan(plain))
    assert np.isnan(ours[0]).all()
    seen = ~np.isnan(plain[:, 0])
    assert np.allclose(ours[seen], plain[seen], rtol=0.0, atol=1e-9)


def test_dlt_agrees_with_cv2_triangulate_points_and_needs_two_views():
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(1.7, 2.3, 200), rng.uniform(-0.3, 0.3, 200),
                         rng.uniform(0.0, 0.6, 200)])
    exact = np.stack([project(x) for x in X])
    for noise, check in ((0.0, 'exact'), (0.5, 'noisy')):
        uv = exact + rng.normal(0, noise, (200, 4, 2))
        ours = dlt_triangulate(np.broadcast_to(P[:2], (200, 2, 3, 4)), uv[:, :2],
                               np.ones((200, 2), dtype=bool))
        hom = cv2.triangulatePoints(P[0], P[1], uv[:, 0].T.copy(), uv[:, 1].T.copy())
        theirs = (hom[:3] / hom[3]).T
        if check == 'exact':
            assert np.abs(ours - theirs).max() < 1e-7
        else:  # both linear, rows weighted differently: equally good against the truth
            e_ours = np.sqrt(np.mean((ours - X) ** 2))
            e_cv = np.sqrt(np.mean((theirs - X) ** 2))
            assert e_ours < 1.05 * e_cv
    uv = exact
    mask = np.zeros((200, 4), dtype=bool)
    mask[:, 0] = True
    assert np.isnan(dlt_triangulate(np.broadcast_to(P, (200, 4, 3, 4)), uv, mask)).all()


def test_gauss_newton_covariance_matches_monte_carlo():
    rng = np.random.default_rng(1)
    X = np.array([2.0, 0.1, 0.3])
    uv0 = project(X)
    sigma = 0.6
    n = 4000
    uv = uv0[None] + rng.normal(0, sigma, (n, 4, 2))
    mask = np.ones((n, 4), dtype=bool)
    X0 = dlt_triangulate(np.broadcast_to(P, (n, 4, 3, 4)), uv, mask)
    Xr, jtj, res = refine_points(P, uv, mask, X0, iterations=2)
    cost0 = ((uv[:50] - np.stack([project(x) for x in X0[:50]])) ** 2).sum(axis=(1, 2))
    assert (np.square(res[:50]).sum(axis=(1, 2)) <= cost0 + 1e-9).all()
    cov = point_covariance(jtj[:1], sigma)[0]
    emp = np.cov((Xr - X).T)
    assert np.allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(cov)), rtol=0.08)
    d2 = np.einsum('ni,ij,nj->n', Xr - X, np.linalg.inv(cov), Xr - X)
    assert d2.mean() == pytest.approx(3.0, rel=0.08)


def test_weights_scale_the_information():
    uv = project(np.array([2.0, 0.0, 0.3]))[None]
    mask = np.ones((1, 4), dtype=bool)
    X0 = dlt_triangulate(P[None], uv, mask)
    _, jtj1, _ = refine_points(P, uv, mask, X0)
    _, jtj2, _ = refine_points(P, uv, mask, X0, weights=np.full((1, 4), 2.0))
    assert np.allclose(jtj2, 2 * jtj1)


def test_inverse_is_that_of_the_returned_information_and_one_view_is_singular():
    uv = project(np.array([2.0, 0.0, 0.3]))[None]
    mask = np.ones((1, 4), dtype=bool)
    X0 = dlt_triangulate(P[None], uv, mask) + 0.002
    X, jtj, res, inv = refine_points(P, uv, mask, X0, iterations=2, with_inverse=True)
    assert np.allclose(inv @ jtj, np.eye(3)[None], atol=1e-9)
    assert np.allclose(refine_points(P, uv, mask, X0, iterations=2)[0], X)
    # a single view (the others masked) cannot fix a point: LinAlgError, which the
    # triangulator turns into a counted 'degenerate_geometry'
    one = np.zeros((1, 4), dtype=bool)
    one[0, 0] = True
    with pytest.raises(np.linalg.LinAlgError):
        refine_points(P, uv, one, X0, with_inverse=True)
    from triangulation.triangulate import Triangulator
    assert Triangulator._refine(P, uv, one, X0, 1, one.astype(float)) is None


def test_large_batches_solve_in_closed_form_with_the_same_result():
    # >= CLOSED_FORM_MIN_BATCH points take the adjugate path; in chunks of 4, LAPACK's
    rng = np.random.default_rng(3)
    n = 40
    assert n >= CLOSED_FORM_MIN_BATCH > 4
    X = np.column_stack([rng.uniform(1.7, 2.3, n), rng.uniform(-0.3, 0.3, n),
                         rng.uniform(0.0, 0.6, n)])
    uv = np.stack([project(x) for x in X]) + rng.normal(0.0, 0.5, (n, 4, 2))
    mask = rng.random((n, 4)) < 0.8
    mask[:, :2] = True
    weights = rng.uniform(0.5, 2.0, (n, 4))
    basis = dlt_basis(P)
    X0 = dlt_from_basis(basis, uv, mask)
    big = refine_points(P, uv, mask, X0, iterations=2, weights=weights, with_inverse=True)
    for k in range(0, n, 4):
        part = slice(k, k + 4)
        assert np.allclose(X0[part], dlt_from_basis(basis, uv[part], mask[part]), atol=1e-9)
        small = refine_points(P, uv[part], mask[part], X0[part], iterations=2,
                              weights=weights[part], with_inverse=True)
        for a, b in zip(big, small):
            assert np.allclose(a[part], b, rtol=1e-9, atol=1e-12)
    one = np.zeros((n, 4), dtype=bool)
    one[:, 0] = True          # one view each: singular in the closed form too
    with pytest.raises(np.linalg.LinAlgError):
        refine_points(P, uv, one, X0, with_inverse=True)
