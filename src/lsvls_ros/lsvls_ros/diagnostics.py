"""A small /diagnostics publisher: counters and values of one component, at 1 Hz."""

from __future__ import annotations

from collections import Counter
import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


class DiagnosticsReporter:
    """Collects counters (``count``) and values (``set_value``) and publishes them.

    The status name is ``<node name>: <component>``; ``hardware_id`` names the
    device (for example ``camera_03``).
    """

    def __init__(self, node: Node, component: str, hardware_id: str = '',
                 period_s: float = 1.0) -> None:
        self._node = node
        self._name = f'{node.get_name()}: {component}'
        self._hardware_id = hardware_id
        self.counters: Counter[str] = Counter()
        self.values: dict[str, str] = {}
        self.level = OK
        self.message = 'ok'
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._timer = node.create_timer(period_s, self.publish)

    def count(self, key: str, amount: int = 1) -> None:
        """Add ``amount`` to counter ``key``."""
        self.counters[key] += amount

    def set_value(self, key: str, value: object) -> None:
        """Report ``key`` = ``value`` (formatted with str, floats to 6 significant digits)."""
        self.values[key] = f'{value:.6g}' if isinstance(value, float) else str(value)

    def set_status(self, level: int, message: str) -> None:
        """Overall level (OK/WARN/ERROR/STALE) and message."""
        self.level = level
        self.message = message

    def status(self) -> DiagnosticStatus:
        """The current DiagnosticStatus."""
        values = [KeyValue(key=k, value=str(v)) for k, v in sorted(self.counters.items())]
        values += [KeyValue(key=k, value=v) for k, v in sorted(self.values.items())]
        return DiagnosticStatus(level=self.level, name=self._name, message=self.message,
                                hardware_id=self._hardware_id, values=values)

    def publish(self) -> None:
        """Publish one DiagnosticArray now."""
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._pub.publish(msg)


class ThrottledWarnings:
    """Warnings on a node's logger, at most one per key per ``period_s`` of node time."""

    def __init__(self, node: Node, period_s: float = 5.0) -> None:
        self._node = node
        self._period_s = period_s
        self._last: dict[str, float] = {}

    def warn(self, key: str, text: str, period_s: float | None = None) -> bool:
        """Log ``text`` unless ``key`` was logged less than the period ago; True if logged."""
        now = self._node.get_clock().now().nanoseconds * 1e-9
        period = self._period_s if period_s is None else period_s
        if now - self._last.get(key, -math.inf) < period:
            return False
        self._last[key] = now
        self._node.get_logger().warning(text)
        return True
