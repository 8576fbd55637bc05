"""Scheduler core on the offline simulator: coverage, invariants, hysteresis, failures."""

from dataclasses import replace
import math

from hypothesis import example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from camera_scheduler.core import (
    Action,
    CameraScheduler,
    CameraState,
    SchedulerConfig,
)
from camera_scheduler.prediction import WinderEstimate
from camera_scheduler.simulation import compute_metrics, on_intervals, recovery_time, simulate

WAKE = 0.3          # simulated wake-up delay, s
N_FRAMES = 25       # SchedulerConfig.fail_frames default
DECISION = 1 / 50   # simulator decision period, s


@pytest.fixture(scope='module')
def runs(site):
    """3-lap runs of both policies, with and without early release."""
    out = {}
    for policy in ('footprint', 'sector'):
        for early in (True, False):
            cfg = SchedulerConfig(policy=policy, early_release=early)
            out[policy, early] = simulate(site, cfg, laps=3.0, wake_delay_s=WAKE)
    return out


def estimate_at(route, t, sigma=0.005):
    x, y, z, yaw, vx, vy, w = route.state_at(t)
    return WinderEstimate(t=t, x=x, y=y, z=z, yaw=yaw, vx=vx, vy=vy, yaw_rate=w,
                          covariance=np.diag([sigma ** 2, sigma ** 2, sigma ** 2]))


@pytest.mark.slow
@pytest.mark.parametrize('early', [True, False])
def test_footprint_coverage_is_complete_over_three_laps(runs, early):
    result = runs['footprint', early]
    assert result.times[-1] >= 3 * result.lap_period - 0.02
    covered = result.covered
    assert covered.min() >= 2, result.times[np.argmin(covered)]
    metrics = compute_metrics(result)
    assert metrics.coverage == 1.0
    assert metrics.chatter == 0
    assert metrics.period_s == pytest.approx(result.lap_period, abs=0.05)


@pytest.mark.slow
def test_sector_coverage_is_complete_over_three_laps(runs):
    for early in (True, False):
        assert runs['sector', early].covered.min() >= 2


@pytest.mark.slow
@pytest.mark.parametrize('key', [('footprint', True), ('footprint', False),
                                 ('sector', True)])
def test_invariant_holds_through_every_switch(runs, key):
    """At every switch-off, two delivering cameras still see the markers, before and
    after; each handover has the incoming pair awake together with the outgoing one."""
    result = runs[key]
    enabled = result.enabled
    offs = np.argwhere(np.diff(enabled.astype(int), axis=0) < 0)
    assert len(offs) >= 3 * 16 - 2
    for k, c in offs:
        for j in (k, k + 1, min(k + 2, len(result.times) - 1)):
            assert result.covered[j] >= 2, (result.times[j], result.camera_ids[c])
    # the outgoing camera was delivering and seeing until it was released, and at
    # that moment two other delivering cameras saw the markers
    for k, c in offs:
        others = result.delivering[k] & result.sees[k]
        others[c] = False
        assert others.sum() >= 2
    # 4-camera overlap (paper Fig. 6b) at every pair handover
    awake = enabled.sum(axis=1)
    assert awake.max() == 4
    handovers = on_intervals(awake >= 4, result.times)
    assert len(handovers) >= 3 * 8 - 1


@pytest.mark.slow
def test_each_camera_is_on_once_per_lap_and_the_mean_awake_count_is_small(runs):
    result = runs['footprint', True]
    for c, cid in enumerate(result.camera_ids):
        intervals = on_intervals(result.enabled[:, c], result.times)
        assert 3 <= len(intervals) <= 4, (cid, intervals)   # 3 laps (+ the start)
        for a, b in intervals:
            if a > 0.0 and b < result.times[-1]:
                assert 2.0 < b - a < 4.0, (cid, a, b)
    metrics = compute_metrics(result, skip_s=1.0)
    assert metrics.mean_awake < 2.7           # the paper's schedule: about 2.7 of 16
    assert metrics.activations_per_lap == pytest.approx(16.0, abs=0.5)
    lean = compute_metrics(runs['footprint', False], skip_s=1.0)
    assert metrics.mean_awake < lean.mean_awake


