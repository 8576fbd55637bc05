"""The three IR markers on the winder and the pose they define (paper eqs. 4-5).

Body frame ``winder_base`` (REP 103): origin at P, the midpoint of the rear
markers p1 and p2; x forward (towards the front marker p3), y left, z up.
p1 is the rear-left marker, p2 the rear-right one, p3 the front one, so that
P -> p3 is perpendicular to p1 - p2 and theta = atan2(y_p3 - y_P, x_p3 - x_P).
The winder moves in the horizontal plane: the pose is (x, y, z, theta) with
z the height of the marker plane.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

MARKER_NAMES = ('p1', 'p2', 'p3')


@dataclass(frozen=True)
class MarkerLayout:
    """Marker positions in the body frame.

    Attributes
    ----------
    rear_separation : float, metres, distance |p1 - p2|
    front_offset : float, metres, distance |P - p3|
    """

    rear_separation: float = 0.40
    front_offset: float = 0.50

    def __post_init__(self) -> None:
        for name in ('rear_separation', 'front_offset'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'marker layout: {name} must be a positive finite number '
                                 f'of metres, got {value!r}')

    @property
    def body_points(self) -> np.ndarray:
        """(3, 3) float64: rows p1, p2, p3 in the body frame (metres)."""
        half = 0.5 * self.rear_separation
        return np.array([[0.0, half, 0.0], [0.0, -half, 0.0], [self.front_offset, 0.0, 0.0]])

    @property
    def pairwise_distances(self) -> dict[tuple[int, int], float]:
        """Distances between markers (i, j), 0-based, metres."""
        pts = self.body_points
        return {(i, j): float(np.linalg.norm(pts[i] - pts[j]))
                for i in range(3) for j in range(i + 1, 3)}

    def world_points(self, x: float, y: float, z: float, theta: float) -> np.ndarray:
        """(3, 3) world positions of p1, p2, p3 for the pose (x, y, z, theta)."""
        return markers_from_pose(self.body_points, x, y, z, theta)


def rotation_z(theta: float) -> np.ndarray:
    """(3, 3) rotation about z by ``theta`` radians."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def markers_from_pose(body_points: np.ndarray, x: float, y: float, z: float,
                      theta: float) -> np.ndarray:
    """Body-frame (3, 3) marker points -> world (3, 3) for pose (x, y, z, theta)."""
    return body_points @ rotation_z(theta).T + np.array([x, y, z])


def pose_from_markers(markers: np.ndarray) -> np.ndarray:
    """Pose (x, y, z, theta) from (3, 3) world rows p1, p2, p3 (paper eqs. 4-5).

    x, y, z are those of P = (p1 + p2) / 2; theta = atan2(y_p3 - y_P, x_p3 - x_P)
    in (-pi, pi].
    """
    markers = np.asarray(markers, dtype=float)
    centre = 0.5 * (markers[0] + markers[1])
    theta = math.atan2(markers[2, 1] - centre[1], markers[2, 0] - centre[0])
    return np.array([centre[0], centre[1], centre[2], theta])


def pose_jacobian(markers: np.ndarray) -> np.ndarray:
    """(4, 9) Jacobian of ``pose_from_markers`` w.r.t. the stacked markers (p1, p2, p3).

    Used to carry the marker covariance (9 x 9) into the pose covariance.
    """
    markers = np.asarray(markers, dtype=float)
    centre = 0.5 * (markers[0] + markers[1])
    dx, dy = markers[2, 0] - centre[0], markers[2, 1] - centre[1]
    r2 = dx * dx + dy * dy
    jac = np.zeros((4, 9))
    for k in range(3):
        jac[k, k] = 0.5
        jac[k, 3 + k] = 0.5
    # d theta / d(dx, dy) = (-dy, dx) / r2; d(dx, dy)/dp3 = I, /dp1 = /dp2 = -I/2
    g = np.array([-dy, dx]) / r2
    jac[3, 6:8] = g
    jac[3, 0:2] = -0.5 * g
    jac[3, 3:5] = -0.5 * g
    return jac


def pose_covariance(markers: np.ndarray, marker_covariances: np.ndarray) -> np.ndarray:
    """(4, 4) covariance of ``pose_from_markers`` over (x, y, z, theta) from independent
    markers: (3, 3) world rows p1, p2, p3 (m) and their (3, 3, 3) covariances (m^2).

    The closed form of J C J^T with J = ``pose_jacobian`` and C = blockdiag(C1, C2, C3):
    with S = C1 + C2 and g = d theta / d(p3 - P)_xy = (-dy, dx) / r^2,
    cov(P) = S / 4, cov(P, theta) = -S[:, :2] g / 4 and
    var(theta) = g^T (S_xy / 4 + C3_xy) g.
    """
    m = np.asarray(markers, dtype=float)
    c = np.asarray(marker_covariances, dtype=float)
    dx = m[2, 0] - 0.5 * (m[0, 0] + m[1, 0])
    dy = m[2, 1] - 0.5 * (m[0, 1] + m[1, 1])
    r2 = dx * dx + dy * dy
    g = np.array([-dy / r2, dx / r2])
    quarter_sum = 0.25 * (c[0] + c[1])
    out = np.empty((4, 4))
    out[:3, :3] = quarter_sum
    cross = -(quarter_sum[:, :2] @ g)
    out[:3, 3] = cross
    out[3, :3] = cross
    out[3, 3] = g @ ((quarter_sum[:2, :2] + c[2, :2, :2]) @ g)
    return out


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Wrap radians to (-pi, pi]."""
    wrapped = np.mod(np.asarray(angle) + math.pi, 2.0 * math.pi) - math.pi
    wrapped = np.where(wrapped == -math.pi, math.pi, wrapped)
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped


def quaternion_to_yaw(q) -> float:
    """Yaw (rad, (-pi, pi]) of a quaternion with fields ``x, y, z, w`` (roll and pitch
    ignored), e.g. a geometry_msgs/Quaternion.
    """
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
