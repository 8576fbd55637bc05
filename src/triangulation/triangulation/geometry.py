"""Multi-view geometry in numpy: fundamental matrices, batched N-view DLT, Gauss-Newton.

Conventions
-----------
* ``P`` are (3, 4) projection matrices mapping homogeneous **world** points
  (``map``, metres) to homogeneous pixels, as ``PinholeCamera.projection_matrix``.
* Batched functions take ``P`` of shape (B, V, 3, 4), pixels ``uv`` (B, V, 2)
  and a view ``mask`` (B, V) bool: B independent points, each observed in up
  to V views; masked-out views are ignored (their P and uv may be anything
  finite).
* A point needs at least two unmasked views; with fewer the result is NaN.
"""

from __future__ import annotations

import numpy as np


def camera_centre(P: np.ndarray) -> np.ndarray:
    """(3,) world position of the centre of a finite camera with (3, 4) ``P``."""
    return -np.linalg.solve(P[:, :3], P[:, 3])


def fundamental_matrix(P1: np.ndarray, P2: np.ndarray) -> np.ndarray:
    """(3, 3) F with x2^T F x1 = 0 for homogeneous pixels x1 of camera 1, x2 of camera 2.

    F = [e2]_x P2 P1^+, e2 = P2 C1 (Hartley & Zisserman eq. 9.1); scaled to unit
    Frobenius norm.
    """
    c1 = np.append(camera_centre(P1), 1.0)
    e2 = P2 @ c1
    ex = np.array([[0.0, -e2[2], e2[1]], [e2[2], 0.0, -e2[0]], [-e2[1], e2[0], 0.0]])
    F = ex @ P2 @ np.linalg.pinv(P1)
    return F / np.linalg.norm(F)


def epipolar_distance(F: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Symmetric epipolar distance (px) of pixel pairs, the larger of the two point-line ones.

    ``F`` (..., 3, 3) maps camera-1 pixels to lines in camera 2; ``x1``, ``x2``
    (..., 2) pixels. Returns (...,).
    """
    h1 = np.concatenate([x1, np.ones(x1.shape[:-1] + (1,))], axis=-1)
    h2 = np.concatenate([x2, np.ones(x2.shape[:-1] + (1,))], axis=-1)
    l2 = np.einsum('...ij,...j->...i', F, h1)
    l1 = np.einsum('...ji,...j->...i', F, h2)
    alg = np.abs(np.einsum('...i,...i->...', h2, l2))
    d2 = alg / np.maximum(np.hypot(l2[..., 0], l2[..., 1]), 1e-300)
    d1 = alg / np.maximum(np.hypot(l1[..., 0], l1[..., 1]), 1e-300)
    return np.maximum(d1, d2)


def dlt_triangulate(P: np.ndarray, uv: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Linear N-view triangulation (DLT), batched.

    ``P`` (B, V, 3, 4), ``uv`` (B, V, 2) px, ``mask`` (B, V) bool. Returns (B, 3)
    world points (metres); NaN rows where fewer than two views are unmasked or
    the system is singular. Each view gives the rows u P3 - P1 and v P3 - P2,
    divided by |P3[:3]| so that its algebraic error is depth times pixel error
    (as cv2.triangulatePoints for P of similar scale); the point is the least-squares solution with
    X4 = 1 (inhomogeneous DLT, exact for finite points such as the markers),
    solved through the 3x3 normal equations (a singular system gives NaN).
    """
    rows = np.concatenate([uv[..., 0, None] * P[..., 2, :] - P[..., 0, :],
                           uv[..., 1, None] * P[..., 2, :] - P[..., 1, :]], axis=1)
    p3 = P[..., 2, :3]
    scale = mask / np.sqrt((p3 * p3).sum(axis=-1))  # (B, V): a view's rows ~ depth * px
    m = np.concatenate([scale, scale], axis=1)
    rows = rows * m[..., None]
    At = rows[..., :3].transpose(0, 2, 1)
    AtA = At @ rows[..., :3]
    Atb = -(At @ rows[..., 3:4])
    return _solve_normal3(AtA, Atb, mask.sum(axis=1), closed_form=False)


def _solve_normal3(AtA: np.ndarray, Atb: np.ndarray, views: np.ndarray, *,
                   closed_form: bool) -> np.ndarray:
    """(B, 3) solutions of the DLT normal equations AtA X = Atb ((B, 3, 3), (B, 3, 1);
    AtA is overwritten where a point has fewer than two ``views`` (B,)). NaN rows where
    fewer than two views or the system is singular. ``closed_form``: the adjugate
    (``_inverse_sym3``) instead of LAPACK.
    """
    few = None
    if min(views.tolist(), default=2) < 2:  # plain Python: numpy's any() costs more here
        few = views < 2
        AtA[few] = np.eye(3)
    try:
        if closed_form:
            X = (_inverse_sym3(AtA) @ Atb)[..., 0]
        else:
            X = np.linalg.solve(AtA, Atb)[..., 0]
    except np.linalg.LinAlgError:
        X = np.einsum('bij,bj->bi', np.linalg.pinv(AtA), Atb[..., 0])
        X[np.abs(np.linalg.det(AtA)) < 1e-18] = np.nan
    if few is not None:
        X[few] = np.nan
    return X


#: batches at least this large solve their 3x3 systems in closed form (``_inverse_sym3``):
#: elementwise over the batch beats LAPACK's per-matrix calls there, not for a few points
CLOSED_FORM_MIN_BATCH = 16


def _inverse_sym3(A: np.ndarray) -> np.ndarray:
    """(B, 3, 3) inverses of symmetric 3x3 matrices by their adjugate. Raises LinAlgError,
    as ``np.linalg.inv`` does for a singular one, when one is not finite or numerically
    singular: |det| <= 1e-12 of the product of its diagonal (the bound of det for a
    positive definite matrix), i.e. all views of a point on one ray.
    """
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 1], A[:, 1, 2], A[:, 2, 2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not (np.isfinite(det).all() and (np.abs(det) > 1e-12 * np.abs(a * d * f)).all()):
        raise np.linalg.LinAlgError('singular 3x3 system')
    out = np.empty_like(A)
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 2] = c00, c01, c02
    out[:, 1, 1], out[:, 1, 2] = a * f - c * c, b * c - a * e
    out[:, 2, 2] = a * d - b * b
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = c01, c02, out[:, 1, 2]
    out /= det[:, None, None]
    return out