def test_camera_whose_frames_stop_is_replaced_within_horizon_plus_n_frames(site):
    """Camera 3 dies at 1.9 s, after cameras 1 and 2 handed over to 3 and 4: it is
    marked failed after N frames and camera 1 or 2 (which still sees) is woken."""
    t_fail = 1.9
    result = simulate(site, SchedulerConfig(plan_coverage=False), laps=0.25,
                      wake_delay_s=WAKE, failures={3: t_fail})
    before = result.times < t_fail
    assert result.covered[before].min() >= 2
    c3 = result.camera_ids.index(3)
    k = np.searchsorted(result.times, t_fail)
    assert not result.enabled[k - 1, 0] and not result.enabled[k - 1, 1]   # 1, 2 released
    recovery = recovery_time(result, t_fail)
    bound = WAKE + N_FRAMES / 100.0 + 2 * DECISION
    assert 0.0 < recovery <= bound + 1e-9
    reasons = [r for _, r in result.reasons]
    assert any('camera_03 failed' in r for r in reasons)
    assert any('replacement' in r for r in reasons)
    assert not result.enabled[-1, c3]


@pytest.mark.parametrize('mode', ['silent', 'empty'])
def test_failure_is_detected_for_silent_and_empty_cameras(site, mode):
    cfg = SchedulerConfig()
    sched = CameraScheduler(site, cfg)
    simulate(site, laps=0.2, wake_delay_s=WAKE, failures={4: 2.5}, failure_mode=mode,
             scheduler=sched)
    assert 4 in sched.failed()
    assert sched.state(4, 3.5) is CameraState.FAILED
    assert sched.stats.failures == 1
    assert sched.stats.frames > 0


def test_inconsistent_blobs_count_as_bad_frames(site):
    sched = CameraScheduler(site)
    route = site.route
    sched.update_estimate(estimate_at(route, 1.0))
    good = sched.on_frame(1, 1.0, _frame(site, 1, route.state_at(1.0)))
    shifted = _frame(site, 1, route.state_at(1.0)) + [150.0, 0.0, 0.0]
    assert good
    assert not sched.on_frame(1, 1.0, shifted)
    assert not sched.on_frame(1, 1.0, np.zeros((0, 3)))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([1, 2, 3, 42]), st.floats(0.9, 1.1),
                          st.sampled_from(['good', 'shifted', 'empty', 'nan'])),
                max_size=12))
def test_a_batch_of_frames_is_registered_like_one_frame_at_a_time(site, frames):
    route = site.route
    made = []
    for cid, t, kind in frames:
        blobs = (_frame(site, cid, route.state_at(t)) if cid in site.camera_ids
                 else np.zeros((3, 3)))
        if kind == 'shifted':
            blobs = blobs + [150.0, 0.0, 0.0]
        elif kind == 'empty':
            blobs = np.zeros((0, 3))
        elif kind == 'nan':
            blobs = blobs.copy()
            blobs[0, 0] = math.nan
        made.append((cid, t, blobs, t + 0.02))
    one, batch = CameraScheduler(site), CameraScheduler(site)
    for sched in (one, batch):
        sched.update_estimate(estimate_at(route, 1.0))
    singles = [one.on_frame(*frame[:3], arrival_t=frame[3]) for frame in made]
    assert batch.on_frames(made) == singles
    assert batch.stats == one.stats
    assert [batch.delivering(c, 1.1) for c in site.camera_ids] == \
        [one.delivering(c, 1.1) for c in site.camera_ids]


def _frame(site, cid, state):
    pts = site.markers.world_points(*state[:4])
    pix = site.camera(cid).project(pts)
    return np.column_stack([pix, np.full(3, 3.0)])


def test_failed_camera_is_retried_later(site):
    cfg = SchedulerConfig(retry_after_s=2.0)
    sched = CameraScheduler(site, cfg)
    simulate(site, laps=0.5, wake_delay_s=WAKE, failures={4: 2.5}, scheduler=sched)
    assert sched.stats.failures == 1
    assert sched.stats.retries == 1
    assert sched.failed() == []


