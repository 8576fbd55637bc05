"""``wiimote_driver`` node: one Wiimote IR camera (sim or hid backend) on the ROS graph.

Run one per camera in the namespace ``camera_NN``::

    python -m wiimote_driver.driver_node --ros-args -r __ns:=/camera_03 -p camera_id:=3

Publishes ``blobs`` (PolygonStamped, SENSOR QoS, one message per frame, also when
empty), ``camera_info`` (CameraInfo, LATCHED) and ``/diagnostics``; subscribes
``enable`` (Bool, LATCHED) and, for ``backend:=sim truth_source:=topic``,
``/winder/ground_truth`` (Odometry, RELIABLE; read in batches at each poll,
``lsvls_ros.polled``). The node only declares parameters, converts messages and calls the
ROS-free backends (``sim_backend``, ``hid_backend``).
"""

from __future__ import annotations

from collections import deque
import math
import sys

from geometry_msgs.msg import PolygonStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Bool

from lsvls_core.camera import PinholeCamera
from lsvls_core.config import ConfigError
from lsvls_ros.conversions import blobs_to_polygon, camera_info_from_camera, state_from_odometry
from lsvls_ros.diagnostics import DiagnosticsReporter, ERROR, OK, ThrottledWarnings, WARN
from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.polled import PolledReader
from lsvls_ros.qos import LATCHED_QOS, SENSOR_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter
from lsvls_ros.topics import GROUND_TRUTH_TOPIC, MARKERS_HIDDEN_TOPIC
from wiimote_driver.fake_wiimote import FakeWiimote, SimBlobSource
from wiimote_driver.hid_backend import HidWiimote
from wiimote_driver.hid_transport import HidrawTransport
from wiimote_driver.params import DRIVER_SPECS, sim_params
from wiimote_driver.sim_backend import (
    Frame,
    ScriptedTruth,
    SimulatedWiimote,
    TruthBuffer,
)

NODE_NAME = 'wiimote_driver'

#: Ground-truth messages kept between two polls (the simulator's 100-200 Hz for 0.5 s).
TRUTH_QUEUE_DEPTH = 100



