"""Plays a rosbag2 back into the graph with its original timing.

Options (parameters): ``time_scale`` (time factor), ``start_offset_s`` (s skipped from
the start), ``loop``, ``topics`` (selection; all by default), ``publish_clock`` (publish
/clock from the bag time, for use_sim_time consumers), ``remap_prefix`` (publish
under a prefix, e.g. /replay, so that a live graph is not disturbed). Messages
are published as the stored CDR bytes. A truncated bag plays up to the cut.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from lsvls_bringup.bag import open_bag
from lsvls_bringup.node_params import PLAYER_SPECS
from lsvls_bringup.recorder_node import message_class
from lsvls_ros.conversions import seconds_to_stamp
from lsvls_ros.params import declare_parameters
from lsvls_ros.runner import run_node

LATCHED_TOPIC_SUFFIXES = ('/camera_info', '/enable', '/camera_scheduler/active', '/helix')



class BagPlayer(Node):
    """Publishes a bag's messages at their recorded times (scaled by ``time_scale``)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('bag_player', **kwargs)
        self.params = declare_parameters(self, PLAYER_SPECS)
        contents = open_bag(self.params['bag_path'])
        if contents.truncated:
            self.get_logger().warning(f'truncated bag: {contents.problem}; playing the '
                                      f'{len(contents.messages)} readable messages')
        selection = {t for t in self.params['topics'] if t}
        self._messages = [m for m in contents.messages
                          if (not selection or m.topic in selection)]
        if self._messages:
            t0 = self._messages[0].t_ns + int(self.params['start_offset_s'] * 1e9)
            self._messages = [m for m in self._messages if m.t_ns >= t0]
        self._pubs = {}
        prefix = self.params['remap_prefix'].rstrip('/')
        for msg in self._messages:
            if msg.topic in self._pubs:
                continue
            latched = msg.topic.endswith(LATCHED_TOPIC_SUFFIXES)
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            self._pubs[msg.topic] = self.create_publisher(message_class(msg.msgtype),
                                                          prefix + msg.topic, qos)
        self._clock_pub = (self.create_publisher(Clock, '/clock', 10)
                           if self.params['publish_clock'] else None)
        self._index = 0
        self.finished = not self._messages
        self._waiting = self.params['wait_for_subscribers'] > 0
        self._wait_start = time.monotonic()
        self._restart()
        self.create_timer(0.001, self._tick)

    def _restart(self) -> None:
        self._index = 0
        self._wall0 = time.monotonic()
        self._bag0 = self._messages[0].t_ns if self._messages else 0

    def _ready(self) -> bool:
        need = self.params['wait_for_subscribers']
        if all(p.get_subscription_count() >= need for p in self._pubs.values()):
            return True
        return time.monotonic() - self._wait_start > self.params['wait_timeout_s']

    def _tick(self) -> None:
        if self.finished:
            return
        if self._waiting:
            if not self._ready():
                return
            self._waiting = False
            self._restart()
        bag_now = self._bag0 + (time.monotonic() - self._wall0) * self.params['time_scale'] * 1e9
        while self._index < len(self._messages) and self._messages[self._index].t_ns <= bag_now:
            msg = self._messages[self._index]
            self._pubs[msg.topic].publish(msg.data)
            self._index += 1
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=seconds_to_stamp(bag_now * 1e-9)))
        if self._index >= len(self._messages):
            if self.params['loop']:
                self._restart()
            else:
                self.finished = True
                self.get_logger().info(f'played {len(self._messages)} messages')
                if self.params['exit_at_end']:
                    raise SystemExit(0)


def main(argv: list[str] | None = None) -> int:
    """Entry point: ``python -m lsvls_bringup.player_node --ros-args -p bag_path:=...``."""
    try:
        return run_node(BagPlayer, executable='player', summary=__doc__.splitlines()[0],
                        specs=PLAYER_SPECS, argv=argv)
    except SystemExit as exc:
        return int(exc.code or 0)


if __name__ == '__main__':
    sys.exit(main())