def test_init_searches_the_route_start_until_the_first_fix(site):
    """Before the first fix only the max_search_cameras (4) cameras that see the route's
    start pose are woken (1, 2 see azimuth 0 best, then 16, 15), not all 16."""
    sched = CameraScheduler(site)
    decisions = sched.step(0.0)
    woken = sorted(d.camera_id for d in decisions if d.enabled)
    assert woken == [1, 2, 15, 16]
    assert all(d.action is Action.ACTIVATE and 'search: init: no fix' in d.reason
               for d in decisions if d.enabled)
    assert sched.searching
    # first fix at 0.5 s (cameras 1, 2 see): after min_on_s the others go back to sleep
    for t in np.arange(0.5, 0.9, 0.02):
        sched.update_estimate(estimate_at(site.route, t))
        for cid in (1, 2):
            sched.on_frame(cid, t, _frame(site, cid, site.route.state_at(t)))
        sched.step(t)
    assert sorted(sched.awake()) == [1, 2]
    assert sched.failed() == [] and not sched.searching


def test_max_search_cameras_at_the_number_of_cameras_wakes_all(site):
    sched = CameraScheduler(site, SchedulerConfig(max_search_cameras=16))
    decisions = sched.step(0.0)
    assert all(d.action is Action.ACTIVATE and d.enabled for d in decisions)


def test_initial_pose_chooses_the_first_cameras(site):
    """The search starts about initial_pose (route azimuth 20 deg: cameras 1, 2 alone)."""
    x, y, _, yaw = site.route.state_at(1.0)[:4]
    sched = CameraScheduler(site, SchedulerConfig(max_search_cameras=2),
                            initial_pose=(x, y, yaw))
    decisions = sched.step(0.0)
    assert sorted(d.camera_id for d in decisions if d.enabled) == [1, 2]
    wide = CameraScheduler(site, initial_pose=(x, y, yaw))
    wide.step(0.0)
    assert {1, 2} <= set(wide.awake()) and len(wide.awake()) == 4


def test_stale_estimate_starts_a_bounded_search(site):
    """Lost (no estimate for odom_timeout_s): the cameras that see the last estimate,
    at most max_search_cameras, not all 16."""
    sched = CameraScheduler(site)
    sched.update_estimate(estimate_at(site.route, 1.0))
    sched.step(1.0)
    assert sorted(sched.awake()) == [1, 2]
    decisions = sched.step(1.0 + SchedulerConfig().odom_timeout_s + 0.1)
    assert {1, 2} <= set(sched.awake()) and len(sched.awake()) == 4
    assert any('search: lost: no estimate' in d.reason for d in decisions)


def test_no_chatter_at_a_footprint_edge(site):
    """A winder standing where camera 3's footprint edge is, with 2 mm of noise on the
    estimate, gives at most one switch of camera 3."""
    model = CameraScheduler(site).model
    route = site.route
    # find the route time where camera 3's clearance crosses the wake margin
    ts = np.linspace(1.0, 2.0, 2001)
    poses = np.array([route.state_at(t)[:4] for t in ts])
    clear = model.clearance(poses)[:, model.index(3)]
    t_edge = ts[np.argmax(clear >= SchedulerConfig().wake_margin_px)]
    sched = CameraScheduler(site, SchedulerConfig(min_on_s=0.0))
    rng = np.random.default_rng(5)
    x, y, z, yaw = route.state_at(t_edge)[:4]
    switches = 0
    prev = None
    for k in range(500):
        t = 0.02 * k
        n = rng.normal(0.0, 0.002, 3)
        sched.update_estimate(WinderEstimate(t=t, x=x + n[0], y=y + n[1], z=z, yaw=yaw + n[2],
                                             covariance=np.diag([4e-6, 4e-6, 4e-6])))
        for cid, on in sched.enabled().items():     # awake cameras deliver what they see
            if on:
                vis = model.visible_markers(np.array([x, y, z, yaw]), cid)
                sched.on_frame(cid, t, np.column_stack([vis, np.full(len(vis), 3.0)]))
        sched.step(t)
        now = sched.enabled()[3]
        if prev is not None and now != prev:
            switches += 1
        prev = now
    assert switches <= 1
    assert sched.failed() == []


