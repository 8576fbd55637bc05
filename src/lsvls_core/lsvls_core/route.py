"""The designated route: a circle about the mandrel centre at constant speed.

World frame ``map``, metres and radians. The winder drives counter-clockwise
(seen from above), so its heading is the route azimuth + pi/2.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from lsvls_core.config import require_positive

#: The paper's lap period (section 4.1), seconds.
PAPER_LAP_PERIOD_S = 17.94


@dataclass(frozen=True)
class CircularRoute:
    """Circle of ``radius`` (m) about (``centre_x``, ``centre_y``), lap of ``lap_period`` (s).

    The default radius 2.0 m is the 4 m helix diameter of the paper's Figure 6a;
    it gives the ~0.7 m/s winder speed at the paper's 17.94 s lap.
    """

    radius: float = 2.0
    lap_period: float = PAPER_LAP_PERIOD_S
    centre_x: float = 0.0
    centre_y: float = 0.0
    height: float = 0.30
    start_azimuth: float = 0.0

    def __post_init__(self) -> None:
        for name in ('radius', 'lap_period'):
            require_positive('route', name, getattr(self, name))
        for name in ('centre_x', 'centre_y', 'height', 'start_azimuth'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'route: {name} must be finite')

    @property
    def speed(self) -> float:
        """Tangential speed, m/s."""
        return 2.0 * math.pi * self.radius / self.lap_period

    @property
    def angular_rate(self) -> float:
        """Yaw rate on the route, rad/s (positive: counter-clockwise)."""
        return 2.0 * math.pi / self.lap_period

    def azimuth_of(self, x: float, y: float) -> float:
        """Angle of (x, y) about the centre, radians in (-pi, pi]."""
        return math.atan2(y - self.centre_y, x - self.centre_x)

    def state_at(self, t: float) -> np.ndarray:
        """Reference state at time ``t`` (s from start): (x, y, z, theta, vx, vy, w).

        theta is continuous (not wrapped); vx, vy in the world frame.
        """
        phi = self.start_azimuth + self.angular_rate * t
        x = self.centre_x + self.radius * math.cos(phi)
        y = self.centre_y + self.radius * math.sin(phi)
        vx = -self.speed * math.sin(phi)
        vy = self.speed * math.cos(phi)
        return np.array([x, y, self.height, phi + 0.5 * math.pi, vx, vy, self.angular_rate])

    def sample(self, count: int) -> np.ndarray:
        """(count, 3) points evenly spaced round the route at its height."""
        phis = self.start_azimuth + np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
        return np.column_stack([self.centre_x + self.radius * np.cos(phis),
                                self.centre_y + self.radius * np.sin(phis),
                                np.full(count, self.height)])
