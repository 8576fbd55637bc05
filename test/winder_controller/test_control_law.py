import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from lsvls_core.route import CircularRoute
from winder_controller.control_law import (
    circular_path_law,
    CommandLimits,
    ControlGains,
    ControllingSignals,
    Mode,
    route_errors,
    RouteFollower,
)
from winder_controller.controller_core import WinderControllerCore
from winder_controller.offline import cross_track, lap_times, run_closed_loop
from winder_controller.plant import WinderPlant, WinderState

ROUTE = CircularRoute()


def start(x, y, yaw):
    return WinderPlant(initial=WinderState(0.0, x, y, ROUTE.height, yaw, 0.0, 0.0))


def test_route_errors_signs():
    outside = route_errors(ROUTE, 2.5, 0.0, math.pi / 2)
    assert outside.cross_track == pytest.approx(0.5)
    assert outside.heading == pytest.approx(0.0)
    inside = route_errors(ROUTE, 0.0, 1.5, math.pi + 0.1)
    assert inside.cross_track == pytest.approx(-0.5)
    assert inside.heading == pytest.approx(0.1)
    assert inside.azimuth == pytest.approx(math.pi / 2)


def test_law_on_route_is_the_curvature_feedforward():
    for phi in np.linspace(-3, 3, 7):
        x, y = 2.0 * math.cos(phi), 2.0 * math.sin(phi)
        w, err = circular_path_law(ROUTE, ControlGains(), x, y, phi + math.pi / 2, ROUTE.speed)
        assert w == pytest.approx(ROUTE.speed / ROUTE.radius, abs=1e-12)
        assert err.cross_track == pytest.approx(0.0, abs=1e-12)


def test_law_steers_towards_the_route():
    gains = ControlGains()
    # outside, heading along the tangent: turn left (towards the centre) more than feedforward
    w_out, _ = circular_path_law(ROUTE, gains, 2.5, 0.0, math.pi / 2, ROUTE.speed)
    assert w_out > ROUTE.speed / 2.0
    # inside: turn right relative to feedforward
    w_in, _ = circular_path_law(ROUTE, gains, 1.5, 0.0, math.pi / 2, ROUTE.speed)
    assert w_in < ROUTE.speed / 1.5
    # near the centre the command stays finite
    w_c, _ = circular_path_law(ROUTE, gains, 1e-9, 0.0, 0.0, 1.0)
    assert math.isfinite(w_c)


def converge(plant, duration=60.0):
    core = WinderControllerCore(ROUTE)
    log = run_closed_loop(plant, core, duration)
    e = cross_track(ROUTE, log.x, log.y)
    return log, e


@pytest.mark.parametrize('x, y, yaw', [(2.0, 0.0, math.pi / 2), (3.0, 0.0, 0.0),
                                       (0.3, 0.2, -2.0), (-6.0, 4.0, 1.0),
                                       (1.0, 0.0, -math.pi / 2), (0.0, -2.0, math.pi),
                                       (0.0, 0.0, 0.0)])
def test_converges_from_off_route_starts(x, y, yaw):
    # the default gains decay the cross-track error with R / (k v) = 4.1 s
    log, e = converge(start(x, y, yaw), duration=75.0)
    tail = log.t > 60.0
    assert np.abs(e[tail]).max() < 1e-4
    assert np.all(log.mode[tail] == Mode.FOLLOW)
    heading = [route_errors(ROUTE, a, b, c).heading
               for a, b, c in zip(log.x[tail], log.y[tail], log.yaw[tail])]
    assert np.abs(heading).max() < 1e-3


@settings(max_examples=15, deadline=None)
@given(st.floats(0.2, 8.0), st.floats(-math.pi, math.pi), st.floats(-math.pi, math.pi))
def test_converges_from_random_starts(rho, phi, yaw):
    log, e = converge(start(rho * math.cos(phi), rho * math.sin(phi), yaw), duration=60.0)
    assert np.abs(e[log.t > 50.0]).max() < 5e-3


def test_commands_respect_the_limits():
    limits = CommandLimits()
    plant = start(-5.0, 3.0, 2.0)
    core = WinderControllerCore(ROUTE, limits=limits)
    log = run_closed_loop(plant, core, 30.0, sim_dt=0.02, control_period=0.02)
    assert np.all(np.abs(log.cmd_v) <= limits.max_speed + 1e-12)
    assert np.all(np.abs(log.cmd_w) <= limits.max_yaw_rate + 1e-12)
    steer_cap = np.abs(log.cmd_v) * math.tan(limits.max_steering_angle) / limits.wheelbase
    assert np.all(np.abs(log.cmd_w) <= steer_cap + 1e-12)
    assert np.all(np.abs(np.diff(log.cmd_v)) <= limits.max_acceleration * 0.02 + 1e-12)
    assert np.all(np.abs(np.diff(log.cmd_w)) <= limits.max_yaw_acceleration * 0.02 + 1e-12)


