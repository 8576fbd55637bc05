"""Pixel-level measurement model of the winder EKF: one camera's blobs update the filter.

A camera frame is the (K, 2+) array of its blob centres (u, v px of the 1024 x 768
interpolated Wiimote image; a third column, the blob size, is ignored). It updates the
pose block (x, y, z m, theta rad, world frame ``map``) of the state through

    h_i(x) = camera.project(p_i),   p_i = (x, y, z) + Rz(theta) b_i      i = 1, 2, 3

with b_i the markers' body offsets (``MarkerLayout.body_points``, ``winder_base``) and
``camera`` a ``lsvls_core.camera.PinholeCamera`` (with its plumb_bob distortion, if any).

Steps of ``prepare_update`` (called by ``WinderEkf.update_pixels`` after the prediction
to the frame's capture time):

1. Predict the three markers' pixels and the analytic (3, 2, 4) projection Jacobian
   (``marker_pixels_and_jacobian``). Analytic, not numerical: one pass (the chain
   rule through rigid motion, the optical frame, the perspective division and the
   distortion polynomial) instead of eight extra ``project`` calls, exact, and
   tested against central differences of ``project`` itself, so it cannot drift from
   the camera model unnoticed.
2. Candidates: markers in front of the camera and predicted at most
   ``view_margin_px`` outside the image.
3. Correspondence: global nearest neighbour -- a Hungarian assignment
   (``scipy.optimize.linear_sum_assignment``) on the 2-dof Mahalanobis distance
   d^2 = (z_j - h_i)^T S_i^-1 (z_j - h_i), S_i = H_i P H_i^T + R_i, with one dummy
   "not seen" column per marker at the cost of the gate. A ghost blob stays
   unassigned, a missing blob leaves its marker unmatched.
4. Per-blob gate: a pair is used only if d^2 <= chi^2_2(``blob_gate_probability``).
5. The stacked update of the accepted blobs: H (2k, 4), y (2k,), R (2k, 2k) block
   diagonal with R_i = sigma_px^2 I2 + sigma_t^2 u_dot_i u_dot_i^T (``timing_sigma_s``:
   the uncertainty of the frame's capture time, moved into pixels by the marker's
   predicted pixel velocity u_dot_i, px/s).

``planar_pose`` is the one-camera first fix (the pixel mode's initialisation).
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools
import math

import numpy as np
from scipy.special import chdtri

from lsvls_core.camera import PinholeCamera

#: px: 0.5 px Gaussian centre noise plus integer rounding (1/12 px^2), the simulated Wiimote.
DEFAULT_PIXEL_SIGMA_PX = math.sqrt(0.5 ** 2 + 1.0 / 12.0)
#: m: default height of the markers' plane (``CircularRoute().height``).
DEFAULT_PLANE_HEIGHT_M = 0.30


@dataclass(frozen=True)
class PixelConfig:
    """Settings of the pixel measurement model. Units: px, s, m.

    pixel_sigma_px : one-sigma noise of a blob centre, isotropic (px).
    blob_gate_probability : per-blob chi-square gate (2 dof) of the assignment and update;
        0.999 -> d^2 <= 13.8.
    view_margin_px : a marker predicted further outside the image is not a candidate.
    max_blobs : frames with more blobs are rejected as invalid (Wiimote: 4).
    plane_height_m : world z of the markers' plane (the route height), the start of the
        one-camera pose ``planar_pose``.
    plane_height_sigma_m : prior sigma of that height in ``planar_pose`` (m).
    fix_gate_probability : a one-camera pose is accepted as a fix only when its
        reprojection chi-square (2 dof: 6 pixel values, 4 pose unknowns) is within this
        quantile and the second-best labelling is outside it (no ambiguity).
    """

    pixel_sigma_px: float = DEFAULT_PIXEL_SIGMA_PX
    blob_gate_probability: float = 0.999
    view_margin_px: float = 20.0
    max_blobs: int = 8
    plane_height_m: float = DEFAULT_PLANE_HEIGHT_M
    plane_height_sigma_m: float = 0.01
    fix_gate_probability: float = 0.999

    def __post_init__(self) -> None:
        for name in ('pixel_sigma_px', 'plane_height_sigma_m'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'pixel model: {name} must be > 0, got {value!r}')
        for name in ('blob_gate_probability', 'fix_gate_probability'):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(f'pixel model: {name} must be in (0, 1)')
        if not (math.isfinite(self.view_margin_px) and math.isfinite(self.plane_height_m)):
            raise ValueError('pixel model: view_margin_px and plane_height_m must be finite')
        if self.max_blobs < 1:
            raise ValueError('pixel model: max_blobs must be >= 1')

    @property
    def blob_gate(self) -> float:
        """Per-blob chi-square gate, 2 dof."""
        return float(chdtri(2, 1.0 - self.blob_gate_probability))

    @property
    def fix_gate(self) -> float:
        """Reprojection chi-square gate of a one-camera fix, 2 dof."""
        return float(chdtri(2, 1.0 - self.fix_gate_probability))


@dataclass(frozen=True)
class PixelUpdate:
    """The prepared update of one frame (see the module doc).

    markers, blobs : (k,) indices of the accepted pairs (marker 0..2, blob row)
    h4 : (2k, 4) Jacobian of the stacked pixels w.r.t. (x, y, z, theta), px/m, px/rad
    y : (2k,) innovation, observed - predicted, px
    r : (2k, 2k) measurement covariance, px^2
    d2 : (k,) Mahalanobis distance of each accepted pair (2 dof)
    pixel_velocity : (k, 2) predicted pixel velocity of each accepted marker, px/s
    candidates : markers predicted in view (``candidates - accepted`` were not matched:
        missing, or every blob outside the gate)
    unassigned_blobs : blobs not used (ghosts, or outside the gate)
    """

    markers: np.ndarray
    blobs: np.ndarray
    h4: np.ndarray
    y: np.ndarray
    r: np.ndarray
    d2: np.ndarray
    pixel_velocity: np.ndarray
    candidates: int
    unassigned_blobs: int

    @property
    def accepted(self) -> int:
        """Number of blobs used."""
        return int(self.markers.size)


def marker_world_points(pose: np.ndarray, body_points: np.ndarray) -> np.ndarray:
    """(3, 3) world rows p1 p2 p3 (m) for ``pose`` (x, y, z m, theta rad)."""
    c, s = math.cos(pose[3]), math.sin(pose[3])
    bx, by, bz = body_points[:, 0], body_points[:, 1], body_points[:, 2]
    return np.column_stack([pose[0] + c * bx - s * by, pose[1] + s * bx + c * by,
                            pose[2] + bz])


def distortion_jacobian(xy: np.ndarray, coeffs: tuple[float, ...]) -> np.ndarray:
    """(N, 2, 2) d(x_d, y_d) / d(x, y) of ``lsvls_core.distortion.distort_normalized`` at
    the (N, 2) undistorted normalised coordinates ``xy``.
    """
    k1, k2, p1, p2, k3 = coeffs
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    d_radial = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3)      # d radial / d r2
    jac = np.empty((xy.shape[0], 2, 2))
    cross = 2.0 * x * y * d_radial
    jac[:, 0, 0] = radial + 2.0 * x * x * d_radial + 2.0 * p1 * y + 6.0 * p2 * x
    jac[:, 0, 1] = cross + 2.0 * p1 * x + 2.0 * p2 * y
    jac[:, 1, 0] = cross + 2.0 * p1 * x + 2.0 * p2 * y
    jac[:, 1, 1] = radial + 2.0 * y * y * d_radial + 6.0 * p1 * y + 2.0 * p2 * x
    return jac


def marker_pixels_and_jacobian(camera: PinholeCamera, pose: np.ndarray,
                               body_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Predicted pixels (3, 2) of p1 p2 p3 (``camera.project``; NaN rows behind the camera)
    and their analytic Jacobian (3, 2, 4) w.r.t. the pose (x, y, z m, theta rad): px/m and
    px/rad.

    Chain: p = t + Rz(theta) b; q = R_cam_world (p - c) (optical frame, m);
    n = (q_x / q_z, q_y / q_z); n_d = distort(n); (u, v) = (fx n_d,x + cx, fy n_d,y + cy),
    so d n / d p = (R_cam_world[:2] - n R_cam_world[2]) / q_z.
    """
    c, s = math.cos(pose[3]), math.sin(pose[3])
    bx, by = body_points[:, 0], body_points[:, 1]
    world = body_points.copy()
    world[:, 0] = pose[0] + c * bx - s * by
    world[:, 1] = pose[1] + s * bx + c * by
    world[:, 2] += pose[2]
    uv = camera.project(world)
    rot = camera.rotation                              # R_world_cam: q = (p - c) @ rot
    q = (world - camera.position) @ rot                # (3, 3) optical, m
    dp_dtheta = np.zeros((3, 3))
    dp_dtheta[:, 0] = -s * bx - c * by
    dp_dtheta[:, 1] = c * bx - s * by
    dq_dtheta = dp_dtheta @ rot                        # (3, 3)
    with np.errstate(divide='ignore', invalid='ignore'):
        inv_z = np.where(q[:, 2] > 1e-9, 1.0 / q[:, 2], np.nan)
    n = q[:, :2] * inv_z[:, None]
    jac = np.empty((3, 2, 4))
    # d n_a / d p_b = (rot[b, a] - n_a rot[b, 2]) / q_z
    jac[:, :, :3] = inv_z[:, None, None] * (rot[:, :2].T[None, :, :]
                                            - n[:, :, None] * rot[:, 2][None, None, :])
    jac[:, :, 3] = inv_z[:, None] * (dq_dtheta[:, :2] - n * dq_dtheta[:, 2:3])
    if camera.has_distortion:
        jac = distortion_jacobian(n, camera.distortion) @ jac
    jac[:, 0, :] *= camera.fx
    jac[:, 1, :] *= camera.fy
    return uv, jac


