"""Pinhole model of the Nintendo Wiimote IR camera.

Conventions
-----------
* World frame: ``map`` (REP 105), right-handed, z up, metres (REP 103).
* Camera optical frame ``camera_NN_optical``: z along the optical axis, x to the
  right of the image (increasing u), y down (increasing v) -- the REP 103 optical
  convention.
* Pixels: ``u`` in [0, width), ``v`` in [0, height) of the *interpolated* Wiimote
  image (1024 x 768). The principal point defaults to the image centre.
* Rotations are 3x3 matrices ``R_world_cam`` whose columns are the optical
  frame axes expressed in the world frame.
* Lens distortion: plumb_bob ``(k1, k2, p1, p2, k3)`` (``lsvls_core.distortion``),
  zero by default; ``project`` distorts and ``back_project`` undistorts. The
  linear ``projection_matrix`` is the undistorted pinhole part only.

A point behind the camera (z_optical <= 0) never projects: ``project`` returns
NaN for it, and ``sees`` returns False.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from lsvls_core.distortion import distort_normalized, NO_DISTORTION, undistort_normalized

WIIMOTE_WIDTH_PX = 1024
WIIMOTE_HEIGHT_PX = 768
WIIMOTE_HFOV_RAD = math.radians(45.0)
WIIMOTE_VFOV_RAD = math.radians(30.0)
WIIMOTE_MAX_BLOBS = 4
WIIMOTE_RATE_HZ = 100.0

#: The four corner pixels that bound the footprint (paper section 3.2).
CORNER_PIXELS = np.array(
    [[0.0, 0.0], [0.0, 768.0], [1024.0, 768.0], [1024.0, 0.0]])


def focal_lengths_from_fov(width_px: float, height_px: float,
                           hfov_rad: float, vfov_rad: float) -> tuple[float, float]:
    """Return (fx, fy) in pixels for a pinhole with the given full fields of view."""
    return (0.5 * width_px / math.tan(0.5 * hfov_rad),
            0.5 * height_px / math.tan(0.5 * vfov_rad))


def quaternion_to_matrix(quat_xyzw) -> np.ndarray:
    """(3, 3) rotation matrix of a quaternion (x, y, z, w), normalised first.

    The same as ``scipy.spatial.transform.Rotation.from_quat(q).as_matrix()`` (tested), without
    importing scipy.spatial (0.28 s per process start on these machines).
    """
    x, y, z, w = np.asarray(quat_xyzw, dtype=float) / np.linalg.norm(quat_xyzw)
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)]])


def rotation_look_at(position: np.ndarray, target: np.ndarray,
                     right_hint: np.ndarray | None = None) -> np.ndarray:
    """Rotation ``R_world_cam`` of an optical frame at ``position`` looking at ``target``.

    ``right_hint`` (world frame) is the direction the image x axis (increasing u)
    should point to, as nearly as orthogonality allows; default world x, or
    world y when the optical axis is nearly parallel to world x.
    Raises ValueError when position and target coincide or the hint is parallel
    to the optical axis.
    """
    position = np.asarray(position, dtype=float)
    target = np.asarray(target, dtype=float)
    z_axis = target - position
    norm = np.linalg.norm(z_axis)
    if not norm > 1e-9:
        raise ValueError('look_at target coincides with the camera position')
    z_axis /= norm
    if right_hint is None:
        right_hint = np.array([1.0, 0.0, 0.0])
        if abs(z_axis @ right_hint) > 0.99:
            right_hint = np.array([0.0, 1.0, 0.0])
    right_hint = np.asarray(right_hint, dtype=float)
    x_axis = right_hint - (right_hint @ z_axis) * z_axis
    x_norm = np.linalg.norm(x_axis)
    if not x_norm > 1e-6:
        raise ValueError('right_hint is parallel to the optical axis')
    x_axis /= x_norm
    y_axis = np.cross(z_axis, x_axis)
    return np.column_stack([x_axis, y_axis, z_axis])


def position_from_spherical(r: float, phi: float, theta: float) -> np.ndarray:
    """Camera position from the paper's Figure 2a parameters.

    ``r`` distance to the world origin (m), ``phi`` angle between the world x axis
    and the projection OC' on the xy plane (rad), ``theta`` angle between the
    world z axis and OC (rad).
    """
    return np.array([r * math.sin(theta) * math.cos(phi),
                     r * math.sin(theta) * math.sin(phi),
                     r * math.cos(theta)])


@dataclass(frozen=True)
class PinholeCamera:
    """One Wiimote IR camera of the rig.

    Attributes
    ----------
    camera_id : int
        1-based id, as in the paper (cameras 1 and 2 share an azimuth, ...).
    position : (3,) float64, metres, world frame
    rotation : (3, 3) float64, ``R_world_cam`` (columns = optical axes in world)
    fx, fy, cx, cy : float, pixels
    width, height : int, pixels
    distortion : (k1, k2, p1, p2, k3), dimensionless plumb_bob coefficients
        (``lsvls_core.distortion``); all zero (the default) is the plain pinhole.
    """

    camera_id: int
    position: np.ndarray
    rotation: np.ndarray
    fx: float
    fy: float
    cx: float = WIIMOTE_WIDTH_PX / 2.0
    cy: float = WIIMOTE_HEIGHT_PX / 2.0
    width: int = WIIMOTE_WIDTH_PX
    height: int = WIIMOTE_HEIGHT_PX
    distortion: tuple[float, float, float, float, float] = NO_DISTORTION
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        coeffs = tuple(float(c) for c in self.distortion)
        if len(coeffs) != 5 or not all(np.isfinite(coeffs)):
            raise ValueError(f'camera {self.camera_id}: distortion must be 5 finite numbers '
                             f'(k1, k2, p1, p2, k3), got {self.distortion!r}')
        object.__setattr__(self, 'distortion', coeffs)

    @property
    def has_distortion(self) -> bool:
        """True when any plumb_bob coefficient is non-zero."""
        return any(c != 0.0 for c in self.distortion)

    @property
    def name(self) -> str:
        """ROS name stem, e.g. ``camera_01``."""
        return f'camera_{self.camera_id:02d}'

    @property
    def optical_frame(self) -> str:
        """The frame_id of this camera's image data."""
        return f'{self.name}_optical'

    @property
    def intrinsic_matrix(self) -> np.ndarray:
        """K, (3, 3) float64."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def rotation_cam_world(self) -> np.ndarray:
        """R_cam_world, (3, 3): maps world vectors into the optical frame."""
        return self.rotation.T

    @property
    def translation_cam_world(self) -> np.ndarray:
        """t_cam_world, (3,): the world origin in the optical frame (metres)."""
        return -self.rotation.T @ self.position

    @property
    def projection_matrix(self) -> np.ndarray:
        """P = K [R_cam_world | t_cam_world], (3, 4), world metres -> homogeneous pixels."""
        cached = self._cache.get('P')
        if cached is None:
            extrinsic = np.column_stack([self.rotation_cam_world, self.translation_cam_world])
            cached = self.intrinsic_matrix @ extrinsic
            cached.setflags(write=False)
            self._cache['P'] = cached
        return cached

    def to_optical(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) points in the optical frame (metres)."""
        points_world = np.atleast_2d(np.asarray(points_world, dtype=float))
        return (points_world - self.position) @ self.rotation

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """Project (N, 3) world points to (N, 2) float pixels (u, v).

        Points at or behind the camera plane give NaN rows. Points outside the
        image still get their (out-of-range) pixel coordinates: use ``sees``
        for visibility.
        """
        optical = self.to_optical(points_world)
        depth = optical[:, 2]
        pixels = np.full((optical.shape[0], 2), np.nan)
        front = depth > 1e-9
        if self.has_distortion:
            xy = distort_normalized(optical[front, :2] / depth[front, None], self.distortion)
            pixels[front, 0] = self.fx * xy[:, 0] + self.cx
            pixels[front, 1] = self.fy * xy[:, 1] + self.cy
            return pixels
        pixels[front, 0] = self.fx * optical[front, 0] / depth[front] + self.cx
        pixels[front, 1] = self.fy * optical[front, 1] / depth[front] + self.cy
        return pixels

    def sees(self, points_world: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
        """(N,) bool: point is in front of the camera and at least ``margin_px`` inside the image.

        A negative margin accepts points slightly outside the image.
        """
        pixels = self.project(points_world)
        with np.errstate(invalid='ignore'):
            return ((pixels[:, 0] >= margin_px) & (pixels[:, 0] <= self.width - margin_px)
                    & (pixels[:, 1] >= margin_px) & (pixels[:, 1] <= self.height - margin_px))

    def back_project(self, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays through (N, 2) pixels: (origin (3,), unit directions (N, 3)), world frame.

        This is the paper's eq. 2: X(mu) = camera centre + mu * M^-1 x, after
        undistorting the pixels when the camera has distortion.
        """
        pixels = np.atleast_2d(np.asarray(pixels, dtype=float))
        xy = np.column_stack([(pixels[:, 0] - self.cx) / self.fx,
                              (pixels[:, 1] - self.cy) / self.fy])
        if self.has_distortion:
            xy = undistort_normalized(xy, self.distortion)
        optical = np.column_stack([xy, np.ones(pixels.shape[0])])
        directions = optical @ self.rotation.T
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return self.position.copy(), directions

    def pixel_to_plane(self, pixels: np.ndarray, plane_z: float) -> np.ndarray:
        """Intersect the rays through (N, 2) pixels with the plane z = ``plane_z`` (m).

        Returns (N, 3) world points; rows whose ray does not reach the plane in
        front of the camera are NaN.
        """
        origin, directions = self.back_project(pixels)
        points = np.full((directions.shape[0], 3), np.nan)
        with np.errstate(divide='ignore', invalid='ignore'):
            mu = (plane_z - origin[2]) / directions[:, 2]
        ok = np.isfinite(mu) & (mu > 0)
        points[ok] = origin + mu[ok, None] * directions[ok]
        return points

    def footprint(self, plane_z: float) -> np.ndarray:
        """(4, 2) xy corners of the field of view on the plane z = ``plane_z``.

        The corners are the rays of pixels (0,0), (0,768), (1024,768), (1024,0)
        (paper section 3.2). NaN rows where a corner ray does not reach the plane.
        """
        return self.pixel_to_plane(CORNER_PIXELS * [self.width / 1024.0, self.height / 768.0],
                                   plane_z)[:, :2]

    def distance_to_image_edge(self, points_world: np.ndarray) -> np.ndarray:
        """(N,) signed distance in pixels of each projection to the nearest image edge.

        Positive inside the image, negative outside, -inf behind the camera.
        """
        pixels = self.project(points_world)
        inside = np.minimum.reduce([pixels[:, 0], self.width - pixels[:, 0],
                                    pixels[:, 1], self.height - pixels[:, 1]])
        return np.where(np.isnan(inside), -np.inf, inside)


def camera_id_from_frame(frame_id: str) -> int | None:
    """``camera_07_optical`` -> 7; None if the frame is not a camera optical frame."""
    parts = frame_id.split('_')
    if len(parts) >= 2 and parts[0] == 'camera' and parts[1].isdigit():
        return int(parts[1])
    return None
