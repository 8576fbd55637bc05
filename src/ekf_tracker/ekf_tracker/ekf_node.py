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

from array import array
import math
import os
import sys

from geometry_msgs.msg import PolygonStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ekf_tracker.conversions import (
    markers_from_cloud,
    MessageError,
    odometry_from_filter,
    pose_from_msg,
    pose_msg_from_state,
)
from ekf_tracker.params import EKF_SPECS
from ekf_tracker.pixel_front import REFUSALS
from ekf_tracker.tracker import JOURNAL_PERIOD_S, JOURNAL_TOPIC, TrackerCore
from lsvls_core.camera import camera_id_from_frame
from lsvls_ros.cdr import CdrError, decode_polygon_stamped, MAX_FRAME_POINTS
from lsvls_ros.diagnostics import DiagnosticsReporter, OK, ThrottledWarnings, TopicDrops, WARN
from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.qos import RELIABLE_QOS, SENSOR_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter

NODE_NAME = 'ekf_tracker'
#: The journal's QoS: reliable and transient-local with the last 10 s of chunks (10 Hz, a
#: few kB each), so a recorder that discovers the topic late still gets its beginning.
JOURNAL_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

_WARN_OUTCOMES = ('invalid', 'late', 'reset_gap', 'reset_jump', 'reset_time_backwards')


