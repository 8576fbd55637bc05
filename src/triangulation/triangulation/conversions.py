"""Message <-> numpy conversions of the triangulation package (docs/topics.md).

* ``/ir_frames`` (sensor_msgs/PointCloud2): one point per blob, FLOAT64 fields
  ``camera_id u v size`` and, from LSVLS frame_sync, ``sigma_scale`` (the
  blob's pixel noise relative to one raw frame's, see
  ``triangulation.sync.CameraObservation``; readers treat it as optional).
* ``/winder/markers`` (sensor_msgs/PointCloud2): exactly 3 points p1, p2, p3,
  FLOAT64 fields ``x y z cov_xx cov_xy cov_xz cov_yy cov_yz cov_zz camera_count``.
* ``/winder/pose_measured`` (geometry_msgs/PoseWithCovarianceStamped): x, y, z
  of P, yaw; 6x6 covariance over (x, y, z, roll, pitch, yaw), roll and pitch
  unobserved (variance ``roll_pitch_variance``).

Malformed messages raise ``ValueError`` with the reason.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseWithCovarianceStamped
import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

from lsvls_ros.conversions import (
    POSE_COVARIANCE_INDEX,
    pose_from_pose_with_covariance,
    pose_with_covariance,
    seconds_to_stamp,
    stamp_to_seconds,
)
from triangulation.sync import FrameSet

IR_FIELDS = ('camera_id', 'u', 'v', 'size', 'sigma_scale')
IR_REQUIRED = ('camera_id', 'u', 'v', 'size')
MARKER_FIELDS = ('x', 'y', 'z', 'cov_xx', 'cov_xy', 'cov_xz', 'cov_yy', 'cov_yz', 'cov_zz',
                 'camera_count')
#: (x, y, z, yaw) -> indices in the 6x6 (x, y, z, roll, pitch, yaw) covariance
POSE_INDEX = POSE_COVARIANCE_INDEX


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


# ---------------------------------------------------------------- /ir_frames
def frame_set_to_cloud(frame_set: FrameSet, frame_id: str = 'map') -> PointCloud2:
    """One synchronised set -> PointCloud2 (one point per blob), stamp = set epoch."""
    rows = []
    for obs in frame_set.observations:
        k = obs.blobs.shape[0]
        if k == 0:
            continue
        rows.append(np.column_stack([np.full(k, float(obs.camera_id)), obs.blobs[:, :3],
                                     obs.scales()]))
    values = np.concatenate(rows) if rows else np.zeros((0, len(IR_FIELDS)))
    return make_cloud(frame_set.epoch, frame_id, IR_FIELDS, values)


def cloud_to_observations(msg: PointCloud2
                          ) -> tuple[float, list[tuple[int, np.ndarray, np.ndarray]]]:
    """PointCloud2 of /ir_frames -> (epoch s, [(camera_id, (K, 3) blobs, (K,) sigma_scale)]).

    Cameras keep their order of first appearance. A non-integer or non-finite
    camera_id raises ValueError.
    """
    cols = read_cloud(msg, IR_REQUIRED, ('sigma_scale',))
    ids = cols['camera_id']
    if ids.size and not (np.isfinite(ids).all() and (ids == np.round(ids)).all()):
        raise ValueError('camera_id values must be integers')
    blobs = np.column_stack([cols['u'], cols['v'], cols['size']])
    scale = cols.get('sigma_scale', np.ones(ids.size))
    out = []
    for cid in dict.fromkeys(ids.astype(int).tolist()):
        sel = ids == cid
        out.append((int(cid), blobs[sel], scale[sel]))
    return stamp_to_seconds(msg.header.stamp), out


# ---------------------------------------------------------------- /winder/markers
def markers_to_cloud(stamp_s: float, markers: np.ndarray, covariances: np.ndarray,
                     camera_counts: np.ndarray, frame_id: str = 'map') -> PointCloud2:
    """(3, 3) markers p1, p2, p3, (3, 3, 3) covariances (m^2), (3,) camera counts."""
    cov = np.asarray(covariances, dtype=float)
    values = np.column_stack([np.asarray(markers, dtype=float), cov[:, 0, 0], cov[:, 0, 1],
                              cov[:, 0, 2], cov[:, 1, 1], cov[:, 1, 2], cov[:, 2, 2],
                              np.asarray(camera_counts, dtype=float)])
    return make_cloud(stamp_s, frame_id, MARKER_FIELDS, values)


def cloud_to_markers(msg: PointCloud2) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """/winder/markers -> (stamp s, (3, 3) markers, (3, 3, 3) covariances, (3,) int counts)."""
    cols = read_cloud(msg, MARKER_FIELDS)
    if cols['x'].size != 3:
        raise ValueError(f'/winder/markers must hold 3 points, got {cols["x"].size}')
    markers = np.column_stack([cols['x'], cols['y'], cols['z']])
    cov = np.zeros((3, 3, 3))
    for (a, b), name in {(0, 0): 'cov_xx', (0, 1): 'cov_xy', (0, 2): 'cov_xz',
                         (1, 1): 'cov_yy', (1, 2): 'cov_yz', (2, 2): 'cov_zz'}.items():
        cov[:, a, b] = cov[:, b, a] = cols[name]
    return (stamp_to_seconds(msg.header.stamp), markers, cov,
            cols['camera_count'].astype(int))


# ---------------------------------------------------------------- /winder/pose_measured
def pose_to_msg(stamp_s: float, pose: np.ndarray, covariance: np.ndarray,
                frame_id: str = 'map', roll_pitch_variance: float = 1e6
                ) -> PoseWithCovarianceStamped:
    """Pose (x, y, z, yaw) with (4, 4) covariance -> PoseWithCovarianceStamped."""
    return pose_with_covariance(stamp_s, frame_id, pose, covariance, roll_pitch_variance)


def msg_to_pose(msg: PoseWithCovarianceStamped) -> tuple[float, np.ndarray, np.ndarray]:
    """PoseWithCovarianceStamped -> (stamp s, (4,) x, y, z, yaw, (4, 4) covariance)."""
    return pose_from_pose_with_covariance(msg)
