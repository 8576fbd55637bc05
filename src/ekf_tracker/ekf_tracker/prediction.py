"""Look-ahead from a published odometry, for consumers such as the camera scheduler (ROS-free).

``/winder/odom`` carries pose, forward speed and yaw rate, not the filter's
acceleration and jerk. On the winder's circle a constant speed and yaw rate is
exact, so extrapolating the odometry along a circular arc (unicycle model) gives
the look-ahead pose with no model error on the route. ``/winder/pose_predicted``
(published by the node when ``lookahead_s`` > 0) gives the full constant-jerk
prediction instead.
"""

from __future__ import annotations

import math


def extrapolate_unicycle(x: float, y: float, yaw: float, v_forward: float, yaw_rate: float,
                         dt: float) -> tuple[float, float, float]:
    """Pose (x m, y m, yaw rad) after ``dt`` s at constant forward speed (m/s) and yaw rate.

    World frame; ``v_forward`` is ``twist.linear.x`` of the Odometry (child frame),
    ``yaw_rate`` its ``twist.angular.z``. Exact arc for yaw_rate != 0, straight
    line (limit) for |yaw_rate dt| < 1e-9.
    """
    dyaw = yaw_rate * dt
    if abs(dyaw) < 1e-9:
        return x + v_forward * dt * math.cos(yaw), y + v_forward * dt * math.sin(yaw), yaw
    radius = v_forward / yaw_rate
    return (x + radius * (math.sin(yaw + dyaw) - math.sin(yaw)),
            y - radius * (math.cos(yaw + dyaw) - math.cos(yaw)), yaw + dyaw)
