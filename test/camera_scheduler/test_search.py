"""The scheduler's bounded search (rule 2): at start-up and after a loss of track only a few
cameras are awake, where the winder can be, and the sweep moves outward until it is found."""

from dataclasses import replace
import math

from hypothesis import example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.simulation import compute_metrics, recovery_time, simulate

DT = 0.02            # decision period of the hand loops, s
FIX_DELAY = 0.2      # the pipeline's fix: triangulation and the EKF's start, s


def _view_centre(site, cid):
    """Where camera ``cid``'s optical axis meets the marker plane (xy, m)."""
    cam = site.camera(cid)
    return cam.pixel_to_plane(np.array([[cam.cx, cam.cy]]), site.route.height)[0, :2]


def _awake_sets(sched, until_s):
    """Step a scheduler that gets no frames at all; (t, sorted awake ids) at every change."""
    sets = []
    for k in range(int(round(until_s / DT))):
        sched.step(k * DT)
        awake = sorted(sched.awake())
        if not sets or sets[-1][1] != awake:
            sets.append((k * DT, awake))
    return sets


@pytest.mark.parametrize('budget', [1, 2, 3, 4, 7])
def test_search_never_wakes_more_than_max_search_cameras(site, budget):
    """Nothing is ever found: at most max_search_cameras (at least min_cameras = 2) are
    awake, and the sweep reaches every camera."""
    sched = CameraScheduler(site, SchedulerConfig(max_search_cameras=budget))
    sets = _awake_sets(sched, 10.0)
    assert max(len(awake) for _, awake in sets) == max(budget, 2)
    assert set().union(*(set(awake) for _, awake in sets)) == set(site.camera_ids)
    assert sched.searching and sched.stats.search_rounds >= 1
    assert sched.stats.searches == 1


def test_search_starts_at_the_route_start_and_sweeps_outward(site):
    """Nothing found: 4 cameras per search_dwell_s (1 s), the best view of the start pose
    first, each set farther out than the one before, every camera once per round."""
    sched = CameraScheduler(site)
    sets = _awake_sets(sched, 3.99)
    assert [t for t, _ in sets] == pytest.approx([0.0, 1.0, 2.0, 3.0])
    assert sets[0][1] == [1, 2, 15, 16]       # the cameras that see azimuth 0
    start = np.array(sched.start_pose[:2])
    assert start == pytest.approx(site.route.state_at(0.0)[:2])
    ids = [cid for _, awake in sets for cid in awake]
    assert sorted(ids) == sorted(site.camera_ids)          # one round: each camera once
    mean_distance = [np.mean([np.linalg.norm(_view_centre(site, c) - start) for c in awake])
                     for _, awake in sets]
    assert np.all(np.diff(mean_distance) > 0.1), mean_distance
    reasons = ' '.join(sched.stats.reasons)
    assert 'no three blobs for 1.00 s, next cameras' in reasons
    # the region grows with search_speed_m_s from its 3-sigma start (0.15 m)
    assert sched.search_region(3.0)[3] == pytest.approx(0.15 + 3.0)


def test_search_dwell_is_at_least_the_horizon(site):
    """A camera gets at least its wake-up horizon to deliver before the sweep moves on."""
    sched = CameraScheduler(site, SchedulerConfig(search_dwell_s=0.2, wake_up_time_s=0.6))
    sets = _awake_sets(sched, 2.0)
    assert sets[1][0] == pytest.approx(0.7)          # wake-up 0.6 s + horizon margin 0.1 s


def test_search_finds_a_winder_standing_away_from_the_start(site):
    """The winder stands at azimuth 157.5 deg (cameras 7 and 8 alone see it), the search
    starts at azimuth 0: the sweep reaches 7 and 8 in its fourth set, they deliver, the
    fix forms, and the scheduler tracks with them; never more than 4 awake before."""
    route = replace(site.route, lap_period=1e6, start_azimuth=math.radians(157.5))
    standing = replace(site, route=route)
    start = site.route.state_at(0.0)
    sched = CameraScheduler(standing, initial_pose=(start[0], start[1], start[3]))
    result = simulate(standing, laps=6.0 / route.lap_period, start_awake=False,
                      fix_cameras=2, fix_delay_s=FIX_DELAY, scheduler=sched)
    covered = result.covered >= 2
    first = result.times[np.argmax(covered)]
    assert 3.0 < first <= 3.0 + 0.3 + 2 * DT                # fourth set + wake-up
    assert covered[result.times >= first].all()
    before_fix = result.times < first + FIX_DELAY
    assert result.enabled[before_fix].sum(axis=1).max() <= 4
    assert not sched.searching
    assert sorted(sched.awake()) == [7, 8]


