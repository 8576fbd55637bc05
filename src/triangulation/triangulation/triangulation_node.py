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

from lsvls_ros.diagnostics import DiagnosticsReporter, OK, ThrottledWarnings, WARN
from lsvls_ros.params import declare_parameters, ParameterError, ParamSpec
from lsvls_ros.qos import RELIABLE_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter
from triangulation.conversions import cloud_to_observations, markers_to_cloud, pose_to_msg
from triangulation.pixel_noise import PixelNoiseConfig, QUANTISATION_SIGMA_PX
from triangulation.time_offsets import DEFAULT_PRIOR_SIGMA_S
from triangulation.triangulate import DEFAULT_PIXEL_SIGMA, Triangulator

NODE_NAME = 'triangulator'

SPECS = (
    ParamSpec('rig_file', '', "site file (params/rig.yaml format); '' = the default rig",
              read_only=True),
    ParamSpec('pixel_sigma', round(DEFAULT_PIXEL_SIGMA, 4), 'one-sigma noise of a blob centre '
              'in one raw frame (0.5 px Gaussian + integer rounding)', 'px', 1e-3, 100.0),
    ParamSpec('epipolar_gate_px', 4.0, 'largest symmetric epipolar distance of a candidate '
              'blob pair', 'px', 0.01, 1000.0),
    ParamSpec('reprojection_gate_px', 4.0, 'largest reprojection error of a view of a marker',
              'px', 0.01, 1000.0),
    ParamSpec('geometry_tolerance_m', 0.03, 'largest mismatch of a marker distance to the '
              'layout', 'm', 1e-4, 1.0),
    ParamSpec('z_min', -1.0, 'lowest world z of a marker', 'm'),
    ParamSpec('z_max', 3.0, 'highest world z of a marker', 'm'),
    ParamSpec('max_blobs', 4, 'a camera with more blobs in a set is ignored for that set', '-',
              1, 64),
    ParamSpec('refine_iterations', 1, 'Gauss-Newton iterations after the DLT', '-', 0, 50),
    ParamSpec('track_gate_px', 8.0, 'take correspondences from the previous set when every '
              'blob is this close to its predicted marker (0 = always search)', 'px', 0.0,
              100.0),
    ParamSpec('track_max_gap', 0.05, 'longest time between two sets for tracking', 's', 0.0,
              10.0),
    ParamSpec('time_offset_prior_s', DEFAULT_PRIOR_SIGMA_S, 'prior sigma of the online '
              "estimate of each camera's constant stamp offset (triangulation.time_offsets); "
              '0 = off', 's', 0.0, 1.0, read_only=True),
    ParamSpec('noise_adaptation_rate', PixelNoiseConfig.rate, "step of each camera's log "
              'pixel-noise variance per marker sample of the online estimate from the '
              'reprojection residuals (triangulation.pixel_noise); 0 = pixel_sigma for every '
              'camera', '-', 0.0, 1.0, read_only=True),
    ParamSpec('noise_floor_px', round(QUANTISATION_SIGMA_PX, 4), 'smallest estimated pixel '
              'noise (default: integer rounding, 1/sqrt(12))', 'px', 1e-3, 100.0,
              read_only=True),
    ParamSpec('noise_ceiling_px', PixelNoiseConfig.ceiling_px, 'largest estimated pixel noise',
              'px', 1e-3, 100.0, read_only=True),
    ParamSpec('roll_pitch_variance', 1e6, 'variance written for the unobserved roll and pitch',
              'rad^2', 0.0, 1e12),
    ParamSpec('max_future', 0.5, 'sets stamped further ahead of the node clock are dropped',
              's', 0.0, 100.0),
    ParamSpec('max_age', 2.0, 'sets stamped longer ago than this are dropped', 's', 0.0, 1e6),
    ParamSpec('frame_id', 'map', 'world frame of the outputs'),
    ParamSpec('warn_throttle', 5.0, 'least interval between two warnings about rejected sets',
              's', 0.0, 3600.0),
)


class TriangulatorNode(Node):
    """Thin ROS wrapper of ``Triangulator``."""

    def __init__(self, **kwargs) -> None:
        """``kwargs`` go to rclpy's Node (context, parameter_overrides, ...)."""
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, SPECS)
        if not p['z_min'] < p['z_max']:
            raise ParameterError(f'node {NODE_NAME!r}: z_min must be below z_max')
        self.site = load_rig_parameter(p['rig_file'])
        self.frame_id = p['frame_id']
        self.rp_var = p['roll_pitch_variance']
        self.max_future = p['max_future']
        self.max_age = p['max_age']
        self.warn_throttle = p['warn_throttle']
        self.tri = Triangulator(self.site, p['pixel_sigma'],
                                epipolar_gate_px=p['epipolar_gate_px'],
                                reprojection_gate_px=p['reprojection_gate_px'],
                                geometry_tolerance_m=p['geometry_tolerance_m'],
                                z_range=(p['z_min'], p['z_max']), max_blobs=p['max_blobs'],
                                refine_iterations=p['refine_iterations'],
                                track_gate_px=p['track_gate_px'],
                                time_offset_prior_s=p['time_offset_prior_s'],
                                track_max_gap=p['track_max_gap'],
                                pixel_noise=PixelNoiseConfig(
                                    rate=p['noise_adaptation_rate'],
                                    floor_px=p['noise_floor_px'],
                                    ceiling_px=p['noise_ceiling_px']))
        self.diag = DiagnosticsReporter(self, 'triangulation')
        self._warnings = ThrottledWarnings(self)
        self.diag.counters = self.tri.counters
        self._last_stamp = -float('inf')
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
        if stamp > now + self.max_future:
            return self._drop('future_stamp')
        if stamp < now - self.max_age:
            return self._drop('stale_stamp')
        if stamp <= self._last_stamp:
            return self._drop('non_monotonic_stamp')
        self._last_stamp = stamp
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
    return run_node(TriangulatorNode, executable=NODE_NAME, specs=SPECS, argv=argv,
                    summary='Triangulates the winder markers p1, p2, p3 from /ir_frames and '
                            'publishes /winder/pose_measured and /winder/markers.')


if __name__ == '__main__':
    sys.exit(main())
