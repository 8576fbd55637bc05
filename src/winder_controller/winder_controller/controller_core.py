"""The winder controller without ROS: route follower + watchdog + enable + latency compensation.

Usage (offline or inside the node)::

    core = WinderControllerCore(route)
    core.on_odometry(stamp, x, y, yaw, v_forward, yaw_rate, position_variance, now)
    out = core.tick(now)          # every control period; out.v, out.w -> the winder

Time is float seconds on one clock. Between odometry messages the pose is
predicted forward to ``now`` with the unicycle model (constant v, w over the
age of the odometry, at most the watchdog timeout), which removes the EKF's
output latency from the loop.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from lsvls_core.route import CircularRoute
from winder_controller.control_law import (
    CommandLimits,
    ControlGains,
    ControllingSignals,
    ControlOutput,
    Mode,
    RouteFollower,
)
from winder_controller.watchdog import OdometryWatchdog, WatchdogStatus

#: Field names of the published controlling-signals array, in order.
SIGNAL_FIELDS = ('speed', 'direction', 'acceleration', 'steering_angle', 'yaw_rate',
                 'cross_track_error', 'heading_error', 'mode', 'watchdog_ok')


def predict_pose(x: float, y: float, yaw: float, v: float, w: float,
                 dt: float) -> tuple[float, float, float]:
    """Pose after ``dt`` s on a constant-curvature arc (v m/s, w rad/s), exact."""
    if abs(w * dt) < 1e-9:
        return x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw), yaw
    yaw1 = yaw + w * dt
    r = v / w
    return x + r * (math.sin(yaw1) - math.sin(yaw)), y - r * (math.cos(yaw1) - math.cos(yaw)), \
        yaw1


@dataclass(frozen=True)
class CoreOutput:
    """A tick's result: the control output and the watchdog status."""

    control: ControlOutput
    watchdog: WatchdogStatus

    def signal_array(self) -> list[float]:
        """Values in the order of ``SIGNAL_FIELDS`` (errors NaN-free: 0 when unknown)."""
        s = self.control.signals
        err = self.control.errors
        return [s.speed, s.direction, s.acceleration, s.steering_angle, s.yaw_rate,
                err.cross_track if err else 0.0, err.heading if err else 0.0,
                float(int(self.control.mode)), 1.0 if self.watchdog.ok else 0.0]


class WinderControllerCore:
    """Route following with a safety watchdog and a winding switch (see module doc)."""

    def __init__(self, route: CircularRoute, gains: ControlGains | None = None,
                 limits: CommandLimits | None = None,
                 watchdog: OdometryWatchdog | None = None, *, enabled: bool = True,
                 predict: bool = True, approach_speed: float | None = None,
                 follow_tolerance: float = 0.02) -> None:
        self.follower = RouteFollower(route, gains, limits, approach_speed=approach_speed,
                                      follow_tolerance=follow_tolerance)
        self.watchdog = watchdog or OdometryWatchdog()
        self.enabled = enabled
        self.predict = predict
        self._odom: tuple[float, float, float, float, float, float] | None = None
        self._last_tick: float | None = None
        self._stopped_by_watchdog = False

    @property
    def route(self) -> CircularRoute:
        """The route followed."""
        return self.follower.route

    def set_enabled(self, enabled: bool) -> None:
        """Start (True) or stop (False, decelerating along the route) winding."""
        self.enabled = bool(enabled)

    def on_odometry(self, stamp: float, x: float, y: float, yaw: float, v: float, w: float,
                    position_variance: float, now: float) -> bool:
        """Take one odometry message; returns False when it is refused or not good.

        stamp s; x, y m (``map``); yaw rad; v m/s forward; w rad/s;
        position_variance m^2 = max(cov_xx, cov_yy); now s = arrival time.
        """
        pose = (stamp, x, y, yaw, v, w)
        if not all(math.isfinite(value) for value in pose):
            return False
        good = self.watchdog.feed(stamp, position_variance, now)
        if good:
            self._odom = pose
        return good

    def tick(self, now: float) -> CoreOutput:
        """One control period at clock time ``now`` (s)."""
        dt = 0.0 if self._last_tick is None else now - self._last_tick
        self._last_tick = now
        status = self.watchdog.check(now)
        if not status.ok or self._odom is None:
            self._stopped_by_watchdog = True
            self.follower.reset(0.0, 0.0)
            zero = ControlOutput(0.0, 0.0, ControllingSignals(0.0, 0.0, 0.0, 0.0, 0.0),
                                 Mode.WATCHDOG, None)
            return CoreOutput(zero, status)
        if self._stopped_by_watchdog:
            self._stopped_by_watchdog = False
            dt = 0.0
        stamp, x, y, yaw, v, w = self._odom
        if self.predict:
            age = min(max(now - stamp, 0.0), self.watchdog.timeout)
            x, y, yaw = predict_pose(x, y, yaw, v, w, age)
        out = self.follower.update(dt, x, y, yaw, v, winding=self.enabled)
        return CoreOutput(out, status)