def test_closed_loop_cross_track_and_lap_period():
    plant = WinderPlant.on_route(ROUTE)
    log, e = converge(plant, duration=3 * ROUTE.lap_period + 5.0)
    after = log.t > 5.0
    rms = float(np.sqrt(np.mean(e[after] ** 2)))
    assert rms < 5e-3
    laps = np.diff(lap_times(ROUTE, log.t[after], log.x[after], log.y[after]))
    assert len(laps) >= 2
    assert np.all(np.abs(laps - 17.94) < 0.01 * 17.94)
    assert np.all(np.abs(laps - 17.94) < 1e-3)


def test_closed_loop_with_noisy_late_odometry():
    """EKF-like odometry: 5 mm / 5 mrad white noise, 100 Hz, 30 ms old."""
    rng = np.random.default_rng(3)
    history = []

    def measure(s):
        history.append(s)
        past = history[max(0, len(history) - 1 - 6)]  # 6 sim steps of 5 ms = 30 ms
        n = rng.normal(size=3)
        return (past.t, past.x + 0.005 * n[0], past.y + 0.005 * n[1], past.yaw + 0.005 * n[2],
                past.v, past.w, 0.005 ** 2)

    plant = WinderPlant.on_route(ROUTE)
    core = WinderControllerCore(ROUTE)
    log = run_closed_loop(plant, core, 2 * ROUTE.lap_period + 5.0, control_period=0.01,
                          measure=measure)
    after = log.t > 5.0
    e = cross_track(ROUTE, log.x[after], log.y[after])
    assert float(np.sqrt(np.mean(e ** 2))) < 5e-3
    laps = np.diff(lap_times(ROUTE, log.t[after], log.x[after], log.y[after]))
    assert np.all(np.abs(laps - 17.94) < 0.01 * 17.94)


def test_follower_modes_and_stop_ramp():
    follower = RouteFollower(ROUTE)
    out = follower.update(0.02, 3.0, 0.0, math.pi / 2)
    assert out.mode == Mode.APPROACH
    follower.reset(ROUTE.speed, ROUTE.angular_rate)
    out = follower.update(0.02, 2.0, 0.0, math.pi / 2, ROUTE.speed)
    assert out.mode == Mode.FOLLOW
    assert out.v == pytest.approx(ROUTE.speed)
    v_prev = out.v
    modes = []
    for _ in range(200):
        out = follower.update(0.02, 2.0, 0.0, math.pi / 2, v_prev, winding=False)
        assert v_prev - out.v <= follower.limits.max_acceleration * 0.02 + 1e-12
        v_prev = out.v
        modes.append(out.mode)
    assert out.v == 0.0 and out.w == 0.0
    assert Mode.STOPPING in modes and modes[-1] == Mode.STOPPED


def test_controlling_signals_bicycle_model():
    s = ControllingSignals.from_command(0.7, 0.35, 0.1, 0.5)
    assert s.speed == pytest.approx(0.7)
    assert s.direction == 1.0
    assert s.steering_angle == pytest.approx(math.atan(0.5 * 0.35 / 0.7))
    assert s.acceleration == 0.1
    r = ControllingSignals.from_command(-0.2, 0.1, 0.0, 0.5)
    assert r.direction == -1.0 and r.steering_angle < 0.0
    rest = ControllingSignals.from_command(0.0, 0.0, 0.0, 0.5)
    assert rest.direction == 0.0 and rest.steering_angle == 0.0


@pytest.mark.parametrize('kwargs', [{'max_speed': 0.5}, {'max_yaw_rate': 0.2},
                                    {'max_steering_angle': 0.1}])
def test_route_beyond_the_limits_is_refused(kwargs):
    with pytest.raises(ValueError, match='route'):
        RouteFollower(ROUTE, limits=CommandLimits(**kwargs))


@pytest.mark.parametrize('kwargs', [{'field_gain': 0.0}, {'heading_gain': math.nan},
                                    {'heading_gain': -1.0}])
def test_bad_gains_are_refused(kwargs):
    with pytest.raises(ValueError):
        ControlGains(**kwargs)


def test_bad_route_is_refused():
    with pytest.raises(ValueError):
        CircularRoute(radius=-1.0)
    with pytest.raises(ValueError):
        CircularRoute(lap_period=math.nan)
