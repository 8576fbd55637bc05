"""camera_scheduler node: wakes and sleeps the IR cameras from the EKF prediction.

Subscribes ``/winder/odom`` (RELIABLE), every ``/camera_NN/blobs`` (SENSOR) and,
optionally, ``/diagnostics`` (the drivers' measured ``wake_up_time_s``), all read in batches
at each decision tick (``lsvls_ros.polled``).
Publishes ``/camera_NN/enable`` (std_msgs/Bool, LATCHED) for every camera of the rig
and ``/camera_scheduler/active`` (diagnostic_msgs/DiagnosticArray, LATCHED) on every
change. All decisions are made by ``camera_scheduler.core.CameraScheduler``.
"""

from __future__ import annotations

from dataclasses import replace
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PolygonStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool

from camera_scheduler.conversions import active_message, estimate_from_odometry
from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.params import SCHEDULER_SPECS
from camera_scheduler.sector import derive_sector_table
from lsvls_ros.cdr import CdrError, decode_polygon_stamped, MAX_FRAME_POINTS
from lsvls_ros.diagnostics import DiagnosticsReporter, OK, ThrottledWarnings, TopicDrops, WARN
from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.polled import PolledReader
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter

NODE_NAME = 'camera_scheduler'

#: Frames kept per camera between two decision ticks (100 Hz frames, 50 Hz ticks: 2; the
#: rest covers a stall of the process of up to 0.5 s; older frames are dropped).
BLOB_QUEUE_DEPTH = 50

_CONFIG_KEYS = [f for f in SchedulerConfig.__dataclass_fields__]


