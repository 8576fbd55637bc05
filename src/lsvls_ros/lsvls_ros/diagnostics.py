"""A small /diagnostics publisher: counters and values of one component, at 1 Hz."""

from __future__ import annotations

from collections import Counter
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


#: A node whose input waited longer than this on average over a diagnostics period is
#: behind: its status says so (WARN) with its lag.
BEHIND_LAG_S = 0.1


class DiagnosticsReporter:
    """Collects counters (``count``), values (``set_value``) and the lag of the node's
    input (``lag``), and publishes them.

    The status name is ``<node name>: <component>``; ``hardware_id`` names the
    device (for example ``camera_03``). ``lag(seconds)`` takes, per input handled,
    how long it waited (node clock now minus the input's stamp): each publish reports
    ``lag_mean_ms``, ``lag_max_ms`` and ``lagged_inputs`` of the period, and a mean lag
    above ``behind_lag_s`` turns an OK status into WARN 'behind by ... ms'.
    """

    def __init__(self, node: Node, component: str, hardware_id: str = '',
                 period_s: float = 1.0, behind_lag_s: float = BEHIND_LAG_S) -> None:
        self._node = node
        self._name = f'{node.get_name()}: {component}'
        self._hardware_id = hardware_id
        self.counters: Counter[str] = Counter()
        self.values: dict[str, str] = {}
        self.level = OK
        self.message = 'ok'
        self.behind_lag_s = behind_lag_s
        self._lag_sum = 0.0
        self._lag_max = 0.0
        self._lag_n = 0
        self.lag_mean_s = math.nan   # of the last published period
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._timer = node.create_timer(period_s, self.publish)

    def count(self, key: str, amount: int = 1) -> None:
        """Add ``amount`` to counter ``key``."""
        self.counters[key] += amount

    def lag(self, seconds: float) -> None:
        """One input handled ``seconds`` after its stamp (non-finite values are ignored)."""
        if math.isfinite(seconds):
            self._lag_sum += seconds
            self._lag_n += 1
            if seconds > self._lag_max:
                self._lag_max = seconds

    @property
    def behind(self) -> bool:
        """True when the mean lag of the last published period exceeded ``behind_lag_s``."""
        return self.lag_mean_s > self.behind_lag_s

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
        level, message = self.level, self.message
        if self.behind and level == OK:
            level, message = WARN, f'behind by {self.lag_mean_s * 1e3:.0f} ms (mean input lag)'
        return DiagnosticStatus(level=level, name=self._name, message=message,
                                hardware_id=self._hardware_id, values=values)

    def _close_lag_period(self) -> None:
        if self._lag_n:
            self.lag_mean_s = self._lag_sum / self._lag_n
            self.set_value('lag_mean_ms', self.lag_mean_s * 1e3)
            self.set_value('lag_max_ms', self._lag_max * 1e3)
        else:
            self.lag_mean_s = math.nan
        self.set_value('lagged_inputs', self._lag_n)
        self._lag_sum = self._lag_max = 0.0
        self._lag_n = 0

    def publish(self) -> None:
        """Publish one DiagnosticArray now."""
        self._close_lag_period()
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self._pub.publish(msg)


class ThrottledWarnings:
    """Warnings on a node's logger, at most one per key per ``period_s`` (monotonic wall time).

    Checked here before the logger is called: rclpy's ``throttle_duration_sec`` looks up the
    caller's file and line (``inspect``, ``os.path.realpath``) on every call, even a throttled
    one, about 0.3 ms; called per message in a flood of bad input, that alone took 68 % of
    the estimator's time (py-spy, 2,000 malformed messages a second).
    """

    def __init__(self, node: Node, period_s: float = 5.0) -> None:
        self._node = node
        self._period_s = period_s
        self._last: dict[str, float] = {}

    def due(self, key: str, period_s: float | None = None) -> bool:
        """True (and ``key`` marked as logged now) when ``key`` may be logged again."""
        now = time.monotonic()
        period = self._period_s if period_s is None else period_s
        if now - self._last.get(key, -math.inf) < period:
            return False
        self._last[key] = now
        return True

    def warn(self, key: str, text, period_s: float | None = None) -> bool:
        """Log ``text`` (a string, or a callable that makes it) unless ``key`` was logged
        less than the period ago; True if logged.
        """
        if not self.due(key, period_s):
            return False
        self._node.get_logger().warning(text() if callable(text) else text)
        return True


class TopicDrops:
    """Inputs dropped per topic, reported on /diagnostics with the nodes publishing there.

    rclpy's message info does not name the sender of a message, so for each topic with new
    drops in a period the reporter asks the graph who publishes on it
    (``get_publishers_info_by_topic``, once per topic and period) and sets
    ``<key>_dropped`` (all reasons, since the start) and ``<key>_publishers`` on the
    component's diagnostics. ``report`` returns one line per such topic for the status
    message.
    """

    def __init__(self, node: Node, diag: DiagnosticsReporter) -> None:
        self._node = node
        self._diag = diag
        self._total: Counter[str] = Counter()
        self._reported: Counter[str] = Counter()
        self._topics: dict[str, str] = {}

    def add(self, key: str, topic: str, count: int = 1) -> None:
        """``count`` inputs of ``topic`` dropped; ``key`` names it in the diagnostics."""
        if count > 0:
            self._total[key] += count
            self._topics[key] = topic

    def total(self, key: str) -> int:
        """Inputs dropped on ``key``'s topic since the start."""
        return self._total[key]

    def report(self) -> list[str]:
        """Set the values of the topics with drops since the last call; their lines."""
        lines = []
        for key, total in sorted(self._total.items()):
            fresh = total - self._reported[key]
            if not fresh:
                continue
            self._reported[key] = total
            topic = self._topics[key]
            names = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                            for i in self._node.get_publishers_info_by_topic(topic)})
            self._diag.set_value(f'{key}_dropped', total)
            self._diag.set_value(f'{key}_publishers', ', '.join(names))
            lines.append(f'{topic}: {fresh} (publishers {", ".join(names) or "none"})')
        return lines