class WiimoteDriverNode(Node):
    """Publishes one camera's frames; sleeps and wakes on ``enable``."""

    def __init__(self, *, namespace: str | None = None,
                 parameter_overrides: list[Parameter] | None = None,
                 own_poll_timer: bool = True, shared_truth: TruthBuffer | None = None,
                 foreign_parameters: tuple[str, ...] = (), **kwargs) -> None:
        """Create the driver; ``own_poll_timer=False`` when a host calls ``poll`` instead.

        ``shared_truth``: with ``truth_source`` topic, use this buffer (filled by another
        driver of the same process) instead of subscribing to the ground truth again --
        16 drivers in one process then deserialise each ground-truth message once, not 16
        times. Other keyword arguments (``cli_args``, ``context``, ...) go to
        ``rclpy.node.Node``.
        """
        super().__init__(NODE_NAME, namespace=namespace,
                         parameter_overrides=parameter_overrides, **kwargs)
        p = declare_parameters(self, DRIVER_SPECS, ignore=foreign_parameters)
        self.p = p
        self.site = load_rig_parameter(p['rig_file'])
        try:
            self.camera = self.site.camera(p['camera_id'])
        except KeyError:
            raise ParameterError(
                f"node {self.get_name()!r}: parameter 'camera_id': camera {p['camera_id']} "
                f'is not in the rig {self.site.source} (ids: '
                f'{", ".join(str(i) for i in self.site.camera_ids)})') from None
        # the sim renders with the true rig's camera; camera_info comes from the rig file
        self.render_camera = self._truth_camera(p)
        self.enabled = bool(p['start_enabled'])
        try:
            self.sim_params = sim_params(p, (self.site.route.centre_x,
                                             self.site.route.centre_y))
        except ValueError as exc:
            raise ParameterError(f'node {self.get_name()!r}: {exc}') from None
        self.truth_buffer: TruthBuffer | None = None
        self._reader: PolledReader | None = None
        self._truth_sub = None
        if p['truth_source'] == 'topic' and (p['backend'] == 'sim'
                                             or p['hid_device'] == 'fake'):
            if shared_truth is not None:
                self.truth_buffer = shared_truth
            else:
                self.truth_buffer = TruthBuffer(
                    self.site.markers, max_extrapolation_s=p['truth_max_extrapolation_s'])
                # read at each poll (lsvls_ros.polled): frames are rendered at the poll
                # anyway, and the truth then costs no wake-up of its own
                self._reader = PolledReader(self)
                self._truth_sub = self._reader.subscribe(
                    Odometry, GROUND_TRUTH_TOPIC,
                    QoSProfile(depth=TRUTH_QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE))
                self.create_subscription(Bool, MARKERS_HIDDEN_TOPIC, self._on_markers_hidden,
                                         LATCHED_QOS)
            truth = self.truth_buffer
        else:
            truth = ScriptedTruth(self.site.route, self.site.markers, p['scripted_epoch_s'])
        now = self._now()
        if p['backend'] == 'sim':
            self.backend = SimulatedWiimote(self.render_camera, truth, self.sim_params,
                                            seed=p['seed'], t0=now, enabled=self.enabled)
        else:
            if p['hid_device'] == 'fake':
                transport = FakeWiimote(SimBlobSource(self.render_camera, truth,
                                                      self.sim_params, p['seed']),
                                        clock=self._now, rate_hz=p['rate_hz'],
                                        latency_s=p['nominal_latency_s'])
            else:
                transport = HidrawTransport(p['hid_device'])
            self.backend = HidWiimote(
                self.camera.camera_id, transport, sensitivity=p['hid_sensitivity'],
                nominal_latency_s=p['nominal_latency_s'], ack_timeout_s=p['hid_ack_timeout_s'],
                max_retries=p['hid_max_retries'],
                reconnect_interval_s=p['hid_reconnect_interval_s'], rate_hz=p['rate_hz'],
                enabled=self.enabled)
        self.blobs_pub = self.create_publisher(PolygonStamped, 'blobs', SENSOR_QOS)
        self.info_pub = self.create_publisher(CameraInfo, 'camera_info', LATCHED_QOS)
        self.info_pub.publish(camera_info_from_camera(self.camera, now))
        self.create_subscription(Bool, 'enable', self._on_enable, LATCHED_QOS)
        # The reporter's own timer is pushed out of the way (1e6 s): values are
        # computed and published together in _update_diagnostics, so they are fresh.
        self.diag = DiagnosticsReporter(self, 'camera', hardware_id=self.camera.name,
                                        period_s=1e6)
        self._window: deque[tuple[float, float]] = deque()   # (arrival, stamp) of frames
        self._wake_cmd_t = math.nan
        self._sleep_cmd_t = math.nan
        self._last_frame_arrival = math.nan
        self._warnings = ThrottledWarnings(self)
        if own_poll_timer:
            self.create_timer(1.0 / p['poll_rate_hz'], self.poll)
        self.create_timer(p['diagnostics_period_s'], self._update_diagnostics)
        self.get_logger().info(
            f'{self.camera.name}: backend {p["backend"]}'
            + (f' (truth {p["truth_source"]})' if p['backend'] == 'sim' else
               f' (device {p["hid_device"] or "auto"})')
            + f', {"awake" if self.enabled else "asleep"}')

    def _truth_camera(self, p: dict) -> PinholeCamera:
        """The camera ``camera_id`` of ``truth_rig_file`` (the true rig that renders)."""
        if not p['truth_rig_file']:
            return self.camera
        try:
            truth_site = load_rig_parameter(p['truth_rig_file'])
        except ConfigError as exc:
            raise ParameterError(f"node {self.get_name()!r}: parameter 'truth_rig_file': "
                                 f'{exc}') from None
        try:
            return truth_site.camera(p['camera_id'])
        except KeyError:
            raise ParameterError(
                f"node {self.get_name()!r}: parameter 'truth_rig_file': camera "
                f"{p['camera_id']} is not in the true rig {truth_site.source}") from None

    # ------------------------------------------------------------ helpers
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------ callbacks
    def _on_truth(self, msg: Odometry) -> None:
        s = state_from_odometry(msg)
        if not self.truth_buffer.add(s['t'], s['x'], s['y'], s['z'], s['yaw']):
            self.diag.count('truth_rejected')
            self._warnings.warn('truth', f'{GROUND_TRUTH_TOPIC}: non-finite pose dropped')

    def _on_markers_hidden(self, msg: Bool) -> None:
        """The simulator hid (or showed) every marker: from now on no blobs (or blobs)."""
        self.truth_buffer.set_hidden(self._now(), bool(msg.data))

    def _on_enable(self, msg: Bool) -> None:
        now = self._now()
        enabled = bool(msg.data)
        if enabled == self.enabled:
            return
        self.enabled = enabled
        if enabled:
            self._wake_cmd_t = now
            self.diag.count('wake_commands')
        else:
            self._sleep_cmd_t = now
            self.diag.count('sleep_commands')
        self.backend.set_enabled(enabled, now)
        self.get_logger().info(f'{self.camera.name}: {"wake" if enabled else "sleep"}')

    def poll(self) -> None:
        """Take the ground truth received since the last poll (when this driver subscribes
        to it), then publish every frame the backend has delivered by now.
        """
        if self._truth_sub is not None:
            for got in self._truth_sub.take():
                self._on_truth(got.msg)
        if not self.enabled and isinstance(self.backend, SimulatedWiimote) \
                and not self.backend.in_flight:
            return  # a sleeping simulated camera has nothing to render or deliver
        now = self._now()
        for frame in self.backend.frames_until(now):
            self._publish(frame)

    def _publish(self, frame: Frame) -> None:
        if not (math.isfinite(frame.stamp) and np.isfinite(frame.blobs).all()):
            self.diag.count('nonfinite_frames')
            self._warnings.warn('nonfinite', f'{self.camera.name}: non-finite frame dropped')
            return
        self.blobs_pub.publish(blobs_to_polygon(frame.stamp, self.camera.optical_frame,
                                                frame.blobs))
        self.diag.count('frames_published')
        self._window.append((frame.arrival_time, frame.stamp))
        self._last_frame_arrival = frame.arrival_time
        if math.isfinite(self._wake_cmd_t):
            self.diag.set_value('wake_up_time_s', frame.arrival_time - self._wake_cmd_t)
            self._wake_cmd_t = math.nan

    def _update_diagnostics(self) -> None:
        now = self._now()
        period = self.p['diagnostics_period_s']
        while self._window and self._window[0][0] < now - period:
            self._window.popleft()
        self.diag.set_value('frame_rate_hz', len(self._window) / period)
        if len(self._window) >= 2:
            span = self._window[-1][1] - self._window[0][1]
            if span > 0:
                self.diag.set_value('stamp_rate_hz', (len(self._window) - 1) / span)
        self.diag.set_value('enabled', self.enabled)
        backend = self.backend
        if isinstance(backend, SimulatedWiimote):
            st = backend.stats
            state = backend.connection(now)
            self.diag.set_value('connection', state)
            self.diag.set_value('frames_dropped', st.dropped + st.lost_burst + st.lost_link)
            self.diag.set_value('rejected_reports', 0)
            self.diag.set_value('blobs_clipped', st.blobs_clipped)
            self.diag.set_value('blobs_capped', st.blobs_capped)
            self.diag.set_value('frames_without_truth', st.no_truth)
            self.diag.set_value('truth_waits', st.truth_waits)
            self.diag.set_value('clock_phase_s', backend.phase_s)
            self.diag.set_value('clock_drift_ppm', backend.drift_ppm)
            self.diag.set_value('clock_offset_s', backend.clock_offset_s)
            for key in ('lost_burst', 'held_late', 'lost_link', 'event_suppressed', 'frozen',
                        'blobs_occluded', 'ghosts_static', 'ghosts_world'):
                self.diag.set_value(f'sim_{key}', getattr(st, key))
            event = backend.timeline.active(now) if backend.timeline else None
            self.diag.set_value('sim_event', event.kind if event is not None else 'none')
            if state == 'disconnected':
                self.diag.set_status(ERROR, 'disconnected (simulated camera event)')
            elif state == 'configuring':
                self.diag.set_status(WARN, state)
            else:
                self.diag.set_status(OK, state)
        else:
            st = backend.stats
            self.diag.set_value('connection', backend.state)
            self.diag.set_value('frames_dropped', st['estimated_drops'])
            self.diag.set_value('rejected_reports', st['rejected_reports'])
            for key in ('reconnects', 'disconnects', 'ack_retries', 'ack_errors',
                        'sequence_failures', 'invalid_slots', 'mode_resent'):
                self.diag.set_value(key, st[key])
            if backend.state in ('disconnected', 'failed'):
                self.diag.set_status(ERROR, f'{backend.state}: {backend.last_error}')
            elif backend.state in ('configuring', 'sleeping'):
                self.diag.set_status(WARN, backend.state)
            else:
                self.diag.set_status(OK, backend.state)
        self.diag.publish()


    def destroy_node(self) -> None:
        """Destroy the polled ground-truth subscription's node, then this one."""
        if self._reader is not None:
            self._reader.destroy()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Entry point (``ros2 run wiimote_driver wiimote_driver``)."""
    return run_node(WiimoteDriverNode, executable=NODE_NAME,
                    summary='\n\n'.join(__doc__.split('\n\n')[:4]),
                    specs=DRIVER_SPECS, argv=argv)


if __name__ == '__main__':
    sys.exit(main())