def dlt_basis(P: np.ndarray) -> np.ndarray:
    """(V, 4, 16) per-camera terms of the DLT normal matrix, for ``dlt_from_basis``.

    The rows u P3 - P1 and v P3 - P2 of a view (scaled as in ``dlt_triangulate``)
    give the 4 x 4 normal matrix A^T A = M0 + u M1 + v M2 + (u^2 + v^2) M3 with
    M0 = P1 P1^T + P2 P2^T, M1 = -(P3 P1^T + P1 P3^T), M2 = -(P3 P2^T + P2 P3^T) and
    M3 = P3 P3^T (P_i the rows of P, divided by |P3[:3]|^2): linear in
    (1, u, v, u^2 + v^2), so a set's matrix is one product with these terms.
    """
    P = np.asarray(P, dtype=float)
    p1, p2, p3 = P[:, 0], P[:, 1], P[:, 2]

    def outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a[:, :, None] * b[:, None, :]

    terms = np.stack([outer(p1, p1) + outer(p2, p2), -(outer(p3, p1) + outer(p1, p3)),
                      -(outer(p3, p2) + outer(p2, p3)), outer(p3, p3)], axis=1)
    terms /= (p3[:, :3] * p3[:, :3]).sum(axis=1)[:, None, None, None]
    return terms.reshape(P.shape[0], 4, 16)


