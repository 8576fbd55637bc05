"""Property-based fuzzing of the cores behind every camera and estimate callback (issue 16).

Whatever a misbehaving publisher sends (any camera id, any stamp, any array shape, NaN and
infinite values), the frame synchroniser, the camera scheduler and the EKF do not raise,
count what they refuse, emit only well-formed output, and keep working on good input after.
"""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
STAMPS = st.one_of(st.floats(-1e12, 1e12), st.just(math.nan), st.just(math.inf),
                   st.floats(0.0, 2.0))
ARRAYS = hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=3, min_side=0,
                                                 max_side=60), elements=FLOATS)
CAMERA_IDS = st.one_of(st.integers(-5, 40), st.just(1), st.just(2))
#: arrays of the shapes the callbacks expect, with values near and far from plausible
NEAR = st.one_of(st.floats(-1100.0, 1100.0), FLOATS)
BLOB_ARRAYS = st.one_of(ARRAYS, hnp.arrays(np.float64, st.tuples(st.integers(0, 6),
                                                                  st.just(3)), elements=NEAR))
MARKER_ARRAYS = st.one_of(ARRAYS, hnp.arrays(np.float64, (3, 3), elements=st.one_of(
    st.floats(-5.0, 5.0), FLOATS)), hnp.arrays(np.float64, (4,), elements=st.floats(-5, 5)))
COV_ARRAYS = st.one_of(st.none(), ARRAYS, hnp.arrays(np.float64, (3, 3, 3), elements=st.one_of(
    st.floats(0.0, 1e-4), FLOATS)), hnp.arrays(np.float64, (4, 4), elements=st.floats(0, 1e-4)))

#: a good blob frame (three blobs inside the 1024 x 768 image)
BLOBS = np.array([[500.0, 400.0, 3.0], [520.0, 410.0, 3.0], [540.0, 380.0, 3.0]])


def _good_stream(start: float, frames: int) -> list[tuple[int, float, np.ndarray]]:
    out = []
    for k in range(frames):
        out.append((1, start + 0.01 * k + 0.0001, BLOBS))
        out.append((2, start + 0.01 * k + 0.0004, BLOBS))
    return out


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(CAMERA_IDS, STAMPS, BLOB_ARRAYS, st.one_of(st.none(), STAMPS)),
                max_size=12))
def test_frame_synchroniser_survives_any_input(junk):
    from triangulation.sync import FrameSynchroniser, SyncConfig

    sync = FrameSynchroniser([1, 2], SyncConfig(max_future_s=0.5, max_age_s=2.0))
    sets = []
    for cid, stamp, blobs, receive in junk:
        sets += sync.push(cid, stamp, blobs, receive_time=receive)
    # good frames after the junk, stamped after anything the junk may have set as the
    # newest (a stream resuming after a silence)
    start = 1e12 + 10.0
    for cid, stamp, blobs in _good_stream(start, 40):
        sets += sync.push(cid, stamp, blobs, receive_time=stamp + 0.02)
    for fs in sets:
        assert math.isfinite(fs.epoch)
        for obs in fs.observations:
            assert obs.blobs.shape[1] == 3 and obs.blobs.shape[0] <= 4
            assert np.isfinite(obs.blobs).all()
            assert ((obs.blobs[:, 0] >= 0) & (obs.blobs[:, 0] <= 1024)).all()
    assert any(fs.epoch > start and fs.camera_ids == (1, 2) for fs in sets)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(CAMERA_IDS, STAMPS, BLOB_ARRAYS, st.one_of(st.none(), STAMPS)),
                max_size=12),
       st.lists(st.tuples(STAMPS, FLOATS, FLOATS, FLOATS), max_size=4))
def test_camera_scheduler_survives_any_input(site, frames, estimates):
    from camera_scheduler.core import CameraScheduler
    from camera_scheduler.prediction import WinderEstimate

    sched = CameraScheduler(site)
    for t, x, y, yaw in estimates:
        try:
            est = WinderEstimate(t=t, x=x, y=y, z=0.3, yaw=yaw)
        except ValueError:
            continue
        sched.update_estimate(est)
    good = sched.on_frames(frames)
    assert len(good) == len(frames)
    decisions = sched.step(1.0)
    assert {d.camera_id for d in decisions} == set(sched.camera_ids)
    assert sched.on_frame(1, 1.01, BLOBS) in (True, False)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(['markers', 'pose']), STAMPS, MARKER_ARRAYS,
                          COV_ARRAYS), max_size=10))
def test_ekf_survives_any_measurement(site, junk):
    from ekf_tracker.filter import WinderEkf
    from lsvls_bringup.core_configs import ekf_config
    from lsvls_core.paths import params_dir

    ekf = WinderEkf(ekf_config(site, 'tuned', params_dir(), mode='markers'))
    for kind, t, z, cov in junk:
        if kind == 'markers':
            outcome = ekf.update_markers(t, z, cov)
        else:
            outcome = ekf.update_pose(t, z, cov)
        assert isinstance(outcome, str)
        if ekf.initialised:
            assert np.isfinite(ekf.state).all() and np.isfinite(ekf.covariance).all()


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(['markers', 'pose', 'odometry']), STAMPS, STAMPS,
                          MARKER_ARRAYS, COV_ARRAYS), max_size=12))
def test_tracker_core_survives_any_input_and_publishes_only_finite_odometry(site, junk):
    """The ekf_tracker node's core (``ekf_tracker.tracker``): any input, any publish time."""
    from ekf_tracker.tracker import replay_journal, TrackerCore
    from lsvls_bringup.core_configs import ekf_parameters

    values = ekf_parameters('tuned')
    core = TrackerCore(values, site, journal=True)
    published = []
    for kind, now, t, z, cov in junk:
        if kind == 'markers':
            assert isinstance(core.markers(now, t, z, cov), str)
        elif kind == 'pose':
            assert isinstance(core.pose(now, t, z, cov), str)
        else:
            out = core.odometry(now)
            if out is not None:
                assert np.isfinite(out.mean).all() and np.isfinite(out.covariance).all()
                assert math.isfinite(out.t_s)
                published.append(out)
    # whatever came in, the journal replays to the same publishes
    replayed = replay_journal(lambda: TrackerCore(values, site), core.take_journal())
    assert [p.t_s for p in replayed] == [p.t_s for p in published]
    assert all(np.array_equal(a.mean, b.mean) for a, b in zip(published, replayed))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(STAMPS, FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, FLOATS, STAMPS,
                          st.booleans()), max_size=12), st.floats(0.0, 100.0))
def test_controller_core_survives_any_odometry_and_commands_only_finite_values(site, junk,
                                                                            start):
    """The winder_controller node's core: any odometry values and arrival times."""
    from winder_controller.controller_core import WinderControllerCore

    core = WinderControllerCore(site.route)
    now = start
    for stamp, x, y, yaw, v, w, var, arrival, tick in junk:
        assert isinstance(core.on_odometry(stamp, x, y, yaw, v, w, var, arrival), bool)
        if tick:
            now += 0.02
            out = core.tick(now)
            values = out.signal_array()
            assert all(math.isfinite(value) for value in values), values
            assert math.isfinite(out.control.v) and math.isfinite(out.control.w)