def assign_blobs(predicted: np.ndarray, innovation_covs: np.ndarray, blobs_uv: np.ndarray,
                 gate: float) -> tuple[list[tuple[int, int]], np.ndarray]:
    """Global nearest-neighbour correspondence of M predicted markers and K blobs.

    ``predicted`` (M, 2) px, ``innovation_covs`` (M, 2, 2) px^2, ``blobs_uv`` (K, 2) px.
    Returns the pairs (marker row, blob row) whose 2-dof Mahalanobis distance is at most
    ``gate`` (the Hungarian assignment with a "not seen" option of cost ``gate`` per
    marker, so a pair is made only when it beats leaving the marker unmatched), and the
    (M, K) distance matrix. Invariant under a permutation of the blobs (up to exact ties).
    """
    m, k = predicted.shape[0], blobs_uv.shape[0]
    du = blobs_uv[None, :, 0] - predicted[:, 0, None]                # (M, K)
    dv = blobs_uv[None, :, 1] - predicted[:, 1, None]
    s_uu = innovation_covs[:, 0, 0, None]
    s_uv = innovation_covs[:, 0, 1, None]
    s_vv = innovation_covs[:, 1, 1, None]
    d2 = (s_vv * du * du - 2.0 * s_uv * du * dv + s_uu * dv * dv) / (s_uu * s_vv - s_uv * s_uv)
    big = 1e6 * (gate + 1.0)
    cost = np.full((m, k + m), big)
    cost[:, :k] = np.where(d2 <= gate, d2, big)
    cost[np.arange(m), k + np.arange(m)] = gate
    from scipy.optimize import linear_sum_assignment  # 0.18 s of import: pixels mode only

    rows, cols = linear_sum_assignment(cost)
    pairs = [(int(i), int(j)) for i, j in zip(rows, cols) if j < k and d2[i, j] <= gate]
    return pairs, d2