def test_driver_wake_up_time_lengthens_the_horizon(site):
    sched = CameraScheduler(site, SchedulerConfig(plan_coverage=False))
    assert sched.horizon(3) == pytest.approx(0.4)
    assert sched.set_wake_up_time(3, 0.8)
    assert sched.horizon(3) == pytest.approx(0.9)
    assert not sched.set_wake_up_time(3, math.nan)
    assert not sched.set_wake_up_time(99, 0.1)
    # camera 3 enters at ~1.5 s: with 0.9 s it must already be woken at 0.8 s
    sched.update_estimate(estimate_at(site.route, 0.8))
    sched.step(0.8)
    assert sched.enabled()[3] and not sched.enabled()[4]


@pytest.mark.slow
def test_slow_wake_up_is_measured_and_coverage_holds(site):
    """The drivers take 0.6 s but the scheduler starts believing 0.3 s: it measures the
    wake-up from the first frames and keeps the outgoing pair until the incoming delivers."""
    cfg = SchedulerConfig(wake_up_time_s=0.3)
    sched = CameraScheduler(site, cfg)
    result = simulate(site, laps=1.2, wake_delay_s=0.6, scheduler=sched)
    assert result.covered[result.times > 1.0].min() >= 2
    assert sched.wake_up_time(5) == pytest.approx(0.6, abs=0.021)


def test_bad_inputs_are_counted_not_raised(site):
    sched = CameraScheduler(site)
    bad = WinderEstimate(t=0.0, x=math.nan, y=0.0, z=0.3, yaw=0.0)
    assert not sched.update_estimate(bad)
    assert not sched.on_frame(42, 0.0, np.zeros((3, 3)))
    assert not sched.on_frame(1, math.nan, np.zeros((3, 3)))
    assert not sched.on_frame(1, 0.0, np.array([[math.inf, 1.0, 1.0]] * 3))
    # more blobs than a Wiimote reports (every triple would be tried), pixels off the image
    assert not sched.on_frame(1, 0.0, np.tile([[500.0, 400.0, 3.0]], (50, 1)))
    assert not sched.on_frame(1, 0.0, np.array([[1e6, -1e6, 3.0]] * 3))
    assert sched.stats.rejected_inputs == 6
    assert sched.estimate is None
    assert sched.on_frame(1, 0.01, np.array([[500.0, 400.0, 3.0]] * 3))   # searching: good


def test_config_validation():
    with pytest.raises(ValueError):
        SchedulerConfig(policy='nope')
    with pytest.raises(ValueError):
        SchedulerConfig(wake_margin_px=0.0, sleep_margin_px=5.0)
    with pytest.raises(ValueError):
        SchedulerConfig(min_cameras=0)
    with pytest.raises(ValueError):
        SchedulerConfig(k_sigma=math.nan)


# Starts at which the first decision left one camera (see test_first_decision_...): the
# scheduler switched off the drivers that started awake and saw the winder, leaving the
# incoming pair, one of which did not see it yet.
FIRST_DECISION_STARTS = [75.0, 120.0, 165.0, 210.0, 255.0, 300.0, 345.0]


@pytest.mark.slow
@settings(max_examples=6, deadline=None, derandomize=True)
@given(start_deg=st.floats(0.0, 360.0), wake=st.floats(0.05, 0.5),
       policy=st.sampled_from(['footprint', 'sector']), early=st.booleans())
