"""Odometry watchdog: is the latest odometry fresh and certain enough to steer by?

ROS-free; time is float seconds on one clock (the node's ROS clock: system time,
or /clock with use_sim_time). The odometry is *good* when its stamp is at most
``timeout`` old and its horizontal position variance (max of cov_xx, cov_yy,
m^2) is at most ``max_position_variance``. A message with a bad covariance, or
a non-finite one, trips the watchdog at once; the next good message clears it.
The controller checks the watchdog every control period (>= 50 Hz), so the
command is zero within one period (<= 20 ms) after the odometry turns stale.
"""

from __future__ import annotations

from dataclasses import dataclass
import math


@dataclass(frozen=True)
class WatchdogStatus:
    """ok: steer by the odometry; reason: why not ('' when ok); age: s since the stamp."""

    ok: bool
    reason: str
    age: float


class OdometryWatchdog:
    """Tracks the newest odometry stamp and covariance (see the module doc).

    timeout : s (> 0); max_position_variance : m^2 (> 0); future_tolerance : s,
    how far a stamp may lie ahead of the clock before it is refused (clock skew).
    """

    def __init__(self, timeout: float = 0.2, max_position_variance: float = 0.01,
                 future_tolerance: float = 0.05) -> None:
        for name, value in (('timeout', timeout),
                            ('max_position_variance', max_position_variance),
                            ('future_tolerance', future_tolerance)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'odometry watchdog: {name} must be positive, got {value!r}')
        self.timeout = float(timeout)
        self.max_position_variance = float(max_position_variance)
        self.future_tolerance = float(future_tolerance)
        self._stamp: float | None = None
        self._bad_reason = ''
        self.trips = 0
        self._was_ok = False

    @property
    def last_stamp(self) -> float | None:
        """Stamp (s) of the newest accepted message, None before the first."""
        return self._stamp

    def feed(self, stamp: float, position_variance: float, now: float) -> bool:
        """Record one odometry message; returns True when it is good.

        stamp : s, header stamp; position_variance : m^2, max(cov_xx, cov_yy);
        now : s, the clock when it arrived.
        """
        if not math.isfinite(stamp):
            self._bad_reason = 'odometry stamp not finite'
            return False
        if stamp - now > self.future_tolerance:
            self._bad_reason = (f'odometry stamp {stamp - now:.3f} s ahead of the clock '
                                f'(clock mismatch? use_sim_time?)')
            return False
        if not (math.isfinite(position_variance) and position_variance >= 0.0):
            self._bad_reason = 'odometry covariance not finite'
            self._stamp = max(stamp, self._stamp or stamp)
            return False
        if position_variance > self.max_position_variance:
            self._bad_reason = (f'position variance {position_variance:.3g} m^2 above '
                                f'{self.max_position_variance:.3g} m^2')
            self._stamp = max(stamp, self._stamp or stamp)
            return False
        if self._stamp is not None and stamp < self._stamp:
            return False  # out of order: keep the newer one, not an error
        self._stamp = stamp
        self._bad_reason = ''
        return True

    def check(self, now: float) -> WatchdogStatus:
        """Status at clock time ``now`` (s)."""
        if self._stamp is None:
            status = WatchdogStatus(False, self._bad_reason or 'no odometry yet', math.inf)
        else:
            age = now - self._stamp
            if self._bad_reason:
                status = WatchdogStatus(False, self._bad_reason, age)
            elif age > self.timeout:
                status = WatchdogStatus(False, f'odometry stale: {age:.3f} s old > timeout '
                                               f'{self.timeout:.3f} s', age)
            else:
                status = WatchdogStatus(True, '', age)
        if self._was_ok and not status.ok:
            self.trips += 1
        self._was_ok = status.ok
        return status