def prepare_update(camera: PinholeCamera, pose: np.ndarray, pose_rate: np.ndarray,
                   pose_cov: np.ndarray, blobs_uv: np.ndarray, body_points: np.ndarray,
                   config: PixelConfig, timing_sigma_s: float = 0.0,
                   noise_scale: float = 1.0) -> PixelUpdate | None:
    """Correspondence, gating and the stacked linearised measurement of one frame.

    ``pose`` (4,) and ``pose_rate`` (4,) (x, y, z, theta and their rates: m, rad, m/s,
    rad/s) and ``pose_cov`` (4, 4) are the filter's prediction at the frame's capture
    time (the covariance of what the pixels see); ``blobs_uv`` (K, 2) px; ``noise_scale``
    multiplies the pixel noise variance ``config.pixel_sigma_px``^2.
    Returns None when no marker is predicted in view or there are no blobs (the frame
    says nothing about the pose); otherwise the update, possibly with no accepted blob.
    """
    uv, jac = marker_pixels_and_jacobian(camera, pose, body_points)
    margin = config.view_margin_px
    with np.errstate(invalid='ignore'):
        in_view = (np.isfinite(uv).all(axis=1) & (uv[:, 0] >= -margin)
                   & (uv[:, 0] <= camera.width + margin) & (uv[:, 1] >= -margin)
                   & (uv[:, 1] <= camera.height + margin))
    if blobs_uv.shape[0] == 0 or not in_view.any():
        return None
    cand = np.flatnonzero(in_view)
    jc = jac[cand] if cand.size < 3 else jac                         # (M, 2, 4)
    vel = jc @ pose_rate                                             # (M, 2) px/s
    r = np.zeros((cand.size, 2, 2))
    r[:, 0, 0] = r[:, 1, 1] = noise_scale * config.pixel_sigma_px ** 2
    if timing_sigma_s > 0.0:
        r += timing_sigma_s ** 2 * (vel[:, :, None] * vel[:, None, :])
    s = jc @ pose_cov @ jc.transpose(0, 2, 1) + r
    gate = config.blob_gate
    pairs, d2 = assign_blobs(uv[cand], s, blobs_uv, gate)
    rows = np.array([i for i, _ in pairs], dtype=int)
    cols = np.array([j for _, j in pairs], dtype=int)
    k = rows.size
    h4 = jc[rows].reshape(2 * k, 4)
    y = (blobs_uv[cols] - uv[cand[rows]]).reshape(2 * k)
    rk = np.zeros((2 * k, 2 * k))
    for n, i in enumerate(rows):
        rk[2 * n:2 * n + 2, 2 * n:2 * n + 2] = r[i]
    return PixelUpdate(markers=cand[rows], blobs=cols, h4=h4, y=y, r=rk,
                       d2=d2[rows, cols] if k else np.zeros(0),
                       pixel_velocity=vel[rows], candidates=int(cand.size),
                       unassigned_blobs=int(blobs_uv.shape[0] - k))


