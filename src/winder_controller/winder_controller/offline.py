"""Offline closed loop (plant + controller core, no ROS) and the route metrics.

``run_closed_loop`` steps a ``WinderPlant`` at ``sim_dt`` and a
``WinderControllerCore`` every ``control_period``; the controller sees the
true state through ``measure`` (default: exact, no latency), so an estimator
model (noise, latency, dropouts) can be put in between. ``lap_times`` and
``cross_track`` are the metrics used by the tests and the docs.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable

import numpy as np

from lsvls_core.route import CircularRoute
from winder_controller.controller_core import WinderControllerCore
from winder_controller.plant import WinderPlant, WinderState

#: measure(state) -> (stamp s, x m, y m, yaw rad, v m/s, w rad/s, position variance m^2)
#: or None when no odometry is delivered this control period.
Measure = Callable[[WinderState], 'tuple[float, float, float, float, float, float, float] | None']


@dataclass(frozen=True)
class ClosedLoopLog:
    """Per-plant-step log, all (N,) float64 arrays: time s, true x, y m, yaw rad, v m/s,
    w rad/s, commanded v m/s and w rad/s, controller mode (int as float).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    w: np.ndarray
    cmd_v: np.ndarray
    cmd_w: np.ndarray
    mode: np.ndarray


def exact_measure(state: WinderState) -> tuple[float, float, float, float, float, float, float]:
    """Odometry equal to the true state (zero covariance)."""
    return state.t, state.x, state.y, state.yaw, state.v, state.w, 0.0


def run_closed_loop(plant: WinderPlant, core: WinderControllerCore, duration: float, *,
                    sim_dt: float = 0.005, control_period: float = 0.02,
                    measure: Measure = exact_measure) -> ClosedLoopLog:
    """Run ``duration`` s of closed loop; returns the log (one row per plant step)."""
    steps = round(duration / sim_dt)
    every = max(1, round(control_period / sim_dt))
    rows = np.zeros((steps, 9))
    cmd = (0.0, 0.0)
    mode = 0.0
    for k in range(steps):
        s = plant.state
        if k % every == 0:
            odom = measure(s)
            if odom is not None:
                core.on_odometry(*odom, now=s.t)
            out = core.tick(s.t)
            cmd = (out.control.v, out.control.w)
            mode = float(int(out.control.mode))
        rows[k] = (s.t, s.x, s.y, s.yaw, s.v, s.w, cmd[0], cmd[1], mode)
        plant.step(sim_dt, *cmd)
    return ClosedLoopLog(*(rows[:, i].copy() for i in range(9)))


def cross_track(route: CircularRoute, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(N,) cross-track error rho - R, m, of the points (x, y)."""
    return np.hypot(np.asarray(x) - route.centre_x, np.asarray(y) - route.centre_y) - \
        route.radius


def lap_times(route: CircularRoute, t: np.ndarray, x: np.ndarray, y: np.ndarray,
              azimuth: float = 0.0) -> np.ndarray:
    """Times (s) at which the unwrapped azimuth passes ``azimuth`` + 2 pi k, interpolated.

    Only crossings after the first sample count. Consecutive differences are the
    lap periods. Counter-clockwise laps only.
    """
    phi = np.unwrap(np.arctan2(np.asarray(y) - route.centre_y, np.asarray(x) - route.centre_x))
    t = np.asarray(t, dtype=float)
    k0 = math.floor((phi[0] - azimuth) / (2.0 * math.pi)) + 1
    out = []
    k = k0
    while True:
        target = azimuth + 2.0 * math.pi * k
        idx = np.nonzero((phi[:-1] < target) & (phi[1:] >= target))[0]
        if len(idx) == 0:
            break
        i = idx[0]
        frac = (target - phi[i]) / (phi[i + 1] - phi[i])
        out.append(t[i] + frac * (t[i + 1] - t[i]))
        k += 1
    return np.array(out)


def _report(name: str, route: CircularRoute, log: ClosedLoopLog, settle: float) -> str:
    after = log.t > log.t[0] + settle
    e = cross_track(route, log.x[after], log.y[after])
    laps = np.diff(lap_times(route, log.t[after], log.x[after], log.y[after],
                             math.atan2(log.y[after][0], log.x[after][0]) + 0.05))
    big = np.nonzero(np.abs(cross_track(route, log.x, log.y)) > 5e-3)[0]
    conv = log.t[big[-1]] - log.t[0] if len(big) else 0.0
    return (f'{name:44s} converged (|e| < 5 mm) after {conv:6.2f} s; after {settle:.0f} s: '
            f'cross-track RMS {np.sqrt(np.mean(e ** 2)) * 1e3:.3g} mm, max '
            f'{np.abs(e).max() * 1e3:.3g} mm; laps {", ".join(f"{v:.4f}" for v in laps)} s')


def main() -> int:
    """Print the offline closed-loop numbers quoted in docs/winder_controller.md."""
    route = CircularRoute()
    cases = [('on route, at rest', WinderState(0.0, 2.0, 0.0, 0.3, 0.5 * math.pi, 0.0, 0.0)),
             ('0.5 m outside, heading tangent', WinderState(0.0, 2.5, 0.0, 0.3, 0.5 * math.pi,
                                                            0.0, 0.0)),
             ('at the centre, heading +x', WinderState(0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0)),
             ('(-6, 4) m, heading 1 rad', WinderState(0.0, -6.0, 4.0, 0.3, 1.0, 0.0, 0.0)),
             ('on route, heading backwards', WinderState(0.0, 2.0, 0.0, 0.3, -0.5 * math.pi,
                                                         0.0, 0.0))]
    for name, init in cases:
        plant = WinderPlant(initial=init)
        log = run_closed_loop(plant, WinderControllerCore(route), 30.0 + 2.2 * route.lap_period)
        print(_report(name, route, log, 30.0))
    rng = np.random.default_rng(3)
    history: list[WinderState] = []

    def noisy(s: WinderState) -> tuple[float, float, float, float, float, float, float]:
        history.append(s)
        past = history[max(0, len(history) - 7)]
        n = rng.normal(size=3)
        return (past.t, past.x + 0.005 * n[0], past.y + 0.005 * n[1], past.yaw + 0.005 * n[2],
                past.v, past.w, 0.005 ** 2)

    plant = WinderPlant.on_route(route)
    log = run_closed_loop(plant, WinderControllerCore(route), 5.0 + 2.2 * route.lap_period,
                          control_period=0.01, measure=noisy)
    print(_report('on route, odometry 5 mm noise, 30 ms late', route, log, 5.0))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