def dlt_from_basis(basis: np.ndarray, uv: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``dlt_triangulate`` for B points seen by the same V cameras, from their
    ``dlt_basis`` (V, 4, 16); ``uv`` (B, V, 2) px, ``mask`` (B, V) bool. Returns (B, 3)
    world points (m), NaN rows where fewer than two views are unmasked or the
    system is singular.
    """
    b, v = mask.shape
    coeff = np.empty((b, v, 4))
    coeff[..., 0] = 1.0
    coeff[..., 1:3] = uv
    coeff[..., 3] = uv[..., 0] * uv[..., 0] + uv[..., 1] * uv[..., 1]
    coeff = np.where(mask[..., None], coeff, 0.0)
    A = (coeff.reshape(b, 4 * v) @ basis.reshape(4 * v, 16)).reshape(b, 4, 4)
    return _solve_normal3(A[:, :3, :3], -A[:, :3, 3:], mask.sum(axis=1),
                          closed_form=b >= CLOSED_FORM_MIN_BATCH)


def project_batch(P: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project (B, 3) points with (B, V, 3, 4) or (V, 3, 4) P.

    Returns ((B, V, 2) px, (B, V) depth scale w; w <= 0 means behind the camera,
    and its pixels are then meaningless but finite).
    """
    uv, w, _ = _project(P, X)
    return uv, w


def _project(P: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``project_batch`` and the depth scales kept away from zero (the divisors)."""
    if P.ndim == 3:
        v = P.shape[0]  # one 2-D product: (B, 3) @ (3, 3V), the cheapest form for small B
        p = (X @ P[:, :, :3].reshape(3 * v, 3).T + P[:, :, 3].reshape(3 * v)).reshape(-1, v, 3)
    else:
        p = (P[..., :3] @ X[:, None, :, None])[..., 0] + P[..., 3]
    w = p[..., 2]
    ws = np.where(np.abs(w) > 1e-12, w, 1e-12)
    return p[..., :2] / ws[..., None], w, ws


def reprojection_jacobian(P: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
    """Projections (B, V, 2), depth scales (B, V) and Jacobians d(u, v)/dX (B, V, 2, 3).

    ``P`` (B, V, 3, 4) or (V, 3, 4) shared by the batch.
    """
    uv, w, ws = _project(P, X)
    Pb = P if P.ndim == 4 else P[None]
    J = (Pb[..., :2, :3] - uv[..., :, None] * Pb[..., 2:3, :3]) / ws[..., None, None]
    return uv, w, J


def refine_points(P: np.ndarray, uv: np.ndarray, mask: np.ndarray, X0: np.ndarray, *,
                  iterations: int = 1, weights: np.ndarray | None = None,
                  max_step_m: float = 0.05, with_inverse: bool = False):
    """Gauss-Newton minimisation of the (weighted) reprojection error, batched over B points.

    ``P`` (B, V, 3, 4) or (V, 3, 4); ``weights`` (B, V) inverse variance scale of
    each view (1 = nominal pixel noise), default 1. Returns (X (B, 3) m,
    J^T W J (B, 3, 3) in px^-2 m^-2 units of the nominal noise, residuals
    (B, V, 2) px, zero for masked views), and with ``with_inverse`` also
    (J^T W J)^-1 (B, 3, 3) (the covariance divided by the pixel variance).

    J^T W J and the residuals come from the last linearisation (the residuals
    moved by the last step, r - J dx): from a DLT start the step is a fraction of
    a millimetre, so they equal the values at X to far better than the pixel
    noise, and one iteration reaches the minimum to well below a micrometre.
    A step longer than ``max_step_m`` (a bad start) is not taken.
    """
    X = np.array(X0, dtype=float)
    b = X.shape[0]
    wts = mask.astype(float) if weights is None else np.where(mask, weights, 0.0)
    mcol = mask[..., None]
    inverse = None
    last = max(iterations, 1) - 1
    for it in range(last + 1):
        proj, _, J = reprojection_jacobian(P, X)
        r = np.where(mcol, uv - proj, 0.0)
        Jf = J.reshape(b, -1, 3)  # (B, 2V, 3): rows u, v of each view
        JWt = (J * wts[..., None, None]).reshape(b, -1, 3).transpose(0, 2, 1)
        JtJ = JWt @ Jf
        if iterations <= 0:
            break
        if b >= CLOSED_FORM_MIN_BATCH:
            inverse = _inverse_sym3(JtJ)
            dx = inverse @ (JWt @ r.reshape(b, -1, 1))
        elif it == last and with_inverse:
            inverse = np.linalg.inv(JtJ)
            dx = inverse @ (JWt @ r.reshape(b, -1, 1))  # (B, 3, 1)
        else:
            dx = np.linalg.solve(JtJ, JWt @ r.reshape(b, -1, 1))
        if float(np.abs(dx).max()) > max_step_m:
            dx[(np.abs(dx) > max_step_m).any(axis=1)[:, 0]] = 0.0
        X += dx[..., 0]
        if it == last:
            r = r - (Jf @ dx).reshape(r.shape) * mcol
    if with_inverse:
        return X, JtJ, r, (np.linalg.inv(JtJ) if inverse is None else inverse)
    return X, JtJ, r


def point_covariance(JtJ: np.ndarray, pixel_sigma: float) -> np.ndarray:
    """(B, 3, 3) m^2 covariance (J^T Sigma_px^-1 J)^-1, isotropic pixel noise ``pixel_sigma``."""
    return np.linalg.inv(JtJ) * (pixel_sigma ** 2)
