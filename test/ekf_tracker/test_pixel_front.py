"""The pixel front end (ekf_tracker.pixel_front): checks, stamp correction, offsets, filter."""

from functools import lru_cache
import math
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest
from site_helpers import default_site

from ekf_tracker import pixel_front as pf
from ekf_tracker.filter import WinderEkf
from ekf_tracker.pixel_update import PixelConfig

ROOT = Path(__file__).resolve().parents[2]


@lru_cache(maxsize=1)
def setup():
    from lsvls_bringup.core_configs import ekf_config

    site = default_site()
    config = ekf_config(site, 'tuned', ROOT / 'params', mode='pixels')
    return site, config


def make_front(**kw):
    site, config = setup()
    ekf = WinderEkf(config, pixel=PixelConfig(plane_height_m=site.route.height))
    return pf.PixelFront(site, ekf, pf.PixelFrontConfig(**kw))


def test_stamp_corrector_refuses_backwards_stamps_and_takes_queued_ones():
    corr = pf.StampCorrector([1])
    assert corr.correct(1, 1.0) is not None
    assert corr.correct(1, 0.995) is None
    assert corr.correct(1, 1.0) is not None       # queued behind the first: same stamp
    t, sigma = corr.correct(1, 1.0201)
    assert t == pytest.approx(1.0201, abs=2e-3) and sigma > 0.0
    assert corr.refused == 1


def test_offset_tracker_learns_the_difference_of_two_cameras():
    """Two cameras whose stamps are 2 ms late and 2 ms early: their innovations, after the
    current correction, teach the difference; the common part stays at the prior's 0."""
    site, _ = setup()
    tracker = pf.PixelOffsetTracker(site, 0.58, level_pull=0.0)

    class Update:
        markers = np.array([0, 1, 2])
        pixel_velocity = np.array([[200.0, 50.0], [180.0, 60.0], [210.0, 40.0]])

    for k in range(200):
        for cid, offset in ((1, 0.002), (2, -0.002)):
            upd = Update()
            # the residual left after the current correction
            upd.y = (-upd.pixel_velocity * (offset - tracker.offset(cid)[0])).reshape(-1)
            tracker.add(cid, 0.01 * k + 0.003 * cid, upd)
    e1, s1 = tracker.offset(1)
    e2, _ = tracker.offset(2)
    assert e1 - e2 == pytest.approx(0.004, abs=4e-4)
    assert e1 + e2 == pytest.approx(0.0, abs=1e-6)   # the gauge: the mean stays 0
    assert s1 < 0.002


def test_frames_are_refused_before_the_filter_with_a_counted_reason():
    front = make_front()
    blobs = np.array([[500.0, 400.0, 3.0]])
    assert front.push(99, 1.0, blobs) == (pytest.approx(math.nan, nan_ok=True), '')
    assert front.push(1, math.nan, blobs)[1] == ''
    assert front.push(1, 10.0, blobs, receive_time=9.0)[1] == ''      # 1 s in the future
    assert front.push(1, 1.0, blobs, receive_time=9.0)[1] == ''       # 8 s old
    assert front.push(1, 9.0, blobs, receive_time=9.0)[1] != ''       # reaches the filter
    assert front.push(1, 9.0, blobs, receive_time=9.01)[1] == ''      # the same stamp again
    c = front.counters
    assert (c['unknown_camera'], c['bad_stamp'], c['future_stamp'], c['stale_stamp'],
            c['stamp_order'], c['updates'], c['frames']) == (1, 1, 1, 1, 1, 1, 6)
    assert not front.ekf.initialised


@given(cid=st.integers(-3, 40), stamp=st.floats(allow_nan=True, allow_infinity=True),
       receive=st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),
       blobs=hnp.arrays(np.float64, hnp.array_shapes(min_dims=1, max_dims=3, max_side=6),
                        elements=st.floats(allow_nan=True, allow_infinity=True, width=32)))
def test_any_frame_gives_an_outcome_and_never_raises(cid, stamp, receive, blobs):
    front = make_front()
    t, outcome = front.push(cid, stamp, blobs, receive_time=receive)
    assert isinstance(outcome, str)
    refused = sum(front.counters[k] for k in pf.REFUSALS)
    assert refused + front.counters['updates'] == front.counters['frames'] == 1
    assert (outcome == '') == (refused == 1)


def test_two_simulated_cameras_start_and_track_the_winder():
    """Cameras 1 and 2 (both see the start of the route), 3 s of the shipped camera model:
    the filter starts from one-camera poses and tracks to a few millimetres."""
    from wiimote_driver.sim_backend import ScriptedTruth, SimParams, SimulatedWiimote

    site, _ = setup()
    front = make_front(offsets_settle_s=0.5)
    truth = ScriptedTruth(site.route, site.markers)
    cams = [SimulatedWiimote(c, truth, SimParams(), seed=3)
            for c in site.cameras if c.camera_id in (1, 2)]
    outcomes, errors = [], []
    for step in range(1, 301):
        now = 0.01 * step
        frames = sorted((f for cam in cams for f in cam.frames_until(now)),
                        key=lambda f: f.arrival_time)
        for f in frames:
            outcomes.append(front.push(f.camera_id, f.stamp, f.blobs, receive_time=now)[1])
        if front.ekf.initialised and now > 1.0:
            mean, _ = front.ekf.predict_at(now)
            x, y = site.route.state_at(now)[:2]
            errors.append(math.hypot(mean[0] - x, mean[1] - y))
    assert 'initialised' in outcomes and outcomes.count('applied') > 300
    assert not any(o.startswith('reset') for o in outcomes), outcomes
    assert errors and max(errors) < 0.01 and float(np.sqrt(np.mean(np.square(errors)))) < 0.003
