"""What /winder/odom carries, as numbers (ROS-free).

``odometry_vector`` is the published odometry of a filter state as one flat vector and
``odometry_vector_from_msg`` reads the same vector back from an Odometry message (a ROS
message or a rosbags-decoded one: duck-typed), so a replay can compare what it computes
with what was published, field by field. Frames: pose in the world frame (``map``), twist
in the winder's frame (``winder_base``), REP 103 units (m, rad, m/s, rad/s).
"""

from __future__ import annotations

import math

import numpy as np

#: Rows and columns of (x, y, z, yaw) in a ROS 6 x 6 pose covariance (x y z roll pitch yaw).
POSE_COVARIANCE_INDEX = [0, 1, 2, 5]
#: Layout of ``odometry_vector``'s values: x y z m, quaternion z w, child-frame twist
#: vx vy vz m/s, wz rad/s, then the 36 pose and the 36 twist covariance entries.
ODOMETRY_VECTOR_SIZE = 9 + 36 + 36


def pose_covariance(cov: np.ndarray, unobserved_variance: float) -> np.ndarray:
    """(6, 6) ROS pose covariance (x y z roll pitch yaw) from the state covariance (n, n).

    Roll and pitch are not estimated (planar winder): variance ``unobserved_variance``.
    """
    out = np.zeros((6, 6))
    out[np.ix_(POSE_COVARIANCE_INDEX, POSE_COVARIANCE_INDEX)] = np.asarray(cov)[:4, :4]
    out[3, 3] = out[4, 4] = unobserved_variance
    return out


def twist_and_covariance(mean: np.ndarray, cov: np.ndarray, unobserved_variance: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Child-frame twist (6,) and its (6, 6) covariance from the state (n,) / cov (n, n).

    twist = (R(theta)^T (vx, vy), vz, 0, 0, omega); the covariance is J P J^T with J
    the Jacobian of that map w.r.t. theta, vx, vy, vz and omega (the rotation
    uncertainty enters through theta). wx, wy: ``unobserved_variance``.
    """
    th, vx, vy = float(mean[3]), float(mean[4]), float(mean[5])
    c, s = math.cos(th), math.sin(th)
    bx, by = c * vx + s * vy, -s * vx + c * vy
    twist = np.array([bx, by, float(mean[6]), 0.0, 0.0, float(mean[7])])
    jac = np.zeros((6, cov.shape[0]))
    jac[0, 3], jac[0, 4], jac[0, 5] = by, c, s
    jac[1, 3], jac[1, 4], jac[1, 5] = -bx, -s, c
    jac[2, 6] = 1.0
    jac[5, 7] = 1.0
    tcov = jac @ cov @ jac.T
    tcov[3, 3] = tcov[4, 4] = unobserved_variance
    return twist, 0.5 * (tcov + tcov.T)


def stamp_ns(seconds: float) -> int:
    """The header stamp (integer ns) a message stamped ``seconds`` carries."""
    return int(round(seconds * 1e9))


def odometry_vector(stamp_s: float, mean: np.ndarray, cov: np.ndarray,
                    unobserved_variance: float) -> tuple[int, np.ndarray]:
    """(stamp ns, values) of the /winder/odom message the node publishes for this state."""
    twist, tcov = twist_and_covariance(mean, cov, unobserved_variance)
    yaw = float(mean[3])
    head = [float(mean[0]), float(mean[1]), float(mean[2]), math.sin(0.5 * yaw),
            math.cos(0.5 * yaw), twist[0], twist[1], twist[2], twist[5]]
    return stamp_ns(stamp_s), np.concatenate(
        [head, pose_covariance(cov, unobserved_variance).ravel(), tcov.ravel()])


def odometry_vector_from_msg(msg) -> tuple[int, np.ndarray]:
    """``odometry_vector`` of a received or recorded nav_msgs/Odometry."""
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    head = [p.x, p.y, p.z, q.z, q.w, lin.x, lin.y, lin.z, ang.z]
    return stamp, np.concatenate([head, np.asarray(msg.pose.covariance, dtype=float),
                                  np.asarray(msg.twist.covariance, dtype=float)])
