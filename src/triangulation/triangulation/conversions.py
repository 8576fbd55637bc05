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
from sensor_msgs.msg import PointCloud2

from lsvls_ros.conversions import (
    cloud_to_markers,  # noqa: F401 - re-exported: the /winder/markers cloud
    make_cloud,
    MARKER_FIELDS,  # noqa: F401 - re-exported
    markers_to_cloud,  # noqa: F401 - re-exported
    pose_from_pose_with_covariance,
    pose_with_covariance,
    read_cloud,
    stamp_to_seconds,
)
from triangulation.sync import FrameSet

IR_FIELDS = ('camera_id', 'u', 'v', 'size', 'sigma_scale')
IR_REQUIRED = ('camera_id', 'u', 'v', 'size')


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


# ---------------------------------------------------------------- /winder/pose_measured
def pose_to_msg(stamp_s: float, pose: np.ndarray, covariance: np.ndarray,
                frame_id: str = 'map', roll_pitch_variance: float = 1e6
                ) -> PoseWithCovarianceStamped:
    """Pose (x, y, z, yaw) with (4, 4) covariance -> PoseWithCovarianceStamped."""
    return pose_with_covariance(stamp_s, frame_id, pose, covariance, roll_pitch_variance)


def msg_to_pose(msg: PoseWithCovarianceStamped) -> tuple[float, np.ndarray, np.ndarray]:
    """PoseWithCovarianceStamped -> (stamp s, (4,) x, y, z, yaw, (4, 4) covariance)."""
    return pose_from_pose_with_covariance(msg)
