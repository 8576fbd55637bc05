"""triangulator: markers and pose of the winder from synchronised frame sets.

Subscribes ``/ir_frames`` (RELIABLE), publishes ``/winder/markers`` (PointCloud2 p1, p2,
p3 with covariances) and, while it has a subscriber, ``/winder/pose_measured``
(PoseWithCovarianceStamped), both RELIABLE, and counts, residuals, each camera's
estimated pixel noise and rejections on ``/diagnostics``. The work is done by
``triangulation.triangulate.Triangulator``.
A set that gives no pose (a marker seen by fewer than two cameras, geometry
not matched, reprojection gate) publishes nothing and is counted.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import PoseWithCovarianceStamped
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from lsvls_core.params import config_from_values
from lsvls_ros.diagnostics import DiagnosticsReporter, OK, ThrottledWarnings, WARN
from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.qos import RELIABLE_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter
from triangulation.conversions import cloud_to_observations, markers_to_cloud, pose_to_msg
from triangulation.params import TRIANGULATOR_SPECS
from triangulation.triangulate import Triangulator, TriangulatorConfig

NODE_NAME = 'triangulator'



class TriangulatorNode(Node):
    """Thin ROS wrapper of ``Triangulator``."""

    def __init__(self, **kwargs) -> None:
        """``kwargs`` go to rclpy's Node (context, parameter_overrides, ...)."""
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, TRIANGULATOR_SPECS)
        try:
            config = config_from_values(TriangulatorConfig, p)
        except ValueError as exc:
            raise ParameterError(f'node {NODE_NAME!r}: {exc}') from exc
        self.site = load_rig_parameter(p['rig_file'])
        self.frame_id = p['frame_id']
        self.rp_var = p['roll_pitch_variance_rad2']
        self.warn_throttle = p['warn_throttle_s']
        self.tri = Triangulator(self.site, config)
        self.diag = DiagnosticsReporter(self, 'triangulation')
        self._warnings = ThrottledWarnings(self)
        self.diag.counters = self.tri.counters
        self._rejected_reported = 0
        self._residuals: dict[int, float] = {}
        self.pose_pub = self.create_publisher(PoseWithCovarianceStamped,
                                              '/winder/pose_measured', RELIABLE_QOS)
        self.markers_pub = self.create_publisher(PointCloud2, '/winder/markers', RELIABLE_QOS)
        self.sub = self.create_subscription(PointCloud2, '/ir_frames', self.on_frames,
                                            RELIABLE_QOS)
        self._values_timer = self.create_timer(1.0, self.update_values)

    def _drop(self, reason: str) -> None:
        self.tri.counters[reason] += 1
        self._warnings.warn('drop', lambda: f'dropped /ir_frames set: {reason}',
                            self.warn_throttle)

    def on_frames(self, msg: PointCloud2) -> None:
        """One frame set: triangulate and publish, or count why not."""
        try:
            stamp, observations = cloud_to_observations(msg)
        except ValueError as exc:
            self._drop('malformed_set')
            self.get_logger().debug(str(exc))
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        self.diag.lag(now - stamp)
        reason = self.tri.check_stamp(stamp, now)
        if reason:
            self._warnings.warn('drop', lambda: f'dropped /ir_frames set: {reason}',
                                self.warn_throttle)
            return None
        result = self.tri.solve_observations(stamp, observations)
        if result is None:
            self._warnings.warn('no_pose', lambda: f'no pose from set at {stamp:.3f}: '
                                f'{self.tri.last_reason}', self.warn_throttle)
            return None
        if not (np.isfinite(result.pose).all() and np.isfinite(result.pose_covariance).all()):
            return self._drop('non_finite_result')
        if self.pose_pub.get_subscription_count():  # optional output: only when read
            self.pose_pub.publish(pose_to_msg(stamp, result.pose, result.pose_covariance,
                                              self.frame_id, self.rp_var))
        self.markers_pub.publish(markers_to_cloud(stamp, result.markers,
                                                  result.marker_covariances,
                                                  result.camera_counts, self.frame_id))
        for cid, r in result.residuals.items():
            old = self._residuals.get(cid, r)
            self._residuals[cid] = old + 0.05 * (r - old)
        return None

    def update_values(self) -> None:
        """Refresh diagnostic values: residuals, estimated pixel noise and stamp offsets per
        camera, last rejection.
        """
        d = self.diag
        for cid, r in sorted(self._residuals.items()):
            d.set_value(f'camera_{cid:02d}_residual_px', r)
        for cid, sigma in sorted(self.tri.noise_estimates().items()):
            d.set_value(f'camera_{cid:02d}_pixel_noise_px', round(sigma, 3))
        for cid, offset in sorted(self.tri.offset_estimates().items()):
            d.set_value(f'camera_{cid:02d}_time_offset_ms', round(offset * 1e3, 3))
        if self.tri.last_reason:
            d.set_value('last_rejection', self.tri.last_reason)
        rejected = sum(v for k, v in self.tri.counters.items()
                       if k.startswith('rejected_') or k in ('malformed_set', 'future_stamp',
                                                             'stale_stamp',
                                                             'non_monotonic_stamp'))
        fresh = rejected - self._rejected_reported
        self._rejected_reported = rejected
        if fresh:
            d.set_status(WARN, f'{fresh} sets gave no pose in the last period')
        else:
            d.set_status(OK, 'ok')


def main(argv: list[str] | None = None) -> int:
    """Entry point (ros2 run triangulation triangulator)."""
    return run_node(TriangulatorNode, executable=NODE_NAME, specs=TRIANGULATOR_SPECS, argv=argv,
                    summary='Triangulates the winder markers p1, p2, p3 from /ir_frames and '
                            'publishes /winder/pose_measured and /winder/markers.')


if __name__ == '__main__':
    sys.exit(main())
