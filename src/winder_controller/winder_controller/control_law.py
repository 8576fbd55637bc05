"""Route following for the winder: a nonlinear circular-path law with limits.

ROS-free. World frame ``map``; metres, radians, seconds. The route is a
``lsvls_core.route.CircularRoute`` driven counter-clockwise (seen from above)
at ``route.speed`` = 2 pi R / lap_period.

The law (a vector-field path follower for a circle; Nelson et al., "Vector field
path following for miniature air vehicles", IEEE T-RO 2007, with the course
replaced by the heading of a non-skidding vehicle). With rho, phi the polar
coordinates of P about the route centre, e = rho - R the cross-track error
(positive outside) and k the field gain, the desired heading is::

    chi_d = phi + pi/2 + atan(k e / R)

(the tangent, tilted towards the circle by up to 90 degrees: from far away the
winder heads for the centre, from inside it heads out). The yaw-rate command is
feedforward of the field's rate of change along the motion plus heading feedback::

    w = d(chi_d)/dt + k_theta * wrap(chi_d - yaw)
    d(chi_d)/dt = phi' + (k / R) rho' / (1 + (k e / R)^2)
    phi' = v sin(yaw - phi) / rho,   rho' = v cos(yaw - phi)

On the route (e = 0, heading tangent) this is the curvature feedforward
w = v / R. Without saturation yaw - chi_d decays as exp(-k_theta t) and then
e' = -v sin(atan(k e / R)), so e -> 0 monotonically from any start other than
the centre itself: the same law is the "first phase" that drives onto the route.
Linearised on the route the cross-track error decays with the time constant
R / (k v) (4.1 s at the defaults k = 0.7, R = 2 m, v = 0.70 m/s). The gains are
low on purpose: the loop closes through the estimator (its odometry is 30-200 ms
behind the winder on a loaded host and smoothed by a stiff constant-jerk model);
with k = 2.5, k_theta = 3 it fell into a limit cycle of the yaw rate (docs).

The commands are then limited: |w| <= max_yaw_rate and |w| <= |v| tan(d_max) / L
(the bicycle model's steering limit), and both v and w are rate-limited by the
acceleration limits. The paper's "controlling signals" (speed, direction,
acceleration, steering angle) are derived from the limited command with the
bicycle model (``ControllingSignals``).
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math

from lsvls_core.config import require_positive
from lsvls_core.markers import wrap_angle
from lsvls_core.route import CircularRoute


@dataclass(frozen=True)
class ControlGains:
    """Gains of the circular-path law.

    field_gain : k, dimensionless; approach angle atan(k e / R) (> 0)
    heading_gain : k_theta, 1/s; heading-error feedback (> 0). For a stable
        cascade keep k_theta above k v / R (the lateral rate), default 1.0
        against 0.245 1/s.
    """

    field_gain: float = 0.7
    heading_gain: float = 1.0

    def __post_init__(self) -> None:
        require_positive('control gains', 'field_gain', self.field_gain)
        require_positive('control gains', 'heading_gain', self.heading_gain)


@dataclass(frozen=True)
class CommandLimits:
    """Limits the controller imposes on its own commands.

    max_speed : m/s (> 0); max_acceleration : m/s^2 (> 0); max_yaw_rate : rad/s (> 0);
    max_yaw_acceleration : rad/s^2 (> 0); wheelbase : m, bicycle-model distance
    from the rear axle (P) to the steered axle (> 0); max_steering_angle : rad,
    in (0, pi/2).
    """

    max_speed: float = 1.0
    max_acceleration: float = 0.25
    max_yaw_rate: float = 1.0
    max_yaw_acceleration: float = 0.5
    wheelbase: float = 0.5
    max_steering_angle: float = 0.6

    def __post_init__(self) -> None:
        for name in ('max_speed', 'max_acceleration', 'max_yaw_rate', 'max_yaw_acceleration',
                     'wheelbase', 'max_steering_angle'):
            require_positive('command limits', name, getattr(self, name))
        if self.max_steering_angle >= 0.5 * math.pi:
            raise ValueError('command limits: max_steering_angle must be below pi/2')

    def max_yaw_rate_at(self, speed: float) -> float:
        """Largest |w| (rad/s) allowed at forward speed ``speed`` (m/s)."""
        return min(self.max_yaw_rate,
                   abs(speed) * math.tan(self.max_steering_angle) / self.wheelbase)


@dataclass(frozen=True)
class TrackingErrors:
    """Errors of a pose relative to the route.

    cross_track : m, rho - R (positive outside the circle)
    heading : rad, wrap(yaw - route tangent) in (-pi, pi]
    azimuth : rad, phi of P about the centre in (-pi, pi]
    rho : m, distance of P from the centre
    """

    cross_track: float
    heading: float
    azimuth: float
    rho: float


def route_errors(route: CircularRoute, x: float, y: float, yaw: float) -> TrackingErrors:
    """Cross-track and heading error of the pose (x m, y m, yaw rad) against ``route``."""
    dx, dy = x - route.centre_x, y - route.centre_y
    rho = math.hypot(dx, dy)
    phi = math.atan2(dy, dx)
    return TrackingErrors(rho - route.radius, float(wrap_angle(yaw - phi - 0.5 * math.pi)),
                          phi, rho)


def circular_path_law(route: CircularRoute, gains: ControlGains, x: float, y: float,
                      yaw: float, v: float) -> tuple[float, TrackingErrors]:
    """Unlimited yaw-rate command (rad/s) of the law (module doc) and the errors.

    (x, y) m and yaw rad: pose of P in ``map``; v m/s: the forward speed used
    for the feedforward (the measured one, or the command when it is unknown).
    Near the centre (rho < 5 % of R) rho is floored so the command stays finite.
    """
    err = route_errors(route, x, y, yaw)
    radius = route.radius
    rho = max(err.rho, 0.05 * radius)
    phi = err.azimuth
    scaled = gains.field_gain * err.cross_track / radius
    chi_d = phi + 0.5 * math.pi + math.atan(scaled)
    rel = yaw - phi
    phi_dot = v * math.sin(rel) / rho
    rho_dot = v * math.cos(rel)
    chi_dot = phi_dot + gains.field_gain / radius * rho_dot / (1.0 + scaled * scaled)
    w = chi_dot + gains.heading_gain * float(wrap_angle(chi_d - yaw))
    return w, err


class Mode(enum.IntEnum):
    """Controller mode, as published in the controlling signals."""

    STOPPED = 0      #: winding disabled and the command is zero
    APPROACH = 1     #: driving onto the route
    FOLLOW = 2       #: on the route, within the follow tolerances
    STOPPING = 3     #: winding disabled, decelerating along the route
    WATCHDOG = 4     #: odometry stale or too uncertain: zero command


@dataclass(frozen=True)
class ControllingSignals:
    """The paper's controlling signals for a real winder interface (bicycle model).

    speed : m/s, |v| >= 0
    direction : +1 forward, -1 reverse, 0 standing
    acceleration : m/s^2, commanded dv/dt along the body x axis
    steering_angle : rad, front-wheel angle, positive = left; atan(L w / v), 0 at rest
    yaw_rate : rad/s, the commanded w (for a differential-drive winder)
    """

    speed: float
    direction: float
    acceleration: float
    steering_angle: float
    yaw_rate: float

    @classmethod
    def from_command(cls, v: float, w: float, acceleration: float,
                     wheelbase: float) -> ControllingSignals:
        """Signals of the command (v m/s, w rad/s, dv/dt m/s^2) for wheelbase L (m)."""
        if abs(v) < 1e-6:
            return cls(0.0, 0.0, acceleration, 0.0, w)
        return cls(abs(v), math.copysign(1.0, v), acceleration, math.atan(wheelbase * w / v), w)


@dataclass(frozen=True)
class ControlOutput:
    """One controller decision: the command, its signals, the mode and the errors."""

    v: float
    w: float
    signals: ControllingSignals
    mode: Mode
    errors: TrackingErrors | None


def _toward(value: float, target: float, step: float) -> float:
    return value + min(max(target - value, -step), step)


class RouteFollower:
    """Stateful route follower: the law, the mode, the limits and the rate limiters.

    ``update(dt, ...)`` is called once per control period with the (latency
    compensated) pose; ``reset`` forgets the previous command (after a watchdog
    stop, so that the resume ramps up from zero).
    """

    def __init__(self, route: CircularRoute, gains: ControlGains | None = None,
                 limits: CommandLimits | None = None, *, approach_speed: float | None = None,
                 follow_tolerance: float = 0.02, follow_heading_tolerance: float = 0.05
                 ) -> None:
        self.route = route
        self.gains = gains or ControlGains()
        self.limits = limits or CommandLimits()
        if route.speed > self.limits.max_speed:
            raise ValueError(f'route follower: the route speed {route.speed:.4g} m/s '
                             f'(2 pi R / lap_period) exceeds max_speed '
                             f'{self.limits.max_speed:.4g} m/s')
        if route.angular_rate > self.limits.max_yaw_rate_at(route.speed):
            raise ValueError(f'route follower: the route yaw rate {route.angular_rate:.4g} '
                             f'rad/s exceeds the yaw-rate or steering limit')
        self.approach_speed = route.speed if approach_speed is None else approach_speed
        require_positive('route follower', 'approach_speed', self.approach_speed)
        if self.approach_speed > self.limits.max_speed:
            raise ValueError('route follower: approach_speed exceeds max_speed')
        require_positive('route follower', 'follow_tolerance', follow_tolerance)
        require_positive('route follower', 'follow_heading_tolerance', follow_heading_tolerance)
        self.follow_tolerance = follow_tolerance
        self.follow_heading_tolerance = follow_heading_tolerance
        self.mode = Mode.APPROACH
        self._v = 0.0
        self._w = 0.0

    @property
    def command(self) -> tuple[float, float]:
        """The last command (v m/s, w rad/s)."""
        return self._v, self._w

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        """Set the rate limiters' memory (the command the next update ramps from)."""
        self._v, self._w = float(v), float(w)

    def _update_mode(self, err: TrackingErrors) -> None:
        tol, tol_h = self.follow_tolerance, self.follow_heading_tolerance
        if self.mode == Mode.FOLLOW:
            if abs(err.cross_track) > 5.0 * tol or abs(err.heading) > 5.0 * tol_h:
                self.mode = Mode.APPROACH
        elif abs(err.cross_track) < tol and abs(err.heading) < tol_h:
            self.mode = Mode.FOLLOW
        elif self.mode != Mode.APPROACH:
            self.mode = Mode.APPROACH

    def update(self, dt: float, x: float, y: float, yaw: float, v_measured: float | None = None,
               *, winding: bool = True) -> ControlOutput:
        """One control period of ``dt`` s from the pose (x m, y m, yaw rad) of P.

        ``v_measured`` (m/s) feeds the law's feedforward (None or non-finite: the
        last command). With ``winding`` False the speed target is zero
        (decelerate along the route at the acceleration limit, then stand).
        """
        lim = self.limits
        dt = min(max(float(dt), 0.0), 0.2)
        v_ff = v_measured if v_measured is not None and math.isfinite(v_measured) else self._v
        w_raw, err = circular_path_law(self.route, self.gains, x, y, yaw, v_ff)
        self._update_mode(err)
        if winding:
            target_v = self.route.speed if self.mode == Mode.FOLLOW else self.approach_speed
        else:
            target_v = 0.0
        v_prev = self._v
        v = _toward(v_prev, target_v, lim.max_acceleration * dt)
        w_cap = lim.max_yaw_rate_at(v)
        w_target = min(max(w_raw, -w_cap), w_cap)
        w = _toward(self._w, w_target, lim.max_yaw_acceleration * dt)
        w = min(max(w, -w_cap), w_cap)
        self._v, self._w = v, w
        accel = (v - v_prev) / dt if dt > 0.0 else 0.0
        mode = self.mode
        if not winding:
            mode = Mode.STOPPING if v != 0.0 else Mode.STOPPED
        return ControlOutput(v, w, ControllingSignals.from_command(v, w, accel, lim.wheelbase),
                             mode, err)