class CameraSchedulerNode(Node):
    """Thin wrapper of CameraScheduler: converts messages, runs the decision timer."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, SCHEDULER_SPECS)
        self.p = p
        if p['sleep_margin_px'] > p['wake_margin_px']:
            raise ParameterError(f"node {NODE_NAME!r}: parameter 'sleep_margin_px' "
                                 f"({p['sleep_margin_px']}) must not exceed 'wake_margin_px' "
                                 f"({p['wake_margin_px']})")
        if len(p['initial_pose']) != 3:
            raise ParameterError(f"node {NODE_NAME!r}: parameter 'initial_pose' must be "
                                 f'[x, y, yaw], got {p["initial_pose"]!r}')
        self.site = load_rig_parameter(p['rig_file'])
        config = SchedulerConfig(**{k: p[k] for k in _CONFIG_KEYS})
        initial = tuple(p['initial_pose']) if p['use_initial_pose'] else None
        self.core = CameraScheduler(self.site, config, initial_pose=initial,
                                    start_time=self._now())
        table = self.core.sector_table or derive_sector_table(
            self.site, margin_px=p['sector_margin_px'])
        self.get_logger().info(f'policy {p["policy"]}; {table.format()}')

        self.enable_pubs = {cam.camera_id: self.create_publisher(
            Bool, f'/{cam.name}/enable', LATCHED_QOS) for cam in self.site.cameras}
        self.active_pub = self.create_publisher(DiagnosticArray, '/camera_scheduler/active',
                                                LATCHED_QOS)
        # Inputs are read at each decision tick (lsvls_ros.polled), each with its receive
        # time: the decisions are made at the tick anyway, and 16 cameras' frames cost the
        # process one wake-up per tick instead of one per frame.
        self._reader = PolledReader(self)
        self._odom_sub = self._reader.subscribe(Odometry, p['odom_topic'], RELIABLE_QOS)
        blob_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=BLOB_QUEUE_DEPTH,
                              reliability=ReliabilityPolicy.BEST_EFFORT)
        self._blob_subs = [(cam.camera_id, self._reader.subscribe(
            PolygonStamped, f'/{cam.name}/blobs', blob_qos, raw=True))
            for cam in self.site.cameras]
        self._names = {cam.name: cam.camera_id for cam in self.site.cameras}
        self._blob_topics = {cam.camera_id: f'/{cam.name}/blobs' for cam in self.site.cameras}
        self._diag_sub = (self._reader.subscribe(DiagnosticArray, '/diagnostics',
                                                 QoSProfile(depth=100))
                          if p['use_driver_wake_up_time'] else None)
        self.diag = DiagnosticsReporter(self, 'scheduler')
        #: frames refused per camera topic, reported with the topic's publishers
        self._topic_drops = TopicDrops(self, self.diag)
        self._warnings = ThrottledWarnings(self)
        self._published: dict[int, bool] = {}
        self._switches = 0
        self._active_labels: tuple = ()
        self.create_timer(1.0 / p['decision_rate_hz'], self._tick)
        self.create_timer(1.0, self._update_diagnostics)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Apply run-time changes of the scheduler parameters (validated as a whole)."""
        changes = {}
        for param in params:
            if param.name in _CONFIG_KEYS:
                value = param.value
                if isinstance(getattr(self.core.config, param.name), float) and \
                        isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                changes[param.name] = value
        if not changes:
            return SetParametersResult(successful=True)
        try:
            config = replace(self.core.config, **changes)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.core.config = config
        self.get_logger().info(f'parameters changed: {changes}')
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------ helpers
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------ callbacks
    def _on_odom(self, msg: Odometry) -> None:
        try:
            est = estimate_from_odometry(msg)
        except ValueError:
            est = None
        if est is None or not self.core.update_estimate(est):
            self.diag.count('odom_rejected')
            self._warnings.warn('odom', f'{self.p["odom_topic"]}: malformed or non-finite '
                                'odometry dropped')

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        key = self.p['wake_up_diagnostic_key']
        for status in msg.status:
            cid = self._names.get(status.hardware_id)
            if cid is None:
                continue
            for kv in status.values:
                if kv.key != key:
                    continue
                try:
                    value = float(kv.value)
                except ValueError:
                    value = math.nan
                if not self.core.set_wake_up_time(cid, value):
                    self.diag.count('wake_up_time_rejected')
                    self._warnings.warn('wake', f'{status.hardware_id}: bad {key} {kv.value!r}')

    def _read_inputs(self, now: float) -> None:
        """Everything received since the last tick: diagnostics, odometry, then the frames
        in receive order (the core checks each frame against the estimate).
        """
        if self._diag_sub is not None:
            for got in self._diag_sub.take():
                self._on_diagnostics(got.msg)
        for got in self._odom_sub.take():
            self._on_odom(got.msg)
        received = [(got.received_ns, cid, got) for cid, sub in self._blob_subs
                    for got in sub.take()]
        received.sort(key=lambda f: f[0])
        frames = []
        for _, cid, got in received:
            try:   # serialized (lsvls_ros.cdr): a flood of big messages costs its bytes only
                stamp, _, blobs = decode_polygon_stamped(got.msg, MAX_FRAME_POINTS)
            except CdrError:
                self.diag.count('frames_malformed')
                self._topic_drops.add(f'camera_{cid:02d}', self._blob_topics[cid])
                continue
            frames.append((cid, stamp, blobs, now - got.age_s))
        rejected = self.core.stats.rejected_inputs
        by_camera = self.core.stats.rejected_frames_by_camera
        before = dict(by_camera) if frames else {}
        self.core.on_frames(frames)
        for cid, total in (by_camera.items() if frames else ()):
            if cid in self._blob_topics and total != before.get(cid, 0):
                self._topic_drops.add(f'camera_{cid:02d}', self._blob_topics[cid],
                                      total - before.get(cid, 0))
        if self.core.stats.rejected_inputs != rejected:
            self.diag.count('frames_rejected', self.core.stats.rejected_inputs - rejected)
            self._warnings.warn('blobs', 'camera blobs: non-finite frame dropped')

    def destroy_node(self) -> None:
        """Destroy the polled subscriptions' node, then this one."""
        self._reader.destroy()
        super().destroy_node()

    def _tick(self) -> None:
        now = self._now()
        self._read_inputs(now)
        decisions = self.core.step(now)
        reasons = list(dict.fromkeys(d.reason for d in decisions if d.reason))
        for d in decisions:
            if self._published.get(d.camera_id) != d.enabled:
                self.enable_pubs[d.camera_id].publish(Bool(data=d.enabled))
                if d.camera_id in self._published:
                    self._switches += 1
                self._published[d.camera_id] = d.enabled
        states = {d.camera_id: d.state for d in decisions}
        labels = active_message(now, states, '').status[0].values
        labels = tuple((kv.key, kv.value) for kv in labels)
        if reasons or labels != self._active_labels:
            self._active_labels = labels
            reason = '; '.join(reasons) or 'start'
            self.active_pub.publish(active_message(now, states, reason))
            for text in reasons:
                self.get_logger().info(text)

    def _update_diagnostics(self) -> None:
        st = self.core.stats
        now = self._now()
        awake = self.core.awake()
        failed = self.core.failed()
        coverage = 1.0 - st.undercovered_steps / max(st.coverage_steps, 1)
        d = self.diag
        d.set_value('policy', self.p['policy'])
        d.set_value('coverage', coverage)
        d.set_value('awake_count', len(awake))
        d.set_value('awake', ','.join(str(c) for c in awake))
        d.set_value('delivering', ','.join(str(c) for c in self.core.camera_ids
                                           if self.core.delivering(c, now)))
        d.set_value('switches', self._switches)
        d.set_value('failed_cameras', ','.join(str(c) for c in failed))
        d.set_value('failures', st.failures)
        d.set_value('suspects', st.suspects)
        d.set_value('held_failures', st.held_failures)
        d.set_value('recoveries', st.recoveries)
        d.set_value('unconfirmed_failure_checks', st.unconfirmed_failure_checks)
        d.set_value('replacements', st.replacements)
        d.set_value('retries', st.retries)
        d.set_value('frames', st.frames)
        d.set_value('good_frames', st.good_frames)
        d.set_value('rejected_inputs', st.rejected_inputs)
        d.set_value('searching', self.core.searching)
        d.set_value('searches', st.searches)
        d.set_value('search_rounds', st.search_rounds)
        wake = [self.core.wake_up_time(c) for c in self.core.camera_ids]
        d.set_value('wake_up_time_max_s', max(wake))
        d.set_value('last_reason', self.core.last_reason)
        if failed:
            d.set_status(WARN, f'failed cameras: {",".join(str(c) for c in failed)}')
        elif self.core.estimate is None:
            d.set_status(WARN, f'no fix yet: searching with {len(awake)} cameras')
        elif self.core.searching:
            d.set_status(WARN, f'lost: searching with {len(awake)} cameras')
        else:
            d.set_status(OK, f'{len(awake)} awake')
        dropped = self._topic_drops.report()
        if dropped and d.level == OK:
            d.set_status(WARN, 'camera frames refused in the last period: ' + '; '.join(dropped))


def main(argv: list[str] | None = None) -> int:
    """Run the camera_scheduler node; returns the exit code (2 on bad parameters)."""
    return run_node(CameraSchedulerNode, executable=NODE_NAME,
                    summary='Wakes and sleeps the IR cameras from the EKF prediction.',
                    specs=SCHEDULER_SPECS, argv=argv)


if __name__ == '__main__':
    sys.exit(main())
