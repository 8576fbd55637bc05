import math

import pytest

from lsvls_core.route import CircularRoute
from winder_controller.control_law import Mode
from winder_controller.controller_core import predict_pose, SIGNAL_FIELDS, WinderControllerCore
from winder_controller.plant import WinderPlant
from winder_controller.watchdog import OdometryWatchdog

ROUTE = CircularRoute()


def test_no_odometry_is_not_ok():
    wd = OdometryWatchdog(0.2, 0.01)
    status = wd.check(10.0)
    assert not status.ok and 'no odometry' in status.reason


def test_fresh_stale_and_back():
    wd = OdometryWatchdog(0.2, 0.01)
    assert wd.feed(10.0, 1e-4, 10.0)
    assert wd.check(10.19).ok
    status = wd.check(10.21)
    assert not status.ok and 'stale' in status.reason
    assert status.age == pytest.approx(0.21)
    assert wd.feed(10.3, 1e-4, 10.3)
    assert wd.check(10.31).ok
    assert wd.trips == 1


@pytest.mark.parametrize('variance', [0.02, math.nan, math.inf, -1.0])
def test_bad_covariance_trips_at_once_and_good_clears(variance):
    wd = OdometryWatchdog(0.2, 0.01)
    assert wd.feed(1.0, 1e-4, 1.0)
    assert wd.check(1.0).ok
    assert not wd.feed(1.01, variance, 1.01)
    status = wd.check(1.01)
    assert not status.ok
    assert 'variance' in status.reason or 'covariance' in status.reason
    assert wd.feed(1.02, 1e-4, 1.02)
    assert wd.check(1.02).ok


def test_future_and_out_of_order_stamps():
    wd = OdometryWatchdog(0.2, 0.01, future_tolerance=0.05)
    assert not wd.feed(100.0, 0.0, 1.0)
    assert 'ahead of the clock' in wd.check(1.0).reason
    assert wd.feed(1.0, 0.0, 1.0)
    assert not wd.feed(0.9, 0.0, 1.0)     # older than the newest: ignored
    assert wd.last_stamp == 1.0
    assert not wd.feed(math.nan, 0.0, 1.0)


def test_bad_watchdog_parameters():
    for args in [(0.0, 0.01), (0.2, -1.0), (math.nan, 0.01)]:
        with pytest.raises(ValueError):
            OdometryWatchdog(*args)


def test_predict_pose_is_the_exact_arc():
    x, y, yaw = predict_pose(2.0, 0.0, math.pi / 2, ROUTE.speed, ROUTE.angular_rate, 1.0)
    phi = ROUTE.angular_rate
    assert (x, y) == pytest.approx((2.0 * math.cos(phi), 2.0 * math.sin(phi)))
    assert yaw == pytest.approx(math.pi / 2 + phi)
    assert predict_pose(0.0, 0.0, 0.0, 1.0, 0.0, 0.5) == pytest.approx((0.5, 0.0, 0.0))


def run_until_stale(control_period):
    """Closed loop on the plant, odometry stops at t = 10 s; returns (t_last, t_zero, core)."""
    plant = WinderPlant.on_route(ROUTE)
    core = WinderControllerCore(ROUTE, watchdog=OdometryWatchdog(0.2, 0.01))
    t_last, t_zero = None, None
    dt = 0.005
    every = round(control_period / dt)
    cmd = (0.0, 0.0)
    for k in range(int(12.0 / dt)):
        s = plant.state
        if s.t < 10.0:
            core.on_odometry(s.t, s.x, s.y, s.yaw, s.v, s.w, 0.0, s.t)
            t_last = s.t
        if k % every == 0:
            out = core.tick(s.t)
            cmd = (out.control.v, out.control.w)
            if s.t > 10.0 and t_zero is None and cmd == (0.0, 0.0):
                t_zero = s.t
                assert out.control.mode == Mode.WATCHDOG
                assert out.signal_array()[SIGNAL_FIELDS.index('watchdog_ok')] == 0.0
        plant.step(dt, *cmd)
    return t_last, t_zero, core


@pytest.mark.parametrize('period', [0.01, 0.02])
def test_core_stops_within_one_period_of_the_timeout(period):
    t_last, t_zero, core = run_until_stale(period)
    assert t_zero is not None
    assert t_zero - (t_last + 0.2) <= period + 1e-9
    assert core.watchdog.trips == 1


def test_core_resumes_with_a_ramp():
    core = WinderControllerCore(ROUTE)
    core.on_odometry(0.0, 2.0, 0.0, math.pi / 2, 0.7, 0.35, 0.0, 0.0)
    assert core.tick(0.0).control.mode != Mode.WATCHDOG
    assert core.tick(0.5).control.v == 0.0            # stale
    core.on_odometry(0.6, 2.0, 0.0, math.pi / 2, 0.7, 0.35, 0.0, 0.6)
    out = core.tick(0.6)
    assert out.watchdog.ok and out.control.v == 0.0    # restart from zero ...
    out = core.tick(0.62)
    assert 0.0 < out.control.v <= core.follower.limits.max_acceleration * 0.02 + 1e-12


def test_disable_and_enable_winding():
    core = WinderControllerCore(ROUTE, enabled=False)
    for k in range(10):
        t = 0.02 * k
        core.on_odometry(t, 2.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0, t)
        out = core.tick(t)
        assert out.control.v == 0.0 and out.control.mode == Mode.STOPPED
    core.set_enabled(True)
    core.on_odometry(0.2, 2.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.2)
    assert core.tick(0.22).control.v > 0.0


def test_non_finite_odometry_is_refused():
    core = WinderControllerCore(ROUTE)
    assert not core.on_odometry(0.0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert core.tick(0.0).control.mode == Mode.WATCHDOG