@example(start_deg=75.0, wake=0.31, policy='footprint', early=True)
@example(start_deg=300.0, wake=0.05, policy='footprint', early=False)
@example(start_deg=298.5, wake=0.5, policy='footprint', early=False)   # found by hypothesis
def test_coverage_holds_for_any_start_and_wake_up_delay(site, start_deg, wake, policy, early):
    route = replace(site.route, start_azimuth=math.radians(start_deg))
    moved = replace(site, route=route)
    cfg = SchedulerConfig(policy=policy, early_release=early, wake_up_time_s=wake)
    result = simulate(moved, cfg, laps=1.0, wake_delay_s=wake, seed=int(start_deg))
    assert result.covered.min() >= 2
    assert compute_metrics(result).chatter == 0


@pytest.mark.parametrize('policy', ['footprint', 'sector'])
@pytest.mark.parametrize('start_deg', FIRST_DECISION_STARTS)
def test_first_decision_keeps_the_cameras_that_see(site, start_deg, policy):
    """The drivers start awake and the first estimate comes before the first decision: the
    cameras whose frames arrived are on (their drivers are), so the handover guard keeps
    those that see the winder until the incoming ones deliver."""
    route = replace(site.route, start_azimuth=math.radians(start_deg))
    moved = replace(site, route=route)
    sched = CameraScheduler(moved, SchedulerConfig(policy=policy))
    result = simulate(moved, laps=1.0 / route.lap_period, scheduler=sched)
    assert result.covered.min() >= 2, result.times[np.argmin(result.covered)]
    # frames before the first command make a camera count as on (not WAKING, no wake-up
    # measured), and the first decision switches the others off
    assert sched.wake_up_time(1) == SchedulerConfig().wake_up_time_s
    assert result.enabled[0].sum() < len(site.camera_ids)


def test_frames_before_the_first_command_count_as_an_awake_camera(site):
    route = site.route
    sched = CameraScheduler(site)
    sched.update_estimate(estimate_at(route, 0.0))
    sched.on_frame(1, 0.0, _frame(site, 1, route.state_at(0.0)))
    sched.on_frame(7, 0.0, np.zeros((0, 3)))
    decisions = {d.camera_id: d for d in sched.step(0.0)}
    assert decisions[1].action is Action.KEEP and decisions[1].enabled
    assert decisions[1].state is CameraState.AWAKE
    assert decisions[7].action is Action.DEACTIVATE        # awake, but not needed
    assert decisions[2].action is Action.ACTIVATE          # never sent a frame: woken
    assert not decisions[9].enabled and decisions[9].action is Action.KEEP


def _run_with_a_lagging_estimate(site, confirm_camera):
    """Cameras deliver the true markers from t = 0; from 0.4 s the estimate runs 150 mm ahead
    of the winder (a stalled estimator extrapolating). ``confirm_camera`` (or None) delivers
    frames of the *estimated* pose instead, which then confirm the estimate."""
    route = site.route
    sched = CameraScheduler(site)
    for k in range(int(2.5 / 0.01)):
        t = k * 0.01
        x, y, z, yaw, vx, vy, w = route.state_at(t)
        lead = 0.15 / math.hypot(vx, vy) if t >= 0.4 else 0.0   # s ahead on the route
        ahead = estimate_at(route, t + lead)   # where the winder will be, stamped now
        sched.update_estimate(replace(ahead, t=t))
        for cid in site.camera_ids:
            if not sched.enabled()[cid]:
                continue
            state = route.state_at(t + lead if cid == confirm_camera else t)
            pix = site.camera(cid).project(site.markers.world_points(*state[:4]))
            inside = ((pix >= 0) & (pix <= [1024, 768])).all()
            sched.on_frame(cid, t, np.column_stack([pix, np.full(3, 3.0)]) if inside
                           else np.zeros((0, 3)))
        if k % 2 == 0:
            sched.step(t)
    return sched


def test_a_camera_is_not_failed_on_an_estimate_no_camera_confirms(site):
    sched = _run_with_a_lagging_estimate(site, confirm_camera=None)
    assert sched.failed() == [] and sched.stats.failures == 0
    assert sched.stats.unconfirmed_failure_checks > 0


def test_a_camera_is_failed_when_another_confirms_the_estimate(site):
    sched = _run_with_a_lagging_estimate(site, confirm_camera=2)
    assert 1 in sched.failed() and 2 not in sched.failed()
