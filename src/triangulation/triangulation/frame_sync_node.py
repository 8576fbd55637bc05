"""frame_sync: groups the blobs of all rig cameras into synchronised frame sets.

Subscribes ``/camera_NN/blobs`` (SENSOR) and ``/camera_NN/enable`` (LATCHED)
for every camera of the rig, publishes one ``/ir_frames`` PointCloud2 per set
(RELIABLE) and its counters and skew on ``/diagnostics``. The work is done by
``triangulation.sync.FrameSynchroniser``; this module only converts messages.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import PolygonStamped
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Bool

from lsvls_core.params import config_from_values
from lsvls_ros.cdr import CdrError, decode_polygon_stamped, MAX_FRAME_POINTS
from lsvls_ros.diagnostics import DiagnosticsReporter, OK, ThrottledWarnings, TopicDrops, WARN
from lsvls_ros.params import declare_parameters, ParameterError
from lsvls_ros.qos import LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS
from lsvls_ros.runner import run_node
from lsvls_ros.site import load_rig_parameter
from triangulation.conversions import frame_set_to_cloud
from triangulation.params import FRAME_SYNC_SPECS
from triangulation.sync import FrameSynchroniser, SyncConfig

NODE_NAME = 'frame_sync'



#: counters that mean input was dropped (warned about, throttled)
DROP_KEYS = ('unknown_camera', 'bad_stamp', 'future_stamp', 'stale_stamp',
             'non_monotonic_stamp', 'malformed_frame', 'too_many_blobs', 'invalid_frames',
             'frame_id_mismatch', 'camera_not_in_rig', 'unknown_camera_id')


class FrameSyncNode(Node):
    """Thin ROS wrapper of ``FrameSynchroniser``."""

    def __init__(self, **kwargs) -> None:
        """``kwargs`` go to rclpy's Node (context, parameter_overrides, ...)."""
        super().__init__(NODE_NAME, **kwargs)
        p = declare_parameters(self, FRAME_SYNC_SPECS)
        self.site = load_rig_parameter(p['rig_file'])
        self.frame_id = p['frame_id']
        self.max_sets_per_wakeup = p['max_sets_per_wakeup']
        self.warn_throttle = p['warn_throttle_s']
        try:
            config = config_from_values(SyncConfig, p)
        except ValueError as exc:
            raise ParameterError(f'node {NODE_NAME!r}: {exc}') from exc
        self.sync = FrameSynchroniser(self.site.camera_ids, config)
        self.diag = DiagnosticsReporter(self, 'synchroniser')
        self._warnings = ThrottledWarnings(self)
        self.diag.counters = self.sync.counters
        self._dropped = 0
        self._dropped_reported = 0
        #: inputs dropped per camera topic, reported with the topic's publishers
        self._topic_drops = TopicDrops(self, self.diag)
        self.pub = self.create_publisher(PointCloud2, '/ir_frames', RELIABLE_QOS)
        self._subs = []
        #: camera id -> its blobs subscription (drained by ``on_blobs``)
        self._blob_subs = {}
        for cam in self.site.cameras:
            cid = cam.camera_id
            self._blob_subs[cid] = self.create_subscription(
                PolygonStamped, f'/{cam.name}/blobs',
                lambda raw, cid=cid: self.on_blobs(cid, raw), SENSOR_QOS, raw=True)
            self._subs.append(self._blob_subs[cid])
            self._subs.append(self.create_subscription(
                Bool, f'/{cam.name}/enable',
                lambda msg, cid=cid: self.sync.set_camera_awake(cid, bool(msg.data)),
                LATCHED_QOS))
        self._values_timer = self.create_timer(1.0, self.update_values)
        # start-up timeline (wall s since the node was made): first frame, first clock, first set
        self._started_wall = time.monotonic()
        self._first: dict[str, float] = {}
        self.get_logger().info(f'synchronising {len(self.site.cameras)} cameras of '
                               f'{self.site.source} (compensate={p["compensate"]})')

    def on_blobs(self, cid: int, raw: bytes) -> None:
        """One camera frame (serialized, ``lsvls_ros.cdr``): push it with every frame still
        queued for the awake cameras, in stamp order, and publish the completed sets.

        A process that fell behind finds many frames of each camera queued, and the
        executor hands over one subscription's queue at a time: pushed in that order, one
        camera's stream would run ahead of the others' and the sets would be closed
        without them. Taking the other queues now (their own callbacks then find them
        empty) keeps a backlog in capture order.
        """
        if 'set' not in self._first:
            self._first.setdefault('frame', time.monotonic() - self._started_wall)
        frames = [self._decode(cid, raw)]
        for other in self.sync.awake | {cid}:
            sub = self._blob_subs.get(other)
            if sub is None:
                continue
            with sub.handle:
                while (got := sub.handle.take_message(PolygonStamped, True)) is not None:
                    frames.append(self._decode(other, got[0]))
        if len(frames) > 1:
            self.sync.counters['backlog_frames'] += len(frames) - 1
            frames.sort(key=lambda f: f[0])
        sets = []
        for stamp, fcid, frame_id, blobs in frames:
            sets += self._push(fcid, stamp, frame_id, blobs)
        # load shedding: a backlog's older sets would keep the triangulator and the EKF
        # behind; every frame still updated the clock models above
        shed = len(sets) - self.max_sets_per_wakeup
        if shed > 0:
            self.sync.counters['sets_shed'] += shed
            sets = sets[shed:]
        for fs in sets:
            self.pub.publish(frame_set_to_cloud(fs, self.frame_id))
            if 'set' not in self._first:
                self._log_start_up()

    @staticmethod
    def _decode(cid: int, raw: bytes) -> tuple[float, int, str | None, np.ndarray | None]:
        """(stamp s, camera id, frame_id, blobs) of a serialized frame; frame_id None when it
        is not a well-formed PolygonStamped (sorted last, counted by ``_push``).
        """
        try:
            stamp, frame_id, blobs = decode_polygon_stamped(raw, MAX_FRAME_POINTS)
        except CdrError:
            return math.inf, cid, None, None
        return stamp, cid, frame_id, blobs

    def _push(self, cid: int, stamp: float, frame_id: str | None,
              blobs: np.ndarray | None) -> list:
        """Check one frame's frame_id and push it; the sets it completed."""
        sets = []
        counters = self.sync.counters
        if self.sync.accepts_frame_id(cid, frame_id):
            now = self.get_clock().now().nanoseconds * 1e-9
            self.diag.lag(now - stamp)
            if now > 0.0 and 'clock' not in self._first:
                self._first['clock'] = time.monotonic() - self._started_wall
            sets = self.sync.push(cid, stamp, blobs, receive_time=now)
        dropped = sum(counters[k] for k in DROP_KEYS)
        if dropped != self._dropped:
            self._topic_drops.add(f'camera_{cid:02d}', self._blob_subs[cid].topic_name,
                                  dropped - self._dropped)
            self._dropped = dropped
            self._warnings.warn('drop', lambda: 'dropped camera input: ' + ', '.join(
                f'{k}={counters[k]}' for k in DROP_KEYS if counters[k]), self.warn_throttle)
        return sets

    def _log_start_up(self) -> None:
        first = self._first
        first['set'] = time.monotonic() - self._started_wall
        self.get_logger().info(
            f'first frame set {first["set"]:.2f} s after the node was made (first camera '
            f'frame after {first.get("frame", math.nan):.2f} s, first frame on a running '
            f'clock after {first.get("clock", math.nan):.2f} s)')

    def update_values(self) -> None:
        """Refresh the diagnostic values (skew, clocks, awake set)."""
        stats = self.sync.skew_stats()
        d = self.diag
        d.set_value('skew_before_rms_ms', stats['skew_before_rms'] * 1e3)
        d.set_value('skew_before_max_ms', stats['skew_before_max'] * 1e3)
        d.set_value('skew_after_rms_ms', stats['skew_after_rms'] * 1e3)
        d.set_value('awake', ','.join(str(c) for c in sorted(self.sync.awake)))
        for cid in self.sync.camera_ids:
            clock = self.sync.clock(cid)
            if clock.count:
                d.set_value(f'camera_{cid:02d}_drift_ppm', clock.drift_ppm)
                d.set_value(f'camera_{cid:02d}_jitter_ms', clock.jitter_var ** 0.5 * 1e3)
        fresh = self._dropped - self._dropped_reported
        self._dropped_reported = self._dropped
        by_topic = self._topic_drops.report()
        if fresh:
            d.set_status(WARN, f'{fresh} inputs dropped in the last period; '
                         + '; '.join(by_topic))
        else:
            d.set_status(OK, 'ok')


def main(argv: list[str] | None = None) -> int:
    """Entry point (ros2 run triangulation frame_sync)."""
    return run_node(FrameSyncNode, executable=NODE_NAME, specs=FRAME_SYNC_SPECS, argv=argv,
                    summary='Groups the IR frames of free-running cameras into synchronised '
                            'frame sets on /ir_frames.')


if __name__ == '__main__':
    sys.exit(main())
