"""Messages <-> numpy for the EKF node (no rclpy node code; message types only).

* ``/winder/markers`` (sensor_msgs/PointCloud2, docs/topics.md): exactly 3 points
  p1, p2, p3, FLOAT64 fields x y z cov_xx cov_xy cov_xz cov_yy cov_yz cov_zz
  camera_count, world frame ``map``.
* ``/winder/pose_measured`` (geometry_msgs/PoseWithCovarianceStamped): x, y, z,
  yaw; 6x6 covariance over (x, y, z, roll, pitch, yaw).
* ``/winder/odom`` (nav_msgs/Odometry): built from the filter state (n,) and
  covariance (n, n), n = 16 or 20 (bias states, unused here: the first 8 states are
  read); twist and its covariance in the child frame.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import PointCloud2

from ekf_tracker.odometry import pose_covariance, twist_and_covariance
from lsvls_ros.conversions import (
    cloud_to_markers,
    markers_to_cloud,
    odometry_from_state,
    pose_from_pose_with_covariance,
    pose_with_covariance,
)


class MessageError(ValueError):
    """A message does not follow the topic contract."""


def markers_from_cloud(msg: PointCloud2) -> tuple[float, np.ndarray, np.ndarray]:
    """PointCloud2 -> (stamp s, markers (3, 3) m, covs (3, 3, 3) m^2). Raises MessageError."""
    try:
        stamp, markers, covs, _ = cloud_to_markers(msg)
    except ValueError as exc:
        raise MessageError(str(exc)) from exc
    return stamp, markers, covs


def cloud_from_markers(stamp_s: float, markers: np.ndarray, covs: np.ndarray,
                       camera_count: int = 2, frame_id: str = 'map') -> PointCloud2:
    """(3, 3) markers and (3, 3, 3) covariances -> the triangulator's PointCloud2 (for tests)."""
    return markers_to_cloud(stamp_s, markers, covs, np.full(3, camera_count), frame_id)


def pose_from_msg(msg: PoseWithCovarianceStamped) -> tuple[float, np.ndarray, np.ndarray]:
    """PoseWithCovarianceStamped -> (stamp s, pose (4,) x y z yaw, cov (4, 4))."""
    return pose_from_pose_with_covariance(msg)


def pose_msg_from_state(stamp_s: float, frame_id: str, mean: np.ndarray, cov: np.ndarray,
                        unobserved_variance: float) -> PoseWithCovarianceStamped:
    """Pose part of a state (n,) / covariance (n, n) -> PoseWithCovarianceStamped."""
    return pose_with_covariance(stamp_s, frame_id, mean[:4], cov[:4, :4], unobserved_variance)


def odometry_from_filter(stamp_s: float, frame_id: str, child_frame_id: str,
                         mean: np.ndarray, cov: np.ndarray,
                         unobserved_variance: float = 1e6) -> Odometry:
    """nav_msgs/Odometry of the filter state (n,) / covariance (n, n) at ``stamp_s``.

    Pose in ``frame_id`` (yaw = theta, wrapped by the quaternion), twist in
    ``child_frame_id``, both covariances filled.
    """
    _, tcov = twist_and_covariance(mean, cov, unobserved_variance)
    return odometry_from_state(
        stamp_s, frame_id, child_frame_id, x=mean[0], y=mean[1], z=mean[2], yaw=mean[3],
        vx=mean[4], vy=mean[5], vz=mean[6], yaw_rate=mean[7],
        pose_covariance=pose_covariance(cov, unobserved_variance), twist_covariance=tcov)