class EkfNode(Node):
    """The ekf_tracker node (see module docstring)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, EKF_SPECS)
        self._p = p
        site = load_rig_parameter(p['rig_file'])
        self._mode = p['measurement_mode']
        try:
            self.core = TrackerCore(p, site, journal=p['record_inputs'])
        except ValueError as exc:
            raise ParameterError(f'node {NODE_NAME!r}: {exc}') from exc
        config = self.core.ekf.config
        self.ekf = self.core.ekf
        self.front = self.core.front
        self._frame = p['frame_id']
        self._child = p['child_frame_id']
        self._unobserved = p['unobserved_variance']
        self._last_pub_clock = -math.inf  # node clock at that publish, s
        self._min_interval_s = 1.0 / p['max_publish_rate_hz']
        self._accepted_in_period = 0
        self._published_in_period = 0
        self._nis_period = [0.0, 0]
        self._diag_stamp = self.get_clock().now().nanoseconds * 1e-9
        self.odom_pub = self.create_publisher(Odometry, '/winder/odom', RELIABLE_QOS)
        # the journal of the inputs and publishes (ekf_tracker.tracker), in chunks
        self.journal_pub = (self.create_publisher(Float64MultiArray, JOURNAL_TOPIC,
                                                  JOURNAL_QOS)
                            if p['record_inputs'] else None)
        self._journal_flushed = -math.inf
        # chunk label '<session>:<seq>': a late joiner's copies of the history are told apart
        self._journal_session = f'{os.getpid():x}-{os.urandom(4).hex()}'
        self._journal_seq = 0
        self.pred_pub = (self.create_publisher(PoseWithCovarianceStamped, '/winder/pose_predicted',
                                               RELIABLE_QOS) if p['lookahead_s'] > 0 else None)
        self._blob_topics = {cam.camera_id: f'/{cam.name}/blobs' for cam in site.cameras}
        if self._mode == 'markers':
            self.create_subscription(PointCloud2, '/winder/markers', self._on_markers,
                                     RELIABLE_QOS)
        elif self._mode == 'pixels':
            for cam in site.cameras:
                self.create_subscription(
                    PolygonStamped, f'/{cam.name}/blobs',
                    lambda raw, cid=cam.camera_id: self._on_blobs(cid, raw), SENSOR_QOS,
                    raw=True)
        else:
            self.create_subscription(PoseWithCovarianceStamped, '/winder/pose_measured',
                                     self._on_pose, RELIABLE_QOS)
        self.diag = DiagnosticsReporter(self, 'ekf', period_s=3600.0)
        self._topic_drops = TopicDrops(self, self.diag)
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
            self._reject('wrong_frame', f'markers in frame {msg.header.frame_id!r}',
                         'markers', '/winder/markers')
            return
        try:
            t, markers, covs = markers_from_cloud(msg)
        except MessageError as exc:
            self._reject('malformed', f'markers: {exc}', 'markers', '/winder/markers')
            return
        now = self._now()
        self.diag.lag(now - t)
        self._handle(self.core.markers(now, t, markers, covs), t)

    def _on_blobs(self, cid: int, raw: bytes) -> None:
        """One serialized camera frame (pixels mode, ``lsvls_ros.cdr``): checked,
        stamp-corrected, fused on its own.
        """
        try:
            stamp, frame_id, blobs = decode_polygon_stamped(raw, MAX_FRAME_POINTS)
        except CdrError as exc:
            self._reject('malformed', f'camera {cid} frame: {exc}', f'camera_{cid:02d}',
                         self._blob_topics[cid])
            return
        if camera_id_from_frame(frame_id) != cid:
            self._reject('wrong_frame', f'camera {cid} frame in {frame_id!r}',
                         f'camera_{cid:02d}', self._blob_topics[cid])
            return
        now = self._now()
        self.diag.lag(now - stamp)
        t, outcome = self.core.blobs(now, cid, stamp, blobs)
        if outcome:
            self._handle(outcome, t)

    def _on_pose(self, msg: PoseWithCovarianceStamped) -> None:
        if msg.header.frame_id != self._frame:
            self._reject('wrong_frame', f'pose in frame {msg.header.frame_id!r}', 'pose',
                         '/winder/pose_measured')
            return
        t, pose, cov = pose_from_msg(msg)
        now = self._now()
        self.diag.lag(now - t)
        self._handle(self.core.pose(now, t, pose, cov), t)

    def _reject(self, key: str, text: str, topic_key: str, topic: str) -> None:
        """Count a refused input (``key``) and its topic, whose publishers the diagnostics
        name (``lsvls_ros.diagnostics.TopicDrops``).
        """
        self.diag.count(key)
        self._topic_drops.add(topic_key, topic)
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
        core = self.core
        resets = core.counters['nonfinite_resets']
        out = core.odometry(now)
        for key in ('odom_stale_ticks', 'odom_skipped_clock', 'nonfinite_resets'):
            self.diag.counters[key] = core.counters[key]
        if core.counters['nonfinite_resets'] > resets:
            self.get_logger().error('ekf state not finite: filter reset')
        if now - self._journal_flushed >= JOURNAL_PERIOD_S:
            self._flush_journal(now)
        if out is None:
            return
        self.odom_pub.publish(odometry_from_filter(out.t_s, self._frame, self._child, out.mean,
                                                   out.covariance, self._unobserved))
        self._last_pub_clock = now
        self._timer.reset()
        if not self._catch_up.is_canceled():
            self._catch_up.cancel()
        self._published_in_period += 1
        if self.pred_pub is not None and self.pred_pub.get_subscription_count():
            ahead = core.prediction(out.t_s + self._p['lookahead_s'])
            if ahead is not None:
                self.pred_pub.publish(pose_msg_from_state(ahead.t_s, self._frame, ahead.mean,
                                                          ahead.covariance, self._unobserved))

    def destroy_node(self) -> None:
        """Publish the rest of the journal (delivered if the subscribers still listen)."""
        try:
            self._flush_journal(self._now())
        except Exception:  # noqa: BLE001 - shutting down: the context may be gone
            pass
        super().destroy_node()

    def _flush_journal(self, now: float) -> None:
        """Publish the journal records since the last flush (one message)."""
        self._journal_flushed = now
        if self.journal_pub is None:
            return
        records = self.core.take_journal()
        if records:
            msg = Float64MultiArray()
            msg.layout.dim = [MultiArrayDimension(
                label=f'{self._journal_session}:{self._journal_seq}', size=len(records),
                stride=len(records))]
            msg.data = array('d', records)
            self.journal_pub.publish(msg)
            self._journal_seq += 1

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
        refused = self._topic_drops.report()
        if refused and diag.level == OK:
            diag.set_status(WARN, 'inputs refused in the last period: ' + '; '.join(refused))
        diag.publish()


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m ekf_tracker.ekf_node --ros-args -p k:=v``."""
    return run_node(EkfNode, executable='ekf_tracker', specs=EKF_SPECS, argv=argv,
                    summary='Constant-jerk EKF of the winder (16 states, 20 with the bias): '
                            '/winder/markers or /winder/pose_measured in, nav_msgs/Odometry '
                            'on /winder/odom out.')


if __name__ == '__main__':
    sys.exit(main())
