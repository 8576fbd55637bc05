"""Message <-> numpy conversions shared by the LSVLS nodes.

Time in the core is float seconds; quaternions are (x, y, z, w); twists in
``nav_msgs/Odometry`` are in the child frame, as its definition requires.
"""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point32, PolygonStamped, PoseWithCovarianceStamped, Quaternion
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import CameraInfo, PointCloud2, PointField

from lsvls_core.camera import PinholeCamera
from lsvls_core.markers import quaternion_to_yaw
from lsvls_core.stamps import stamp_to_seconds


def seconds_to_stamp(seconds: float) -> Time:
    """Float seconds -> builtin_interfaces/Time (nanosecond resolution)."""
    nanos = int(round(seconds * 1e9))
    return Time(sec=nanos // 1_000_000_000, nanosec=nanos % 1_000_000_000)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about z by ``yaw`` radians."""
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


# ---------------------------------------------------------------- blobs
def blobs_to_polygon(stamp_s: float, frame_id: str, blobs: np.ndarray) -> PolygonStamped:
    """(K, 3) rows (u px, v px, size) -> PolygonStamped (x=u, y=v, z=size)."""
    msg = PolygonStamped()
    msg.header.stamp = seconds_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.polygon.points = [Point32(x=float(u), y=float(v), z=float(s)) for u, v, s in blobs]
    return msg


def polygon_to_blobs(msg: PolygonStamped) -> tuple[float, str, np.ndarray]:
    """PolygonStamped -> (stamp s, frame_id, (K, 3) float64 rows u, v, size)."""
    blobs = np.array([[p.x, p.y, p.z] for p in msg.polygon.points], dtype=float)
    return stamp_to_seconds(msg.header.stamp), msg.header.frame_id, blobs.reshape(-1, 3)


# ---------------------------------------------------------------- camera info
def camera_info_from_camera(camera: PinholeCamera, stamp_s: float = 0.0) -> CameraInfo:
    """CameraInfo with K, identity R, and P = K [R|t] mapping *world* points to pixels.

    Note: ROS's P normally maps points of the (rectified) optical frame; here,
    as the LSVLS contract states, P includes the extrinsics, so a consumer can
    triangulate in the world frame straight from the message.
    """
    msg = CameraInfo()
    msg.header.stamp = seconds_to_stamp(stamp_s)
    msg.header.frame_id = camera.optical_frame
    msg.width = camera.width
    msg.height = camera.height
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    msg.k = [float(v) for v in camera.intrinsic_matrix.ravel()]
    msg.r = [float(v) for v in np.eye(3).ravel()]
    msg.p = [float(v) for v in camera.projection_matrix.ravel()]
    return msg


# ---------------------------------------------------------------- PointCloud2 (FLOAT64 fields)
def make_cloud(stamp_s: float, frame_id: str, names: tuple[str, ...],
               values: np.ndarray) -> PointCloud2:
    """PointCloud2 of (N, F) float64 ``values`` with FLOAT64 fields ``names`` (dense, 1 row)."""
    values = np.ascontiguousarray(values, dtype='<f8').reshape(-1, len(names))
    msg = PointCloud2()
    msg.header.stamp = seconds_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.height = 1
    msg.width = values.shape[0]
    msg.fields = [PointField(name=n, offset=8 * k, datatype=PointField.FLOAT64, count=1)
                  for k, n in enumerate(names)]
    msg.is_bigendian = False
    msg.point_step = 8 * len(names)
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = bool(np.isfinite(values).all())
    msg.data = values.tobytes()
    return msg


def read_cloud(msg: PointCloud2, required: tuple[str, ...],
               optional: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """FLOAT64 fields of a PointCloud2 as {name: (N,) float64}; ValueError if malformed."""
    fields = {f.name: f for f in msg.fields}
    for name in required:
        if name not in fields:
            raise ValueError(f'PointCloud2 lacks field {name!r}')
    n = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    data = bytes(msg.data)
    if n and (step <= 0 or len(data) < n * step):
        raise ValueError(f'PointCloud2 data has {len(data)} bytes, needs {n} x {step}')
    out: dict[str, np.ndarray] = {}
    order = '>' if msg.is_bigendian else '<'
    for name in required + tuple(o for o in optional if o in fields):
        f = fields[name]
        if f.datatype != PointField.FLOAT64 or f.offset + 8 > step:
            raise ValueError(f'PointCloud2 field {name!r} is not a FLOAT64 inside the point')
        if n == 0:
            out[name] = np.zeros(0)
            continue
        out[name] = np.ndarray((n,), dtype=f'{order}f8', buffer=data, offset=f.offset,
                               strides=(step,)).astype(float)
    return out


# ---------------------------------------------------------------- /winder/markers (the contract)
#: Fields of /winder/markers, one point per marker in the order p1, p2, p3.
MARKER_FIELDS = ('x', 'y', 'z', 'cov_xx', 'cov_xy', 'cov_xz', 'cov_yy', 'cov_yz', 'cov_zz',
                 'camera_count')
def markers_to_cloud(stamp_s: float, markers: np.ndarray, covariances: np.ndarray,
                     camera_counts: np.ndarray, frame_id: str = 'map') -> PointCloud2:
    """(3, 3) markers p1, p2, p3, (3, 3, 3) covariances (m^2), (3,) camera counts."""
    cov = np.asarray(covariances, dtype=float)
    values = np.column_stack([np.asarray(markers, dtype=float), cov[:, 0, 0], cov[:, 0, 1],
                              cov[:, 0, 2], cov[:, 1, 1], cov[:, 1, 2], cov[:, 2, 2],
                              np.asarray(camera_counts, dtype=float)])
    return make_cloud(stamp_s, frame_id, MARKER_FIELDS, values)


def cloud_to_markers(msg: PointCloud2) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """/winder/markers -> (stamp s, (3, 3) markers, (3, 3, 3) covariances, (3,) int counts).

    ``camera_count`` may be absent (counts 0). A malformed cloud raises ValueError.
    """
    cols = read_cloud(msg, MARKER_FIELDS[:9], ('camera_count',))
    if cols['x'].size != 3:
        raise ValueError(f'/winder/markers must hold 3 points, got {cols["x"].size}')
    markers = np.column_stack([cols['x'], cols['y'], cols['z']])
    cov = np.zeros((3, 3, 3))
    for (a, b), name in {(0, 0): 'cov_xx', (0, 1): 'cov_xy', (0, 2): 'cov_xz',
                         (1, 1): 'cov_yy', (1, 2): 'cov_yz', (2, 2): 'cov_zz'}.items():
        cov[:, a, b] = cov[:, b, a] = cols[name]
    counts = cols.get('camera_count', np.zeros(3))
    return stamp_to_seconds(msg.header.stamp), markers, cov, counts.astype(int)


# ---------------------------------------------------------------- poses
#: Rows/columns of (x, y, z, yaw) inside a ROS 6x6 pose covariance (x y z roll pitch yaw).
POSE_COVARIANCE_INDEX = (0, 1, 2, 5)


def embed_pose_covariance(cov4: np.ndarray, unobserved_variance: float) -> np.ndarray:
    """(4, 4) covariance over (x, y, z, yaw) -> ROS (6, 6).

    Roll and pitch (not estimated for the planar winder) get ``unobserved_variance``.
    """
    out = np.zeros((6, 6))
    out[np.ix_(POSE_COVARIANCE_INDEX, POSE_COVARIANCE_INDEX)] = cov4
    out[3, 3] = out[4, 4] = unobserved_variance
    return out


def pose_with_covariance(stamp_s: float, frame_id: str, pose: np.ndarray, cov4: np.ndarray,
                         unobserved_variance: float) -> PoseWithCovarianceStamped:
    """Planar pose (x, y, z m, yaw rad) with (4, 4) covariance -> PoseWithCovarianceStamped."""
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = seconds_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.pose.pose.position.x = float(pose[0])
    msg.pose.pose.position.y = float(pose[1])
    msg.pose.pose.position.z = float(pose[2])
    msg.pose.pose.orientation = yaw_to_quaternion(float(pose[3]))
    msg.pose.covariance = [float(v) for v in
                           embed_pose_covariance(cov4, unobserved_variance).ravel()]
    return msg


def pose_from_pose_with_covariance(msg: PoseWithCovarianceStamped
                                   ) -> tuple[float, np.ndarray, np.ndarray]:
    """PoseWithCovarianceStamped -> (stamp s, (4,) x, y, z, yaw, (4, 4) covariance)."""
    p = msg.pose.pose.position
    pose = np.array([p.x, p.y, p.z, quaternion_to_yaw(msg.pose.pose.orientation)])
    idx = POSE_COVARIANCE_INDEX
    return (stamp_to_seconds(msg.header.stamp), pose,
            pose_covariance_6x6(msg)[np.ix_(idx, idx)])


# ---------------------------------------------------------------- odometry
def odometry_from_state(stamp_s: float, frame_id: str, child_frame_id: str, *, x: float,
                        y: float, z: float, yaw: float, vx: float, vy: float, vz: float,
                        yaw_rate: float, pose_covariance: np.ndarray | None = None,
                        twist_covariance: np.ndarray | None = None) -> Odometry:
    """Odometry from a world-frame state.

    (vx, vy, vz) are world-frame velocities (m/s); they are rotated into the child
    frame for ``twist``. Covariances are 6x6 over (x, y, z, roll, pitch, yaw) /
    (vx, vy, vz, wx, wy, wz), the twist one in the child frame already.
    """
    msg = Odometry()
    msg.header.stamp = seconds_to_stamp(stamp_s)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(x)
    msg.pose.pose.position.y = float(y)
    msg.pose.pose.position.z = float(z)
    msg.pose.pose.orientation = yaw_to_quaternion(yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    msg.twist.twist.linear.x = float(c * vx + s * vy)
    msg.twist.twist.linear.y = float(-s * vx + c * vy)
    msg.twist.twist.linear.z = float(vz)
    msg.twist.twist.angular.z = float(yaw_rate)
    if pose_covariance is not None:
        msg.pose.covariance = [float(v) for v in np.asarray(pose_covariance).ravel()]
    if twist_covariance is not None:
        msg.twist.covariance = [float(v) for v in np.asarray(twist_covariance).ravel()]
    return msg


def state_from_odometry(msg: Odometry) -> dict[str, float]:
    """Odometry -> dict t, x, y, z, yaw, vx, vy, vz (world frame), yaw_rate, v_forward."""
    yaw = quaternion_to_yaw(msg.pose.pose.orientation)
    c, s = math.cos(yaw), math.sin(yaw)
    bx, by = msg.twist.twist.linear.x, msg.twist.twist.linear.y
    return {'t': stamp_to_seconds(msg.header.stamp),
            'x': msg.pose.pose.position.x, 'y': msg.pose.pose.position.y,
            'z': msg.pose.pose.position.z, 'yaw': yaw,
            'vx': c * bx - s * by, 'vy': s * bx + c * by, 'vz': msg.twist.twist.linear.z,
            'yaw_rate': msg.twist.twist.angular.z, 'v_forward': bx}


def pose_covariance_6x6(msg: Odometry | PoseWithCovarianceStamped) -> np.ndarray:
    """The pose covariance of an Odometry (or PoseWithCovarianceStamped) as a (6, 6) array."""
    return np.array(msg.pose.covariance, dtype=float).reshape(6, 6)