def _plane_fit(points_xy: np.ndarray, body_xy: np.ndarray) -> tuple[np.ndarray, float]:
    """2-D rigid fit (Kabsch) of ``body_xy`` (3, 2) onto ``points_xy`` (3, 2): (x, y, theta)
    and the RMS residual (m).
    """
    cb, cp = body_xy.mean(axis=0), points_xy.mean(axis=0)
    a, b = body_xy - cb, points_xy - cp
    theta = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])),
                       float(np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])))
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    t = cp - rot @ cb
    res = points_xy - (body_xy @ rot.T + t)
    return np.array([t[0], t[1], theta]), float(np.sqrt(np.mean(np.sum(res ** 2, axis=1))))


def planar_pose(camera: PinholeCamera, blobs_uv: np.ndarray, body_points: np.ndarray,
                config: PixelConfig, *, iterations: int = 5
                ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """One camera's first fix: the planar three-point pose of the markers.

    The markers lie in the horizontal plane z = ``config.plane_height_m`` at known
    spacing, so three labelled blobs over-determine (x, y, theta). Every labelling of
    three of the (K >= 3) blobs is tried: the blobs' rays are cut with the plane
    (``PinholeCamera.pixel_to_plane``, which undistorts) and the body triangle is fitted
    to the three points in 2-D (Kabsch, closed form). The two best labellings are
    refined by Gauss-Newton on the pixels over (x, y, z, theta), with the plane height
    as a prior of sigma ``plane_height_sigma_m``. The isosceles layout has a mirror
    labelling (p1 <-> p2), which no in-plane rigid motion produces: it is refused by the
    residual.

    Returns (pose (4,) x y z m theta rad in (-pi, pi], covariance (4, 4), reprojection
    chi-square (2 dof)), or None when fewer than three blobs hit the plane, the best
    labelling fails ``config.fix_gate`` or the second best passes it too (ambiguous).
    """
    blobs_uv = np.asarray(blobs_uv, dtype=float)[:, :2]
    if blobs_uv.shape[0] < 3:
        return None
    on_plane = camera.pixel_to_plane(blobs_uv, config.plane_height_m)
    ok = np.flatnonzero(np.isfinite(on_plane).all(axis=1))
    if ok.size < 3:
        return None
    body_xy = body_points[:, :2]
    cands = []
    for trio in itertools.permutations(ok.tolist(), 3):
        xyt, rms = _plane_fit(on_plane[list(trio), :2], body_xy)
        cands.append((rms, trio, xyt))
    cands.sort(key=lambda c: c[0])
    refined = []
    for _, trio, xyt in cands[:2]:
        pose = np.array([xyt[0], xyt[1], config.plane_height_m, xyt[2]])
        refined.append(_refine_pose(camera, blobs_uv[list(trio)], body_points, pose, config,
                                    iterations))
    refined.sort(key=lambda r: r[2])
    pose, cov, chi2 = refined[0]
    gate = config.fix_gate
    if not chi2 <= gate or (len(refined) > 1 and refined[1][2] <= gate):
        return None
    pose[3] = math.remainder(pose[3], 2.0 * math.pi)
    return pose, cov, chi2


#: m, rad: a Gauss-Newton step of the one-camera pose below this has converged
GN_CONVERGED = 1e-9


def _refine_pose(camera: PinholeCamera, uv: np.ndarray, body_points: np.ndarray,
                 pose: np.ndarray, config: PixelConfig, iterations: int
                 ) -> tuple[np.ndarray, np.ndarray, float]:
    """Gauss-Newton on the (3, 2) labelled pixels ``uv`` from ``pose``, with the plane
    height prior: (pose, covariance (J^T W J + prior)^-1, reprojection chi-square).
    """
    w_px = 1.0 / config.pixel_sigma_px ** 2
    w_z = 1.0 / config.plane_height_sigma_m ** 2
    pose = pose.copy()
    normal = np.eye(4)
    chi2 = math.inf
    converged = False
    for it in range(iterations + 1):
        pred, jac = marker_pixels_and_jacobian(camera, pose, body_points)
        if not np.isfinite(pred).all():
            return pose, np.eye(4), math.inf
        res = (uv - pred).reshape(6)
        j = jac.reshape(6, 4)
        chi2 = float(res @ res) * w_px
        normal = w_px * (j.T @ j)
        normal[2, 2] += w_z
        grad = w_px * (j.T @ res)
        grad[2] += w_z * (config.plane_height_m - pose[2])
        if it == iterations or converged:
            break
        step = np.linalg.solve(normal, grad)
        pose += step
        # a step below a nanometre / nanoradian changes nothing: evaluate once more and stop
        converged = float(np.abs(step).max()) < GN_CONVERGED
    return pose, np.linalg.inv(normal), chi2