@pytest.mark.parametrize('start_awake', [True, False])
def test_search_at_start_with_drivers_awake_or_asleep(site, start_awake):
    """No estimate until the pipeline has a fix: drivers that start awake and see the
    winder are kept (coverage from the first tick), drivers that start asleep are woken
    at the route start (coverage one wake-up later); at most 4 awake until the fix."""
    result = simulate(site, laps=4.0 / site.route.lap_period, start_awake=start_awake,
                      fix_cameras=2, fix_delay_s=FIX_DELAY)
    k0 = 0 if start_awake else int(round(0.3 / 0.01))
    assert result.covered[k0:].min() >= 2
    assert result.enabled[result.times < 0.3 + FIX_DELAY].sum(axis=1).max() <= 4
    assert any('search: init: no fix yet' in r for _, r in result.reasons)


GAP_STARTS = [2.2, 3.0, 8.5, 13.1]   # handover, middle of a pair, handover, end of a pair


@pytest.mark.parametrize('gap', GAP_STARTS)
def test_estimate_stalled_for_one_second_keeps_coverage(site, gap):
    """The estimate stops for 1 s while the winder keeps moving: the search keeps the
    cameras that deliver three blobs (and the ones seeing the same place), within 4."""
    sched = CameraScheduler(site)
    result = simulate(site, laps=(gap + 3.0) / site.route.lap_period, fix_cameras=2,
                      fix_delay_s=FIX_DELAY, estimate_gaps=[(gap, gap + 1.0)],
                      scheduler=sched)
    assert result.covered.min() >= 2
    lost = (result.times >= gap + 0.5) & (result.times < gap + 1.0)
    assert result.enabled[lost].sum(axis=1).max() <= 4
    assert sched.stats.searches == 2 and not sched.searching     # the start and the loss


@pytest.mark.parametrize('gap', GAP_STARTS)
def test_markers_hidden_for_one_second_are_found_again(site, gap):
    """All blobs hidden for 1 s (no fix, the estimate stops, 'lost' after 0.5 s) while
    the winder keeps moving: within 4 awake cameras, two that see it deliver within 1 s
    after the blobs return, and coverage holds from then on."""
    end = gap + 1.0
    sched = CameraScheduler(site)
    result = simulate(site, laps=(gap + 4.0) / site.route.lap_period, fix_cameras=2,
                      fix_delay_s=FIX_DELAY, blob_gaps=[(gap, end)], scheduler=sched)
    recovery = recovery_time(result, end)
    assert recovery <= 1.0
    assert result.covered[result.times >= end + recovery].min() >= 2
    searching = (result.times >= gap) & (result.times < end + recovery)
    assert result.enabled[searching].sum(axis=1).max() <= 4
    assert sched.stats.searches == 2 and not sched.searching


def test_loss_keeps_the_cameras_that_delivered_before_it(site):
    """At a loss the cameras that delivered up to it stay on first (here 3 and 4, in the
    middle of their footprint, with blobs hidden: nothing else to go on)."""
    sched = CameraScheduler(site)
    simulate(site, laps=3.6 / site.route.lap_period, fix_cameras=2, fix_delay_s=FIX_DELAY,
             blob_gaps=[(2.9, 4.0)], scheduler=sched)
    assert sched.searching
    assert {3, 4} <= set(sched.awake()) and len(sched.awake()) == 4


def test_search_config_validation():
    with pytest.raises(ValueError):
        SchedulerConfig(max_search_cameras=0)
    with pytest.raises(ValueError):
        SchedulerConfig(search_dwell_s=0.0)
    with pytest.raises(ValueError):
        SchedulerConfig(search_speed_m_s=-1.0)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, derandomize=True)
@given(start_deg=st.floats(0.0, 360.0), wake=st.floats(0.05, 0.5),
       policy=st.sampled_from(['footprint', 'sector']), start_awake=st.booleans())
@example(start_deg=120.0, wake=0.31, policy='footprint', start_awake=True)
@example(start_deg=75.0, wake=0.5, policy='sector', start_awake=False)
def test_coverage_holds_from_a_search_start(site, start_deg, wake, policy, start_awake):
    """Any start azimuth and wake-up delay, no estimate until the pipeline's fix: the
    search keeps or wakes the cameras that see the winder, at most 4 awake until the fix,
    and coverage >= 2 holds from one wake-up after the start on, without chatter."""
    route = replace(site.route, start_azimuth=math.radians(start_deg))
    moved = replace(site, route=route)
    cfg = SchedulerConfig(policy=policy, wake_up_time_s=wake)
    result = simulate(moved, cfg, laps=0.5, wake_delay_s=wake, start_awake=start_awake,
                      fix_cameras=2, fix_delay_s=FIX_DELAY, seed=int(start_deg))
    k0 = 0 if start_awake else int(math.ceil(wake / 0.01 - 1e-9))
    assert result.covered[k0:].min() >= 2, result.times[k0 + np.argmin(result.covered[k0:])]
    assert result.enabled[result.times < wake + FIX_DELAY].sum(axis=1).max() <= 4
    assert compute_metrics(result).chatter == 0


def test_search_metrics_sweep_runs(capsys):
    from camera_scheduler.search_metrics import main
    assert main(['--sweep', '--start-step', '180', '--laps', '0.05', '--wakes', '0.3',
                 '--policies', 'footprint']) == 0
    assert '0 of 4 runs with fewer than 2 covering cameras' in capsys.readouterr().out

