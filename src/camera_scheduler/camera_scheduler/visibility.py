"""Vectorised footprint test: how far inside each camera's image the three markers lie.

The *clearance* of a camera for a winder pose is the smallest signed distance
in pixels from any of the three projected markers to the nearest image edge
(positive inside). The *inflated* clearance subtracts ``k_sigma`` standard
deviations of each marker's projection along the axis of that edge (u for the
left/right edges, v for top/bottom), the standard deviation being the pose
covariance (x, y, yaw) carried to pixels through the projection Jacobian. A
marker at or behind a camera's image plane gives -inf.
"""

from __future__ import annotations

from itertools import combinations, permutations
import math

import numpy as np

from lsvls_core.camera import PinholeCamera
from lsvls_core.markers import MarkerLayout
from lsvls_core.rig import Site


class FootprintModel:
    """All cameras of a site stacked for fast projection of the winder markers.

    Attributes
    ----------
    camera_ids : tuple of int, column order of every (S, C) result
    """

    def __init__(self, site: Site) -> None:
        cams = site.cameras
        self.camera_ids = tuple(c.camera_id for c in cams)
        self._index = {cid: i for i, cid in enumerate(self.camera_ids)}
        self._rot = np.stack([c.rotation for c in cams])            # (C, 3, 3) R_world_cam
        self._pos = np.stack([c.position for c in cams])            # (C, 3)
        self._f = np.array([[c.fx, c.fy] for c in cams])             # (C, 2)
        self._cen = np.array([[c.cx, c.cy] for c in cams])           # (C, 2)
        self._size = np.array([[c.width, c.height] for c in cams], dtype=float)  # (C, 2)
        self._body = site.markers.body_points                       # (3, 3)

    def index(self, camera_id: int) -> int:
        """Column of ``camera_id``; KeyError for an unknown id."""
        return self._index[camera_id]

    def project(self, poses: np.ndarray, covariances: np.ndarray | None = None,
                columns: list[int] | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project the markers of (S, 4) poses (x, y, z, yaw) into every camera.

        ``columns`` restricts C to those camera columns (``index``), in that order.

        Returns
        -------
        pixels : (S, C, 3, 2) float64 (u, v), px; NaN where a marker is behind the camera
        sigma : (S, C, 3, 2) float64, px, standard deviation of u and v (0 without covariances)
        front : (S, C, 3) bool, marker in front of the camera
        """
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        sel = slice(None) if columns is None else list(columns)
        rot, pos, foc = self._rot[sel], self._pos[sel], self._f[sel]
        yaw = poses[:, 3]
        c, s = np.cos(yaw), np.sin(yaw)
        bx, by, bz = self._body[:, 0], self._body[:, 1], self._body[:, 2]
        px = poses[:, None, 0] + c[:, None] * bx - s[:, None] * by      # (S, 3)
        py = poses[:, None, 1] + s[:, None] * bx + c[:, None] * by
        pz = poses[:, None, 2] + bz[None, :]
        world = np.stack([px, py, pz], axis=-1)                         # (S, 3, 3)
        d = world[:, None, :, :] - pos[None, :, None, :]                # (S, C, 3, 3)
        opt = np.einsum('scmk,ckj->scmj', d, rot)                       # (S, C, 3, 3)
        depth = opt[..., 2]
        front = depth > 1e-9
        safe = np.where(front, depth, 1.0)
        ratio = opt[..., :2] / safe[..., None]                          # (S, C, 3, 2)
        pixels = foc[None, :, None, :] * ratio + self._cen[sel][None, :, None, :]
        pixels = np.where(front[..., None], pixels, np.nan)
        sigma = np.zeros_like(pixels)
        if covariances is not None:
            covariances = np.asarray(covariances, dtype=float).reshape(-1, 3, 3)
            # d(u, v)/d(world point): f / Z * (rot[:, k, j] - ratio_j * rot[:, k, 2])
            rot_xy = rot[:, :, :2]                                      # (C, 3, 2) [k, j]
            rot_z = rot[:, :, 2]                                        # (C, 3)
            jac_p = (rot_xy[None, :, None, :, :]
                     - ratio[:, :, :, None, :] * rot_z[None, :, None, :, None])  # (S,C,3,k,j)
            jac_p = jac_p * (foc[None, :, None, None, :] / safe[..., None, None])
            # d(world point)/d(x, y, yaw) = [e_x, e_y, dR/dyaw b]
            dyaw = np.stack([-s[:, None] * bx - c[:, None] * by,
                             c[:, None] * bx - s[:, None] * by,
                             np.zeros((poses.shape[0], 3))], axis=-1)   # (S, 3, k)
            jq = np.empty(jac_p.shape[:3] + (2, 3))                     # (S, C, 3, j, q)
            jq[..., 0] = jac_p[..., 0, :]
            jq[..., 1] = jac_p[..., 1, :]
            jq[..., 2] = np.einsum('scmkj,smk->scmj', jac_p, dyaw)
            var = np.einsum('scmjq,sqr,scmjr->scmj', jq, covariances, jq)
            sigma = np.sqrt(np.maximum(var, 0.0))
        return pixels, sigma, front

    def clearance(self, poses: np.ndarray, covariances: np.ndarray | None = None, *,
                  k_sigma: float = 3.0) -> np.ndarray:
        """(S, C) inflated clearance in px of all three markers (see module doc).

        A negative ``k_sigma`` gives the optimistic clearance (markers *may* be inside).
        """
        return self.clearances(poses, covariances, k_sigma=k_sigma)[0]

    def clearances(self, poses: np.ndarray, covariances: np.ndarray | None = None, *,
                   k_sigma: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
        """(S, C) clearances in px with ``-k_sigma`` and ``+k_sigma`` sigma of inflation.

        Returns (must, may): *must* >= m means all three markers are at least m px
        inside the image even ``k_sigma`` sigma off their predicted pixel; *may* >= m
        means they can be, within ``k_sigma`` sigma.
        """
        must, _, may = self.clearance_bands(poses, covariances, k_sigma=k_sigma)
        return must, may

    def clearance_bands(self, poses: np.ndarray, covariances: np.ndarray | None = None, *,
                        k_sigma: float = 3.0, columns: list[int] | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(S, C) clearances in px with ``k_sigma`` sigma against, none, and ``k_sigma``
        sigma for the markers: (must, nominal, may); see ``clearances``. ``columns``
        restricts C to those camera columns, in that order.
        """
        pixels, sigma, front = self.project(poses, covariances, columns)
        size = self._size if columns is None else self._size[list(columns)]
        out = []
        for k in (k_sigma, 0.0, -k_sigma):
            inflate = k * sigma
            low = pixels - inflate
            high = size[None, :, None, :] - pixels - inflate
            per_marker = np.minimum(low, high).min(axis=-1)              # (S, C, 3)
            per_marker = np.where(front, per_marker, -np.inf)
            out.append(per_marker.min(axis=-1))
        return out[0], out[1], out[2]

    def visible_markers(self, pose: np.ndarray, camera_id: int, margin_px: float = 0.0
                        ) -> np.ndarray:
        """(K, 2) pixels of the markers of one pose that camera ``camera_id`` sees."""
        pixels, _, front = self.project(np.asarray(pose, dtype=float)[None])
        i = self._index[camera_id]
        pix = pixels[0, i]
        size = self._size[i]
        with np.errstate(invalid='ignore'):
            inside = (front[0, i] & (pix[:, 0] >= margin_px) & (pix[:, 1] >= margin_px)
                      & (pix[:, 0] <= size[0] - margin_px) & (pix[:, 1] <= size[1] - margin_px))
        return pix[inside]


def blobs_match(predicted: np.ndarray, sigma: np.ndarray, blobs: np.ndarray, *,
                gate_px: float, k_sigma: float = 3.0) -> bool:
    """True when three distinct blobs lie near the three predicted markers.

    ``predicted`` (3, 2) and ``sigma`` (3, 2) px; ``blobs`` (K, >=2) rows (u, v, ...).
    Marker m accepts a blob closer than ``gate_px + k_sigma * max(sigma[m])`` px.
    Tries every assignment of three of the K <= 4 blobs (at most 24).
    """
    return math.isfinite(match_residual(predicted, sigma, blobs, gate_px=gate_px,
                                        k_sigma=k_sigma))


def match_residual(predicted: np.ndarray, sigma: np.ndarray, blobs: np.ndarray, *,
                   gate_px: float, k_sigma: float = 3.0) -> float:
    """px: the RMS distance of the best assignment of three distinct blobs to the three
    predicted markers among those inside the gate of ``blobs_match``; inf when there is none.
    """
    blobs = np.asarray(blobs, dtype=float).reshape(-1, blobs.shape[-1] if blobs.size else 3)
    if blobs.shape[0] < 3 or not np.all(np.isfinite(predicted)):
        return math.inf
    uv = blobs[:, :2]
    if not np.all(np.isfinite(uv)):
        return math.inf
    dist = np.linalg.norm(uv[None, :, :] - predicted[:, None, :], axis=-1)   # (3, K)
    gate = gate_px + k_sigma * sigma.max(axis=1)                            # (3,)
    ok = dist <= gate[:, None]
    best = math.inf
    for a, b, c in permutations(range(uv.shape[0]), 3):
        if ok[0, a] and ok[1, b] and ok[2, c]:
            best = min(best, float(dist[0, a] ** 2 + dist[1, b] ** 2 + dist[2, c] ** 2))
    return math.sqrt(best / 3.0)


def pose_on_plane(camera: PinholeCamera, blobs: np.ndarray, plane_z: float,
                  layout: MarkerLayout) -> tuple[float, float, float] | None:
    """(x m, y m, yaw rad) of the winder from one camera's blobs, or None.

    The markers lie in the plane z = ``plane_z``: each blob's ray meets it in one
    point. Of the triples of those points (K <= 4 blobs) the one whose side lengths
    are nearest the layout's is taken; its apex (opposite the shortest side, the
    rear pair) is p3, P the midpoint of the other two. None when fewer than three
    rays reach the plane.
    """
    blobs = np.asarray(blobs, dtype=float)
    if blobs.ndim != 2 or blobs.shape[0] < 3:
        return None
    points = camera.pixel_to_plane(blobs[:, :2], plane_z)[:, :2]
    points = points[np.all(np.isfinite(points), axis=1)]
    if points.shape[0] < 3:
        return None
    side = sorted(layout.pairwise_distances.values())
    best = None
    for triple in combinations(range(points.shape[0]), 3):
        tri = points[list(triple)]
        pairs = [(0, 1, 2), (0, 2, 1), (1, 2, 0)]          # (i, j, apex opposite i-j)
        lengths = [float(np.linalg.norm(tri[i] - tri[j])) for i, j, _ in pairs]
        cost = sum((a - b) ** 2 for a, b in zip(sorted(lengths), side))
        if best is None or cost < best[0]:
            i, j, apex = pairs[int(np.argmin(lengths))]
            best = (cost, 0.5 * (tri[i] + tri[j]), tri[apex])
    _, centre, front = best
    yaw = math.atan2(front[1] - centre[1], front[0] - centre[0])
    return float(centre[0]), float(centre[1]), yaw
