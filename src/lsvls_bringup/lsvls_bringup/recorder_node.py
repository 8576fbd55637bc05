"""Records topics into a rosbag2 (MCAP) as raw CDR, without re-serialising.

Like ``ros2 bag record``: it discovers the listed topics (or all of them), matches
each publisher's QoS (reliability, durability), stores the offered QoS in the
bag's metadata, and stamps each message with its receive time on the node
clock (sim time when use_sim_time is set). The subscriptions are read in batches
every ``poll_period`` (``lsvls_ros.polled``: one wake-up per period instead of one per
message); each message keeps its DDS receive time, moved onto the node clock (scaled by
the clock's real-time factor on /clock: ``lsvls_ros.polled.ReceiptClock``). Ctrl-C
writes what is queued and closes the bag; a kill leaves a bag readable up to the last
flush (see ``lsvls_bringup.bag``). With ``split_if_exists`` a recorder restarted after a
crash records into a new split next to the first bag (``bag_path``_1, _2, ...:
``lsvls_bringup.bag.split_path``), which ``open_bag`` reads together with the first as one
run. With ``use_sim_time`` nothing is taken before the first /clock arrives (the messages
wait in their queues), so that no message is stamped at time 0.
"""

from __future__ import annotations

import importlib
import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from lsvls_bringup.bag import BagWriter, make_qos, next_split
from lsvls_bringup.node_params import RECORDER_SPECS
from lsvls_ros.diagnostics import DiagnosticsReporter
from lsvls_ros.params import declare_parameters
from lsvls_ros.polled import PolledReader, PolledSubscription, ReceiptClock
from lsvls_ros.runner import run_node


def message_class(type_name: str) -> type:
    """'nav_msgs/msg/Odometry' -> the rclpy message class."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


class BagRecorder(Node):
    """Subscribes raw to topics and writes them into a bag."""

    def __init__(self, **kwargs) -> None:
        super().__init__('bag_recorder', **kwargs)
        self.params = declare_parameters(self, RECORDER_SPECS)
        wanted = [t for t in self.params['topics'] if t]
        self._wanted = set(wanted) if wanted else None
        self._exclude = set(self.params['exclude'])
        path = self.params['bag_path']
        if self.params['split_if_exists']:
            path = str(next_split(path))
        self.bag_path = path
        self._writer = BagWriter(path, flush_period_s=self.params['flush_period_s'])
        self._subs: dict[str, PolledSubscription] = {}
        self._types: dict[str, str] = {}
        self._reader = PolledReader(self)
        self._receipts = ReceiptClock()   # DDS receive times onto the node clock
        self.diagnostics = DiagnosticsReporter(self, 'recorder')
        self.create_timer(self.params['discovery_period_s'], self._discover)
        self.create_timer(self.params['poll_period_s'], self._poll)
        self._discover()
        self.get_logger().info(f'recording into {path}')

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._exclude:
                continue
            if self._wanted is not None and topic not in self._wanted:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError):
                self.diagnostics.count('unknown_type_topics')
                continue
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for i in infos)
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for i in infos)
            qos = QoSProfile(depth=self.params['queue_depth'],
                             reliability=(ReliabilityPolicy.RELIABLE if reliable
                                          else ReliabilityPolicy.BEST_EFFORT),
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            self._writer.add_topic(topic, type_name,
                                   make_qos(reliable=reliable, transient_local=latched))
            self._subs[topic] = self._reader.subscribe(cls, topic, qos, raw=True)
            self._types[topic] = type_name
            self.diagnostics.set_value('topics', len(self._subs))

    def _poll(self) -> None:
        """Write every message received since the last poll, in receive order."""
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:     # sim time before the first /clock: keep the messages queued
            return
        self._receipts.tick(now_ns * 1e-9)
        rate = self._receipts.rate
        batch = [(now_ns - round(got.age_s * rate * 1e9), topic, got.msg)
                 for topic, sub in self._subs.items() for got in sub.take()]
        batch.sort(key=lambda m: m[0])
        for t_ns, topic, data in batch:
            self._writer.write(topic, self._types[topic], t_ns, data)
        if batch:
            self.diagnostics.count('messages', len(batch))
            self.diagnostics.set_value(
                'full_takes', sum(sub.full_takes for sub in self._subs.values()))

    def destroy_node(self) -> None:
        """Write what is still queued, close the bag, then the node."""
        try:
            self._poll()
        finally:
            self._writer.close()
            self._reader.destroy()
            super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m lsvls_bringup.recorder_node --ros-args -p bag_path:=...``."""
    return run_node(BagRecorder, executable='recorder', summary=__doc__.splitlines()[0],
                    specs=RECORDER_SPECS, argv=argv, lean=True)


if __name__ == '__main__':
    sys.exit(main())
