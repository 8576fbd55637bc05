"""Subscriptions read in batches from the owner's timer instead of one callback per message.

Each message a process receives from another process costs it two thread wake-ups (the DDS
receive thread, then the executor) and, on a small machine, most of that cost is the wake-up
itself: 100 Odometry messages a second cost a subscriber 5.4 % of one core with a callback
each, and 2.9 % when a 20 Hz timer takes them in batches (``docs/performance.md``). A node
that acts at a fixed rate (the controller's tick, the scheduler's decision, the recorder's
flush, the visualisation) therefore reads its inputs with a :class:`PolledReader`:

* the subscriptions live on a hidden helper node (``_<owner>_reader``, no parameter services,
  no rosout) that no executor spins, so a message wakes nobody but the DDS receive thread;
* the owner calls :meth:`PolledSubscription.take` from its own timer and gets every message
  received since the last call, oldest first, each with its DDS receive time;
* the queue is the QoS history: KEEP_LAST ``depth`` messages per topic; a burst or a flood
  beyond it drops the oldest (a take that finds the queue full is counted in
  :attr:`PolledSubscription.full_takes`), never grows memory and never starves the executor.

Topic names are resolved (namespace, remappings) by the owner node, so a polled topic is
remapped exactly like one of the owner's own subscriptions.
"""

from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile


@dataclass
class Received:
    """One message taken from a polled subscription.

    ``received_ns``: the DDS receive time on the system clock (ns since the epoch);
    ``age_s``: seconds between that receipt and the :meth:`PolledSubscription.take` that
    returned it (the owner subtracts it from its own clock's ``now`` to get the receipt on
    its clock, sim time included to within ``age_s`` times the real-time factor's error).
    """

    msg: Any
    received_ns: int
    age_s: float


class PolledSubscription:
    """One subscription of a :class:`PolledReader` (create it with ``reader.subscribe``)."""

    def __init__(self, reader: Node, msg_type: type, topic: str, qos: QoSProfile,
                 raw: bool) -> None:
        self.topic = topic
        self.msg_type = msg_type
        self.raw = raw
        self._sub = reader.create_subscription(msg_type, topic, _never_called, qos, raw=raw)
        self.depth = int(qos.depth)
        #: takes that found the queue full: older messages may have been dropped before them
        self.full_takes = 0
        self.taken = 0

    def take(self, limit: int = 100_000) -> list[Received]:
        """Every message received since the last take (at most ``limit``), oldest first."""
        out: list[Received] = []
        handle = self._sub.handle
        now_ns = time.time_ns()
        with handle:
            while len(out) < limit:
                got = handle.take_message(self.msg_type, self.raw)
                if got is None:
                    break
                msg, info = got
                received = int(info.get('received_timestamp') or now_ns)
                out.append(Received(msg, received, max(0.0, (now_ns - received) * 1e-9)))
        if self.depth and len(out) >= self.depth:
            self.full_takes += 1
        self.taken += len(out)
        return out

    def latest(self) -> Received | None:
        """The newest message received since the last take (the older ones are dropped)."""
        got = self.take()
        return got[-1] if got else None

    def publisher_count(self) -> int:
        """Publishers matched on this topic."""
        return self._sub.get_publisher_count()


class ReceiptClock:
    """Moves DDS receive times onto a node's clock: ``now - age_s * rate``.

    ``rate`` is the node clock's seconds per wall second over the last interval between
    two :meth:`tick` calls: 1 on system time; the simulator's real-time factor on /clock
    (``use_sim_time``), so that a message taken late on a slowed simulated clock is not
    dated too early.
    """

    def __init__(self) -> None:
        self._last: tuple[float, float] | None = None   # (wall s, node s)
        self.rate = 1.0

    def tick(self, node_now_s: float) -> None:
        """Record the node clock at a poll (call once per poll, before :meth:`receipt`)."""
        wall = time.time()
        if self._last is not None:
            d_wall, d_node = wall - self._last[0], node_now_s - self._last[1]
            if d_wall > 1e-3 and 0.0 <= d_node:
                self.rate = min(max(d_node / d_wall, 0.0), 10.0)
        self._last = (wall, node_now_s)

    def receipt(self, node_now_s: float, age_s: float) -> float:
        """The node-clock time (s) of a receipt ``age_s`` wall seconds before ``now``."""
        return node_now_s - age_s * self.rate


def _never_called(_msg: Any) -> None:  # the reader node is never spun
    raise AssertionError('a polled subscription has no callback')


class PolledReader:
    """The hidden, never-spun node that holds an owner's polled subscriptions.

    Call :meth:`destroy` from the owner's ``destroy_node``.
    """

    def __init__(self, owner: Node) -> None:
        self._owner = owner
        self.node = Node(f'_{owner.get_name()}_reader', namespace=owner.get_namespace(),
                         context=owner.context, enable_rosout=False,
                         start_parameter_services=False, use_global_arguments=False)
        self.subscriptions: list[PolledSubscription] = []

    def subscribe(self, msg_type: type, topic: str, qos: QoSProfile, *,
                  raw: bool = False) -> PolledSubscription:
        """A polled subscription to ``topic`` (resolved by the owner: namespace, remaps)."""
        name = self._owner.resolve_topic_name(topic)
        sub = PolledSubscription(self.node, msg_type, name, qos, raw)
        self.subscriptions.append(sub)
        return sub

    def unsubscribe(self, sub: PolledSubscription) -> None:
        """Destroy one subscription of this reader (its queued messages are dropped)."""
        self.subscriptions.remove(sub)
        self.node.destroy_subscription(sub._sub)

    def destroy(self) -> None:
        """Destroy the hidden node and its subscriptions."""
        self.node.destroy_node()
