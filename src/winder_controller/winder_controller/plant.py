"""The filament winder as a plant: unicycle kinematics, limits, actuator lag, fibre helix.

ROS-free (numpy only). World frame ``map`` (REP 103/105): metres, radians, z up.
The winder's reference point is P, the midpoint of the rear markers p1 and p2
(``lsvls_core.markers``); its heading ``yaw`` is the direction P -> p3.

Model (state x, y, z, yaw, v, w; inputs the commanded forward speed ``cmd_v``
and yaw rate ``cmd_w``)::

    x' = v cos(yaw)        y' = v sin(yaw)        z' = 0        yaw' = w
    v' = sat_a((sat_V(cmd_v) - v) / tau)          (|v'| <= max_acceleration)
    w' = sat_b((sat_W(cmd_w) - w) / tau)          (|w'| <= max_yaw_acceleration)

``sat_V`` clips the command to [-max_reverse_speed, max_speed] and ``sat_W`` to
[-max_yaw_rate, max_yaw_rate]; ``tau`` is the first-order actuator lag. The
step is split in sub-steps of at most ``max_substep`` seconds; in each one the
rate-limited lag is solved exactly (exponential approach, clipped to the rate
limit) and the pose is integrated with a 4th-order (Simpson/RK4) rule along the
linear speed profile, the yaw in closed form.

The mandrel rises at ``mandrel_rise_rate`` (m/s) while the winder circles it.
The fibre is laid at the winder's position at the height ``lay_height``; a piece
laid at time t_i is carried up by the mandrel, so at time T it is at height
``lay_height + rise_rate * (T - t_i)``: the laid fibre is a helix of pitch
``rise_rate * lap_period`` (the paper's Figure 6a).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import math

import numpy as np

from lsvls_core.config import require_positive
from lsvls_core.markers import MarkerLayout, wrap_angle
from lsvls_core.route import CircularRoute


@dataclass(frozen=True)
class PlantLimits:
    """Physical limits and actuator lag of the winder.

    Attributes
    ----------
    max_speed : float, m/s, forward speed limit (> 0)
    max_reverse_speed : float, m/s, reverse speed limit (>= 0; 0 = cannot reverse)
    max_acceleration : float, m/s^2, |dv/dt| limit (> 0)
    max_yaw_rate : float, rad/s, |w| limit (> 0)
    max_yaw_acceleration : float, rad/s^2, |dw/dt| limit (> 0)
    time_constant : float, s, first-order lag of speed and yaw rate (>= 0; 0 = no lag,
        the velocities then move at their rate limits towards the command)
    """

    max_speed: float = 1.5
    max_reverse_speed: float = 0.5
    max_acceleration: float = 1.0
    max_yaw_rate: float = 1.5
    max_yaw_acceleration: float = 4.0
    time_constant: float = 0.05

    def __post_init__(self) -> None:
        for name in ('max_speed', 'max_acceleration', 'max_yaw_rate', 'max_yaw_acceleration'):
            require_positive('winder plant', name, getattr(self, name))
        require_positive('winder plant', 'max_reverse_speed', self.max_reverse_speed,
                         allow_zero=True)
        require_positive('winder plant', 'time_constant', self.time_constant, allow_zero=True)


@dataclass(frozen=True)
class WinderState:
    """The winder's true state at time ``t``.

    t : s; x, y, z : m, position of P in ``map``; yaw : rad, continuous (not
    wrapped, like ``CircularRoute.state_at``); v : m/s, forward speed (body x);
    w : rad/s, yaw rate.
    """

    t: float
    x: float
    y: float
    z: float
    yaw: float
    v: float
    w: float

    @property
    def vx(self) -> float:
        """World-frame velocity x, m/s."""
        return self.v * math.cos(self.yaw)

    @property
    def vy(self) -> float:
        """World-frame velocity y, m/s."""
        return self.v * math.sin(self.yaw)

    @property
    def yaw_wrapped(self) -> float:
        """Yaw wrapped to (-pi, pi], rad."""
        return float(wrap_angle(self.yaw))

    def as_array(self) -> np.ndarray:
        """(7,) float64: t, x, y, z, yaw, v, w."""
        return np.array([self.t, self.x, self.y, self.z, self.yaw, self.v, self.w])


@dataclass(frozen=True)
class MandrelModel:
    """The rising mandrel and the sampling of the fibre helix.

    rise_rate : m/s, vertical speed of the mandrel (>= 0)
    lay_height : m, world height at which the fibre leaves the winder (None = winder z)
    sample_period : s, spacing in time of the recorded helix points (> 0)
    max_points : int, helix points kept (oldest dropped first, >= 2)
    """

    rise_rate: float = 0.005
    lay_height: float | None = None
    sample_period: float = 0.05
    max_points: int = 4000

    def __post_init__(self) -> None:
        require_positive('winder plant', 'mandrel rise_rate', self.rise_rate, allow_zero=True)
        require_positive('winder plant', 'helix sample_period', self.sample_period)
        if self.lay_height is not None and not math.isfinite(self.lay_height):
            raise ValueError('winder plant: lay_height must be finite')
        if not (isinstance(self.max_points, int) and self.max_points >= 2):
            raise ValueError(f'winder plant: helix max_points must be an int >= 2, '
                             f'got {self.max_points!r}')


def _lag_update(value: float, command: float, tau: float, rate_limit: float,
                h: float) -> float:
    """One sub-step ``h`` (s) of the rate-limited first-order lag (exact in each regime)."""
    if tau > 0.0:
        delta = (command - value) * -math.expm1(-h / tau)
    else:
        delta = command - value
    limit = rate_limit * h
    return value + min(max(delta, -limit), limit)


@dataclass
class WinderPlant:
    """Fixed-step simulation of the winder (see the module doc for the model).

    Construct directly from an initial state, or with ``on_route``. ``step`` is
    the only mutator; it is deterministic (no noise) and uses float seconds.
    """

    limits: PlantLimits = field(default_factory=PlantLimits)
    layout: MarkerLayout = field(default_factory=MarkerLayout)
    mandrel: MandrelModel = field(default_factory=MandrelModel)
    initial: WinderState = field(
        default_factory=lambda: WinderState(0.0, 2.0, 0.0, 0.3, 0.5 * math.pi, 0.0, 0.0))
    max_substep: float = 0.001

    def __post_init__(self) -> None:
        require_positive('winder plant', 'max_substep', self.max_substep)
        values = self.initial.as_array()
        if not np.all(np.isfinite(values)):
            raise ValueError(f'winder plant: initial state must be finite, got {values}')
        self._t, self._x, self._y, self._z, self._yaw, self._v, self._w = map(float, values)
        self._cmd = (0.0, 0.0)
        self._lay_z = self.mandrel.lay_height if self.mandrel.lay_height is not None \
            else self._z
        self._helix: deque[tuple[float, float, float]] = deque(maxlen=self.mandrel.max_points)
        self._helix.append((self._t, self._x, self._y))
        self._next_sample = self._t + self.mandrel.sample_period
        self._distance = 0.0

    @classmethod
    def on_route(cls, route: CircularRoute, *, azimuth: float | None = None,
                 speed: float = 0.0, t0: float = 0.0, **kwargs: object) -> WinderPlant:
        """A plant starting on ``route`` at ``azimuth`` (rad; None = route.start_azimuth).

        Heading is the route tangent (counter-clockwise), forward speed ``speed``
        (m/s) with the matching yaw rate speed / radius, height route.height.
        """
        phi = route.start_azimuth if azimuth is None else float(azimuth)
        state = WinderState(t0, route.centre_x + route.radius * math.cos(phi),
                            route.centre_y + route.radius * math.sin(phi), route.height,
                            phi + 0.5 * math.pi, speed, speed / route.radius)
        return cls(initial=state, **kwargs)  # type: ignore[arg-type]

    # ------------------------------------------------------------ accessors
    @property
    def state(self) -> WinderState:
        """The current true state."""
        return WinderState(self._t, self._x, self._y, self._z, self._yaw, self._v, self._w)

    @property
    def time(self) -> float:
        """Current plant time, s."""
        return self._t

    @property
    def command(self) -> tuple[float, float]:
        """The last command applied after saturation: (v m/s, w rad/s)."""
        return self._cmd

    @property
    def distance_travelled(self) -> float:
        """Path length driven by P since the start, m (reverse counts positive)."""
        return self._distance

    def markers(self) -> np.ndarray:
        """(3, 3) float64 world positions of p1, p2, p3 (rows), metres, frame ``map``."""
        return self.layout.world_points(self._x, self._y, self._z, self._yaw)

    def mandrel_height(self) -> float:
        """How far the mandrel has risen since the plant started, m."""
        return self.mandrel.rise_rate * (self._t - self.initial.t)

    def helix_points(self, *, mandrel_frame: bool = False) -> np.ndarray:
        """(N, 3) float64 points of the laid fibre, oldest first, metres.

        World frame ``map`` by default (each point raised by the mandrel since it
        was laid, the newest at ``lay_height``); with ``mandrel_frame`` the points
        are fixed to the mandrel (z = lay height minus the mandrel's rise at lay
        time, i.e. relative to the mandrel at the start).
        """
        if not self._helix:
            return np.zeros((0, 3))
        data = np.array(self._helix, dtype=float)
        if mandrel_frame:
            z = self._lay_z - self.mandrel.rise_rate * (data[:, 0] - self.initial.t)
        else:
            z = self._lay_z + self.mandrel.rise_rate * (self._t - data[:, 0])
        return np.column_stack([data[:, 1], data[:, 2], z])

    def helix_stamps(self) -> np.ndarray:
        """(N,) float64 lay times (s) of the ``helix_points`` rows."""
        return np.array([item[0] for item in self._helix], dtype=float)

    # ------------------------------------------------------------ dynamics
    def saturate(self, cmd_v: float, cmd_w: float) -> tuple[float, float]:
        """Clip a command to the speed and yaw-rate limits."""
        lim = self.limits
        v = min(max(float(cmd_v), -lim.max_reverse_speed), lim.max_speed)
        w = min(max(float(cmd_w), -lim.max_yaw_rate), lim.max_yaw_rate)
        return v, w

    def step(self, dt: float, cmd_v: float, cmd_w: float) -> WinderState:
        """Advance by ``dt`` seconds holding the command (cmd_v m/s, cmd_w rad/s).

        Raises ValueError on a negative or non-finite ``dt`` or a non-finite
        command (the caller decides what a bad command means; the simulator node
        counts it and applies zero). ``dt == 0`` only latches the command.
        """
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f'winder plant: dt must be finite and >= 0, got {dt!r}')
        if not (math.isfinite(cmd_v) and math.isfinite(cmd_w)):
            raise ValueError(f'winder plant: command must be finite, got ({cmd_v}, {cmd_w})')
        vc, wc = self.saturate(cmd_v, cmd_w)
        self._cmd = (vc, wc)
        if dt == 0.0:
            return self.state
        count = max(1, math.ceil(dt / self.max_substep - 1e-9))
        h = dt / count
        lim = self.limits
        t_start = self._t
        for k in range(count):
            v0, w0 = self._v, self._w
            v1 = _lag_update(v0, vc, lim.time_constant, lim.max_acceleration, h)
            w1 = _lag_update(w0, wc, lim.time_constant, lim.max_yaw_acceleration, h)
            # speed and yaw rate linear over the sub-step: yaw exact (quadratic),
            # position by Simpson's rule (= RK4 for this time-only right-hand side).
            yaw0 = self._yaw
            yaw_m = yaw0 + 0.5 * h * w0 + 0.125 * h * (w1 - w0)
            yaw1 = yaw0 + 0.5 * h * (w0 + w1)
            v_m = 0.5 * (v0 + v1)
            self._x += h / 6.0 * (v0 * math.cos(yaw0) + 4.0 * v_m * math.cos(yaw_m)
                                  + v1 * math.cos(yaw1))
            self._y += h / 6.0 * (v0 * math.sin(yaw0) + 4.0 * v_m * math.sin(yaw_m)
                                  + v1 * math.sin(yaw1))
            self._distance += h / 6.0 * (abs(v0) + 4.0 * abs(v_m) + abs(v1))
            self._yaw, self._v, self._w = yaw1, v1, w1
            self._t = t_start + (k + 1) * h
            while self._t >= self._next_sample - 1e-12:
                self._helix.append((self._t, self._x, self._y))
                self._next_sample += self.mandrel.sample_period
        return self.state
