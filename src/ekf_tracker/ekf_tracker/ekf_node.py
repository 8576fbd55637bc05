"""ekf_tracker node: fuses /winder/markers, /winder/pose_measured or the camera frames.

Publishes /winder/odom. Thin wrapper of ``ekf_tracker.filter.WinderEkf``: declares
parameters, converts messages (with ``measurement_mode: pixels``, each camera's
/camera_NN/blobs through ``ekf_tracker.pixel_front.PixelFront``), and publishes the
state predicted to the current time as nav_msgs/Odometry (frame ``map``, child
``winder_base``, twist in the child frame): right after every accepted measurement (at
most ``max_publish_rate_hz``), and from the prediction alone while no measurement comes
(every ``1 / prediction_rate_hz``; the timer restarts at each publish, so it fires only
when measurements are short). Optionally, while it has a subscriber, the pose predicted
``lookahead_s`` ahead on /winder/pose_predicted. See docs/ekf_tracker.md.
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import PolygonStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2

from ekf_tracker.conversions import (
    markers_from_cloud,
    MessageError,
    odometry_from_filter,
    pose_from_msg,
    pose_msg_from_state,
)
from ekf_tracker.filter import EkfConfig, PAPER_Q_STEP, PAPER_R_POSE, tuned_snap_density, WinderEkf
from ekf_tracker.model import THETA
from ekf_tracker.pixel_front import PixelFront, PixelFrontConfig, REFUSALS
from ekf_tracker.pixel_update import DEFAULT_PIXEL_SIGMA_PX, PixelConfig
from ekf_tracker.presets import CONFIG_SCALARS, CONFIG_TUPLES, preset_config, PRESET_MODES
from lsvls_ros.conversions import camera_id_from_frame, polygon_to_blobs
from lsvls_ros.diagnostics import DiagnosticsReporter, OK, ThrottledWarnings, WARN
from lsvls_ros.params import declare_parameters, ParameterError, ParamSpec
from lsvls_ros.qos import RELIABLE_QOS, SENSOR_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter

NODE_NAME = 'ekf_tracker'
_TUNED = preset_config('tuned')  # the node's defaults are the tuned preset

SPECS = (
    ParamSpec('rig_file', '', 'site file giving the marker layout; empty = params/rig.yaml',
              read_only=True),
    ParamSpec('measurement_mode', PRESET_MODES['tuned'], 'markers: fuse /winder/markers '
              '(9-vector, nonlinear h); pose: fuse /winder/pose_measured (H = [I4 0]); pixels: '
              "fuse each camera's /camera_NN/blobs on its own (pixel_front; no bias states)",
              choices=('markers', 'pose', 'pixels'), read_only=True),
    ParamSpec('pixel_sigma_px', DEFAULT_PIXEL_SIGMA_PX, 'pixels mode: one-sigma noise of a '
              'blob centre', 'px', 0.01, 100.0, read_only=True),
    ParamSpec('estimate_time_offsets', True, "pixels mode: learn each camera's constant "
              'stamp offset from the pixel innovations', read_only=True),
    ParamSpec('time_base_sigma_s', PixelFrontConfig().common_delay_sigma_s, 'pixels mode: '
              "sigma of the awake cameras' common stamp delay, which no image shows; its "
              'share (velocity x sigma) is added to the published pose covariance', 's', 0.0,
              1.0, read_only=True),
    ParamSpec('prediction_rate_hz', 50.0, 'rate of /winder/odom from the prediction alone '
              'while no measurement comes (each accepted measurement publishes at once)', 'Hz',
              1.0, 1000.0, read_only=True),
    ParamSpec('max_publish_rate_hz', 200.0, 'most /winder/odom messages a second (a '
              'measurement within 1/this of the last message is published 1/this after it)',
              'Hz',
              1.0, 10000.0, read_only=True),
    ParamSpec('frame_id', 'map', 'world frame of the pose', read_only=True),
    ParamSpec('child_frame_id', 'winder_base', 'frame of the twist', read_only=True),
    ParamSpec('lookahead_s', 0.5, 'look-ahead of /winder/pose_predicted; 0 = not published',
              's', 0.0, 10.0, read_only=True),
    ParamSpec('publish_timeout_s', 1.0, 'stop publishing this long after the last accepted '
              'measurement (odometry would be pure extrapolation)', 's', 0.01, 60.0,
              read_only=True),
    ParamSpec('unobserved_variance', 1e6, 'variance written for roll, pitch, wx, wy (not '
              'estimated: planar winder)', 'rad^2, rad^2/s^2', 0.0, 1e12, read_only=True),
    ParamSpec('pose_variance_floor', [0.0, 0.0, 0.0], 'added to the published x, y and yaw '
              'variances (odom, pose_predicted; not to the filter): an error the filter does '
              'not model; 0 with the bias states of the tuned preset (bias_sigma)',
              'm^2, m^2, rad^2', 0.0, 1.0, read_only=True),
    ParamSpec('process_model', 'white_snap', 'white_snap: Q from continuous white snap with '
              'snap_density; per_step: Q = diag(q_per_step) once per prediction (paper)',
              choices=('white_snap', 'per_step'), read_only=True),
    ParamSpec('q_per_step', list(PAPER_Q_STEP), 'diagonal of the per-step Q, order '
              '[x y z th | vx vy vz w | ax .. | jx ..]', 'squared state units', 0.0, 1e6,
              read_only=True),
    ParamSpec('snap_density', list(tuned_snap_density()), 'white-snap spectral densities of '
              'x, y, z and theta', 'm^2/s^7, rad^2/s^7', 0.0, 1e6, read_only=True),
    ParamSpec('use_measurement_covariance', True, 'R = covariance sent with each measurement '
              '(else the fixed r_pose / r_marker)', read_only=True),
    ParamSpec('r_pose', list(PAPER_R_POSE), 'fixed R diagonal of the pose mode (x y z theta)',
              'm^2, rad^2', 0.0, 1.0, read_only=True),
    ParamSpec('r_marker', 0.005 ** 2, 'fixed variance of each marker coordinate (markers '
              'mode)', 'm^2', 1e-12, 1.0, read_only=True),
    ParamSpec('gate_probability', _TUNED.gate_probability, 'chi-square gate probability; 1.0 '
              '= no gating', '-', 0.5, 1.0, read_only=True),
    ParamSpec('measurement_cov_scale', _TUNED.measurement_cov_scale, 'factor on each '
              "measurement's own covariance (use_measurement_covariance)", '-', 1e-3, 1e3,
              read_only=True),
    ParamSpec('max_consecutive_gated', _TUNED.max_consecutive_gated, 'this many gated '
              'measurements in a row re-initialise the filter (a jump)', '-', 1, 100000,
              read_only=True),
    ParamSpec('max_gap_s', _TUNED.max_gap_s, 'a longer gap since the last accepted '
              'measurement re-initialises the filter', 's', 0.01, 3600.0, read_only=True),
    ParamSpec('history_s', _TUNED.history_s, 'late measurements up to this age are applied '
              'at their stamp (roll back and replay)', 's', 0.001, 10.0, read_only=True),
    ParamSpec('backwards_reset_s', _TUNED.backwards_reset_s, 'a stamp this far before the '
              'filter time restarts the filter (clock reset)', 's', 0.001, 3600.0,
              read_only=True),
    ParamSpec('init_max_interval_s', _TUNED.init_max_interval_s, 'the initialising fixes '
              'must lie within this span', 's', 0.001, 60.0, read_only=True),
    ParamSpec('init_fixes', _TUNED.init_fixes, 'fixes of the least-squares fit that starts '
              '(and after a jump restarts) the filter', '-', 2, 1000, read_only=True),
    ParamSpec('init_span_s', _TUNED.init_span_s, 'or fewer fixes (>= 2) once they span '
              'this long (a slow stream)', 's', 0.001, 60.0, read_only=True),
    ParamSpec('init_sigma_acc', list(_TUNED.init_sigma_acc), 'prior sigma of the '
              'accelerations at initialisation (x y z theta)', 'm/s^2, rad/s^2', 0.0, 1e3,
              read_only=True),
    ParamSpec('init_sigma_jerk', list(_TUNED.init_sigma_jerk), 'prior sigma of the jerks at '
              'initialisation (x y z theta)', 'm/s^3, rad/s^3', 0.0, 1e3, read_only=True),
    ParamSpec('bias_sigma', list(_TUNED.bias_sigma), 'stationary sigma of the slowly varying '
              'error of the triangulated pose (x y z theta), carried as four Gauss-Markov bias '
              'states; all 0 = no bias states', 'm, rad', 0.0, 1.0, read_only=True),
    ParamSpec('bias_time_constant_s', _TUNED.bias_time_constant_s, 'correlation time of the '
              'bias states', 's', 1e-3, 3600.0, read_only=True),
)

_WARN_OUTCOMES = ('invalid', 'late', 'reset_gap', 'reset_jump', 'reset_time_backwards')


def config_from_params(values: dict, markers) -> EkfConfig:
    """EkfConfig from the node's parameter values (raises ValueError on a bad combination).
    In pixels mode without the bias states (the pixels see the pose, not pose + bias).
    """
    kwargs = {k: values[k] for k in CONFIG_SCALARS}
    kwargs.update({k: tuple(float(v) for v in values[k]) for k in CONFIG_TUPLES})
    if values.get('measurement_mode') == 'pixels':
        kwargs['bias_sigma'] = (0.0, 0.0, 0.0, 0.0)
    return EkfConfig(markers=markers, **kwargs)


def pixel_configs(values: dict, site) -> tuple[PixelConfig, PixelFrontConfig]:
    """The pixel model and front-end settings of pixels mode from the parameter values."""
    return (PixelConfig(pixel_sigma_px=values['pixel_sigma_px'],
                        plane_height_m=site.route.height),
            PixelFrontConfig(estimate_offsets=values['estimate_time_offsets'],
                             time_base_sigma_s=values['time_base_sigma_s']))


class EkfNode(Node):
    """The ekf_tracker node (see module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, SPECS)
        self._p = p
        site = load_rig_parameter(p['rig_file'])
        self._mode = p['measurement_mode']
        try:
            config = config_from_params(p, site.markers)
            pixel, front = pixel_configs(p, site)
        except ValueError as exc:
            raise ParameterError(f'node {NODE_NAME!r}: {exc}') from exc
        pixels = self._mode == 'pixels'
        self.ekf = WinderEkf(config, pixel=pixel if pixels else None)
        self.front = PixelFront(site, self.ekf, front) if pixels else None
        self._frame = p['frame_id']
        self._child = p['child_frame_id']
        self._unobserved = p['unobserved_variance']
        floor = [float(v) for v in p['pose_variance_floor']]
        if len(floor) != 3:
            raise ParameterError('pose_variance_floor: needs 3 values (x, y, yaw)')
        # None (the default, zeros): nothing is added on the 100 Hz publish path
        self._floor = None
        if any(floor):
            self._floor = np.zeros((self.ekf.dim, self.ekf.dim))
            self._floor[[0, 1, THETA], [0, 1, THETA]] = floor
        self._last_pub = -math.inf       # filter time of the last /winder/odom, s
        self._last_pub_clock = -math.inf  # node clock at that publish, s
        self._min_interval_s = 1.0 / p['max_publish_rate_hz']
        self._accepted_in_period = 0
        self._published_in_period = 0
        self._nis_period = [0.0, 0]
        self._diag_stamp = self.get_clock().now().nanoseconds * 1e-9
        self.odom_pub = self.create_publisher(Odometry, '/winder/odom', RELIABLE_QOS)
        self.pred_pub = (self.create_publisher(PoseWithCovarianceStamped, '/winder/pose_predicted',
                                               RELIABLE_QOS) if p['lookahead_s'] > 0 else None)
        if self._mode == 'markers':
            self.create_subscription(PointCloud2, '/winder/markers', self._on_markers,
                                     RELIABLE_QOS)
        elif self._mode == 'pixels':
            for cam in site.cameras:
                self.create_subscription(
                    PolygonStamped, f'/{cam.name}/blobs',
                    lambda msg, cid=cam.camera_id: self._on_blobs(cid, msg), SENSOR_QOS)
        else:
            self.create_subscription(PoseWithCovarianceStamped, '/winder/pose_measured',
                                     self._on_pose, RELIABLE_QOS)
        self.diag = DiagnosticsReporter(self, 'ekf', period_s=3600.0)
        self._warnings = ThrottledWarnings(self)
        self._timer = self.create_timer(1.0 / p['prediction_rate_hz'], self._on_timer)
        # one-shot: a measurement that came within the interval is published at its end
        self._catch_up = self.create_timer(self._min_interval_s, self._on_catch_up,
                                           autostart=False)
        self.create_timer(1.0, self._on_diagnostics)
        self.get_logger().info(f'ekf_tracker: mode {self._mode}, {config.process_model} Q, '
                               f'{"measured" if config.use_measurement_covariance else "fixed"} '
                               f'R, odom on every measurement, predicted at '
                               f'{p["prediction_rate_hz"]:.0f} Hz without')

    # ------------------------------------------------------------ input
    def _on_markers(self, msg: PointCloud2) -> None:
        if msg.header.frame_id != self._frame:
            self._reject('wrong_frame', f'markers in frame {msg.header.frame_id!r}')
            return
        try:
            t, markers, covs = markers_from_cloud(msg)
        except MessageError as exc:
            self._reject('malformed', f'markers: {exc}')
            return
        self.diag.lag(self.get_clock().now().nanoseconds * 1e-9 - t)
        self._handle(self.ekf.update_markers(t, markers, covs), t)

    def _on_blobs(self, cid: int, msg: PolygonStamped) -> None:
        """One camera frame (pixels mode): checked, stamp-corrected, fused on its own."""
        if camera_id_from_frame(msg.header.frame_id) != cid:
            self._reject('wrong_frame', f'camera {cid} frame in {msg.header.frame_id!r}')
            return
        stamp, _, blobs = polygon_to_blobs(msg)
        now = self._now()
        self.diag.lag(now - stamp)
        t, outcome = self.front.push(cid, stamp, blobs, receive_time=now)
        if outcome:
            self._handle(outcome, t)

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        if msg.header.frame_id != self._frame:
            self._reject('wrong_frame', f'pose in frame {msg.header.frame_id!r}')
            return
        t, pose, cov = pose_from_msg(msg)
        self.diag.lag(self.get_clock().now().nanoseconds * 1e-9 - t)
        self._handle(self.ekf.update_pose(t, pose, cov), t)

    def _reject(self, key: str, text: str) -> None:
        self.diag.count(key)
        self._warnings.warn('reject', lambda: f'rejected measurement: {text}')

    def _handle(self, outcome: str, t: float) -> None:
        if outcome in ('applied', 'replayed'):
            self._accepted_in_period += 1
            self._nis_period[0] += self.ekf.last_nis
            self._nis_period[1] += 1
            now = self._now()
            if now - self._last_pub_clock >= self._min_interval_s:
                self._publish(now)
            elif self._catch_up.is_canceled():
                self._catch_up.reset()  # publish it once the interval is over
        elif outcome.startswith('reset'):
            self._last_pub = -math.inf if outcome == 'reset_time_backwards' else self._last_pub
            self.get_logger().warning(f'ekf {outcome} at t = {t:.3f} s')
        elif outcome in _WARN_OUTCOMES:
            self._warnings.warn(outcome, lambda: f'measurement {outcome} at t = {t:.3f} s')

    # ------------------------------------------------------------ output
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_timer(self) -> None:
        """No /winder/odom for 1 / prediction_rate_hz: publish the prediction."""
        self._publish(self._now())

    def _on_catch_up(self) -> None:
        """The minimum interval after a publish is over: publish what came within it."""
        self._catch_up.cancel()
        self._publish(self._now())

    def _publish(self, now: float) -> None:
        """/winder/odom (and /winder/pose_predicted) at ``now`` (s, node clock)."""
        ekf = self.ekf
        if not ekf.initialised:
            return
        if now - ekf.last_accept_time > self._p['publish_timeout_s']:
            self.diag.count('odom_stale_ticks')
            return
        t_pub = max(now, ekf.time)
        if t_pub <= self._last_pub:
            self.diag.count('odom_skipped_clock')
            return
        mean, cov = ekf.predict_at(t_pub)
        if not (np.isfinite(mean).all() and np.isfinite(cov).all()):
            self.diag.count('nonfinite_resets')
            self.get_logger().error('ekf state not finite: filter reset')
            ekf.reset()
            return
        self.odom_pub.publish(odometry_from_filter(t_pub, self._frame, self._child, mean,
                                                   self._published_cov(cov, mean),
                                                   self._unobserved))
        self._last_pub = t_pub
        self._last_pub_clock = now
        self._timer.reset()
        if not self._catch_up.is_canceled():
            self._catch_up.cancel()
        self._published_in_period += 1
        if self.pred_pub is not None and self.pred_pub.get_subscription_count():
            t_ahead = t_pub + self._p['lookahead_s']
            m2, c2 = ekf.predict_at(t_ahead)
            if np.isfinite(m2).all() and np.isfinite(c2).all():
                self.pred_pub.publish(pose_msg_from_state(t_ahead, self._frame, m2,
                                                          self._published_cov(c2, m2),
                                                          self._unobserved))

    def _published_cov(self, cov: np.ndarray, mean: np.ndarray) -> np.ndarray:
        """``cov`` with ``pose_variance_floor`` added to its x, y and yaw variances and, in
        pixels mode, the common time base's share (``PixelFront.published_covariance``).
        """
        if self.front is not None:
            cov = self.front.published_covariance(mean, cov)
        return cov if self._floor is None else cov + self._floor

    def _on_diagnostics(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        period = max(now - self._diag_stamp, 1e-9)
        self._diag_stamp = now
        ekf = self.ekf
        diag = self.diag
        for key, value in ekf.counters.items():
            diag.counters[key] = value
        if self.front is not None:
            for key in REFUSALS:
                diag.counters[f'frame_{key}'] = self.front.counters[key]
        diag.set_value('update_rate_hz', self._accepted_in_period / period)
        diag.set_value('odom_rate_hz', self._published_in_period / period)
        nis_sum, nis_n = self._nis_period
        diag.set_value('nis_mean_window', nis_sum / nis_n if nis_n else math.nan)
        diag.set_value('nis_mean_total', ekf.nis_mean())
        diag.set_value('nis_expected', {'markers': 9.0, 'pose': 4.0}.get(self._mode, math.nan))
        diag.set_value('gated_total', ekf.counters['gated'])
        diag.set_value('resets_total', sum(v for k, v in ekf.counters.items()
                                           if k.startswith('reset')))
        self._accepted_in_period = self._published_in_period = 0
        self._nis_period = [0.0, 0]
        if not ekf.initialised:
            diag.set_status(WARN, 'waiting for the initialising fixes')
        elif now - ekf.last_accept_time > self._p['publish_timeout_s']:
            diag.set_status(WARN, f'no measurement for {now - ekf.last_accept_time:.1f} s')
        else:
            sig = math.sqrt(max(ekf.covariance[0, 0] + ekf.covariance[1, 1], 0.0))
            diag.set_value('sigma_xy_m', sig)
            diag.set_status(OK, 'tracking')
        diag.publish()


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m ekf_tracker.ekf_node --ros-args -p k:=v``."""
    return run_node(EkfNode, executable='ekf_tracker', specs=SPECS, argv=argv,
                    summary='Constant-jerk EKF of the winder (16 states, 20 with the bias): '
                            '/winder/markers or /winder/pose_measured in, nav_msgs/Odometry '
                            'on /winder/odom out.')


if __name__ == '__main__':
    sys.exit(main())
