"""Pacing of the simulated time: slower than the wall clock when the graph falls behind (ROS-free).

With ``publish_clock`` the simulator is the clock of the whole graph. On a machine too slow
for the graph at real time, the nodes' work then arrives late *in simulated time* and the
result depends on the machine. ``Pacer`` keeps the simulated world waiting for the graph,
the way Gazebo-based tests slow their real-time factor: the simulator reports, per node,
how far the node is behind the simulated time (``observe``, seconds), and ``update`` turns
the worst lag of the last period into the real-time factor:

* worst lag above ``lag_high_s``: the factor is multiplied by ``decrease`` (down to
  ``min_scale``);
* worst lag below ``lag_low_s`` (or no lag reported): multiplied by ``increase`` (up to
  ``max_scale``);
* in between: kept.

The factor is changed at most once per ``period_s`` of wall time. Times are float seconds.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from lsvls_core.config import require_positive


@dataclass(frozen=True)
class PacingConfig:
    """Parameters of the pacer (see the module doc); lags in s, period in wall s."""

    max_scale: float = 1.0
    min_scale: float = 0.05
    lag_high_s: float = 0.1
    lag_low_s: float = 0.05
    decrease: float = 0.7
    increase: float = 1.1
    period_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ('max_scale', 'min_scale', 'lag_high_s', 'period_s'):
            require_positive('pacing config', name, getattr(self, name))
        require_positive('pacing config', 'lag_low_s', self.lag_low_s, allow_zero=True)
        if self.min_scale > self.max_scale:
            raise ValueError('pacing config: min_scale must not exceed max_scale')
        if self.lag_low_s > self.lag_high_s:
            raise ValueError('pacing config: lag_low_s must not exceed lag_high_s')
        if not 0.0 < self.decrease < 1.0 or not self.increase > 1.0:
            raise ValueError('pacing config: decrease must be in (0, 1), increase > 1')


class Pacer:
    """The real-time factor of the simulated time from the graph's lag (module doc)."""

    def __init__(self, config: PacingConfig, start_wall_s: float) -> None:
        self.config = config
        self.scale = config.max_scale
        self._last_update = start_wall_s
        self._worst = -math.inf
        self.last_worst_s = math.nan   # the worst lag of the last completed period
        self.changes = 0

    def observe(self, lag_s: float) -> None:
        """One node's lag behind the simulated time, s (non-finite values are ignored)."""
        if math.isfinite(lag_s) and lag_s > self._worst:
            self._worst = lag_s

    def update(self, wall_s: float) -> float:
        """The real-time factor at wall time ``wall_s`` (changed at most once per period)."""
        cfg = self.config
        if wall_s - self._last_update < cfg.period_s:
            return self.scale
        self._last_update = wall_s
        worst, self._worst = self._worst, -math.inf
        self.last_worst_s = worst if math.isfinite(worst) else math.nan
        old = self.scale
        if worst > cfg.lag_high_s:
            self.scale = max(cfg.min_scale, self.scale * cfg.decrease)
        elif worst < cfg.lag_low_s:
            self.scale = min(cfg.max_scale, self.scale * cfg.increase)
        if self.scale != old:
            self.changes += 1
        return self.scale
