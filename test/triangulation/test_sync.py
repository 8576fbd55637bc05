"""FrameSynchroniser tested like message_filters' test_approxsync: mock frames, no spinning."""

import math

import numpy as np
import pytest
from synth import ClockModel, simulate

from triangulation.sync import (
    associate_blobs,
    CameraClock,
    FrameSynchroniser,
    interpolate_blobs,
    SyncConfig,
)

BLOB = np.array([[500.0, 400.0, 3.0]])


def feed(sync, frames):
    sets = []
    for cid, stamp, blobs in frames:
        sets += sync.push(cid, stamp, blobs)
    return sets


def regular(cid, phase, n, period=0.01, blobs=BLOB):
    return [(cid, phase + k * period, blobs) for k in range(n)]


def merged(*streams):
    return sorted((f for s in streams for f in s), key=lambda f: f[1])


def test_two_cameras_in_step_give_one_set_per_period():
    sync = FrameSynchroniser([1, 2])
    sets = feed(sync, merged(regular(1, 0.1000, 50), regular(2, 0.1002, 50)))
    assert len(sets) >= 45
    epochs = np.array([s.epoch for s in sets])
    assert np.allclose(np.diff(epochs), 0.01)
    assert all(s.camera_ids == (1, 2) for s in sets)
    assert sync.counters['sets'] == len(sets)


def test_camera_not_awake_is_not_waited_for_and_awake_late_camera_is():
    frames = merged(regular(1, 0.1000, 30), regular(2, 0.1003, 30))
    sync = FrameSynchroniser([1, 2, 3], SyncConfig(max_wait_s=0.05))
    sync.set_awake([1, 2, 3])
    # camera 3 is awake and sent one frame: the sets wait for it until max_wait
    sets = feed(sync, [(3, 0.0995, BLOB)] + frames[:10])
    assert sets == [] or sets[-1].epoch <= 0.0995 + sync.slop
    sync2 = FrameSynchroniser([1, 2, 3], SyncConfig(max_wait_s=0.05))
    sync2.set_awake([1, 2])
    sets2 = feed(sync2, [(3, 0.0995, BLOB)] + frames[:10])
    assert len(sets2) > len(sets)
    assert all(3 not in s.camera_ids or abs(s.epoch - 0.0995) <= sync2.slop for s in sets2)


def test_camera_that_stops_is_no_longer_waited_for_after_max_wait():
    sync = FrameSynchroniser([1, 2, 3], SyncConfig(max_wait_s=0.03))
    frames = merged(regular(1, 0.1, 60), regular(2, 0.1004, 60), regular(3, 0.1007, 20))
    sets = feed(sync, frames)
    epochs = np.array([s.epoch for s in sets])
    assert np.allclose(np.diff(epochs), 0.01)  # no set is lost when camera 3 goes silent
    assert epochs[-1] > 0.1 + 0.55
    with3 = [s for s in sets if 3 in s.camera_ids]
    assert 15 <= len(with3) <= 21


def test_camera_waking_joins_the_sets():
    sync = FrameSynchroniser([1, 2, 3])
    frames = merged(regular(1, 0.1, 60), regular(2, 0.1004, 60), regular(3, 0.3007, 30))
    sets = feed(sync, frames)
    joined = [s.epoch for s in sets if 3 in s.camera_ids]
    assert joined and min(joined) == pytest.approx(0.30, abs=0.011)
    assert len(joined) >= 27


def test_lost_frames_are_counted_and_interpolated_across():
    frames = [f for k, f in enumerate(regular(1, 0.1003, 80)) if k % 7 != 3]
    sync = FrameSynchroniser([1, 2])
    sets = feed(sync, merged(frames, regular(2, 0.1, 80)))
    assert sync.counters['lost_frames'] == sum(1 for k in range(80) if k % 7 == 3)
    assert sync.clock(1).slope == pytest.approx(0.01, rel=1e-6)
    assert len([s for s in sets if 1 in s.camera_ids]) >= 70


def test_clock_model_recovers_drift_and_removes_jitter():
    rng = np.random.default_rng(3)
    clock = CameraClock(forgetting=1 - 1 / 2000, prior_weight=2.5e5)
    model = ClockModel(phase=0.0042, drift_ppm=80.0, jitter=1e-3)
    capture = model.capture_times(0.0, 40.0)
    stamps = capture + rng.normal(0, 1e-3, capture.size)
    errs = []
    for k, (t, s) in enumerate(zip(capture, stamps)):
        index = clock.index_of(s)
        assert index == k
        corrected, _ = clock.update(index, s)
        errs.append(corrected - t)
    errs = np.array(errs[1000:])
    # slope standard error with 2000 frames of 1 ms jitter: ~1 ppm
    assert clock.drift_ppm == pytest.approx(80.0, abs=6.0)
    # the corrected stamp is much better than the raw one and as good as the model says
    assert np.sqrt(np.mean(errs ** 2)) < 0.1e-3
    assert np.sqrt(np.mean(errs ** 2)) < 3 * clock.timing_sigma()
    assert math.sqrt(clock.jitter_var) == pytest.approx(1e-3, rel=0.3)


def test_clock_model_keeps_stamp_outliers_out():
    clock = CameraClock()
    for k in range(300):
        s = 0.01 * k + (0.004 if k % 50 == 25 else 0.0)
        corrected, outlier = clock.update(clock.index_of(s), s)
        assert outlier == (k % 50 == 25 and k > 3)
        assert corrected == pytest.approx(0.01 * k, abs=2e-4)


def test_long_silence_restarts_the_clock_model():
    sync = FrameSynchroniser([1, 2])
    feed(sync, merged(regular(1, 0.1, 30), regular(2, 0.1004, 30)))
    feed(sync, merged(regular(1, 3.1055, 30), regular(2, 3.1001, 30)))
    assert sync.counters['clock_resets'] == 2
    assert sync.counters['future_stamp'] == 0
    clock = sync.clock(1)
    assert clock.predict(clock.newest_index) == pytest.approx(3.1055 + 0.29, abs=1e-6)


def test_interpolation_puts_a_moving_blob_at_the_epoch():
    a = np.array([[100.0, 200.0, 3.0], [600.0, 300.0, 2.0]])
    b = np.array([[610.0, 305.0, 2.0], [110.0, 204.0, 3.0]])  # slots swapped
    out, scale, unmatched = interpolate_blobs(a, 1.000, b, 1.010, 1.003, gate_px=25.0)
    assert unmatched == 0
    assert np.allclose(out[:, :2], [[103.0, 201.2], [603.0, 301.5]])
    assert np.allclose(scale, math.sqrt(0.7 ** 2 + 0.3 ** 2))
    out, scale, unmatched = interpolate_blobs(a, 1.000, b[:1], 1.010, 1.008, gate_px=25.0)
    assert unmatched == 0 and out.shape == (1, 3)  # the nearer frame's blobs are the base
    assert np.allclose(out[0, :2], [608.0, 304.0])
    out, scale, unmatched = interpolate_blobs(a, 1.000, b[:1], 1.010, 1.002, gate_px=25.0)
    assert unmatched == 1 and out.shape == (2, 3)
    assert np.allclose(out[:, :2], [[100.0, 200.0], [602.0, 301.0]])
    assert np.allclose(scale, [1.0, math.sqrt(0.8 ** 2 + 0.2 ** 2)])


def test_associate_blobs_respects_the_gate():
    a = np.array([[0.0, 0.0], [100.0, 0.0]])
    b = np.array([[101.0, 0.0], [300.0, 0.0]])
    assert associate_blobs(a, b, 5.0) == [(1, 0)]
    assert associate_blobs(a, np.zeros((0, 2)), 5.0) == []


def test_skew_is_compensated_for_free_running_clocks(site):
    rng = np.random.default_rng(7)
    frames = simulate(site, 0.3, 2.3, [1, 2], rng, pixel_sigma=0.0, quantise=False)
    truth_err = {True: [], False: []}
    for compensate in (True, False):
        sync = FrameSynchroniser(site.camera_ids, SyncConfig(compensate=compensate))
        capture = {}
        for f in frames:
            capture[(f.camera_id, f.stamp)] = f.capture
            for fs in sync.push(f.camera_id, f.stamp, f.blobs):
                if fs.epoch < 0.8:
                    continue
                for o in fs.observations:
                    # timing error of the observation = error of the stamps it was built on
                    truth_err[compensate].append(capture[(o.camera_id, o.raw_stamp)]
                                                 - (o.corrected_stamp if compensate
                                                    else fs.epoch))
        stats = sync.skew_stats()
        if compensate:
            assert stats['skew_after_rms'] < 0.5e-3
            assert 2e-3 < stats['skew_before_rms'] < 4.5e-3
        else:
            assert stats['skew_after_rms'] == stats['skew_before_rms']
    # clock correction: corrected stamps within a fraction of the 1 ms jitter
    assert np.sqrt(np.mean(np.square(truth_err[True]))) < 0.35e-3
    assert np.sqrt(np.mean(np.square(truth_err[False]))) > 2e-3


@pytest.mark.parametrize('bad,key', [
    ((99, 0.15, BLOB), 'unknown_camera'),
    ((1, float('nan'), BLOB), 'bad_stamp'),
    ((1, 0.1505, np.array([[np.nan, 3.0, 1.0], [500.0, 400.0, 3.0]])), 'invalid_blobs'),
    ((1, 0.1505, np.array([[1500.0, 3.0, 1.0]])), 'invalid_blobs'),
    ((1, 0.1505, np.array([[100.0, -3.0, 1.0]])), 'invalid_blobs'),
    ((1, 0.1505, np.tile(BLOB, (5, 1))), 'too_many_blobs'),
    ((1, 0.1505, np.zeros((2, 2))), 'malformed_frame'),
    ((1, 0.05, BLOB), 'non_monotonic_stamp'),
    ((1, 90.0, BLOB), 'future_stamp'),
])
def test_bad_frames_are_dropped_counted_and_the_stream_goes_on(bad, key):
    sync = FrameSynchroniser([1, 2])
    first = merged(regular(1, 0.1001, 5), regular(2, 0.1004, 5))
    rest = merged([(1, 0.1501 + 0.01 * k, BLOB) for k in range(1, 20)],
                  regular(2, 0.1504, 20))
    sets = feed(sync, first)
    sets += sync.push(*bad)
    sets += feed(sync, rest)
    assert sync.counters[key] >= 1
    assert all(np.isfinite(o.blobs).all() for s in sets for o in s.observations)
    assert all(o.blobs.shape[0] <= 4 for s in sets for o in s.observations)
    assert sets[-1].epoch > 0.3 and sets[-1].camera_ids == (1, 2)


def test_future_and_stale_stamps_against_receive_time():
    sync = FrameSynchroniser([1, 2], SyncConfig(max_future_s=0.5, max_age_s=2.0))
    assert sync.push(1, 10.0, BLOB, receive_time=5.0) == []
    assert sync.push(1, 1.0, BLOB, receive_time=5.0) == []
    assert sync.counters['future_stamp'] == 1 and sync.counters['stale_stamp'] == 1
    sets = feed(sync, merged(regular(1, 4.9, 10), regular(2, 4.9003, 10)))
    assert sets and sync.counters['frames'] == 20


def test_last_frames_are_extrapolated_and_a_far_first_frame_is_left_out():
    # camera 3 stops after 20 frames, its last one 4.3 ms before an epoch
    moving = [(3, 0.1057 + 0.01 * k, np.array([[500.0 + 2.0 * k, 400.0, 3.0]]))
              for k in range(20)]
    sync = FrameSynchroniser([1, 2, 3], SyncConfig(max_wait_s=0.03))
    sets = feed(sync, merged(regular(1, 0.1, 40), regular(2, 0.1004, 40), moving))
    last = [s for s in sets if 3 in s.camera_ids][-1]
    obs = [o for o in last.observations if o.camera_id == 3][0]
    assert sync.counters['observations_extrapolated'] >= 1
    assert last.epoch == pytest.approx(0.30, abs=1e-9)
    # the blob moves 2 px per 10 ms: extrapolated to the epoch, not left at its last frame
    k_last = 19
    expected_u = 500.0 + 2.0 * (k_last + (last.epoch - (0.1057 + 0.01 * k_last)) / 0.01)
    assert obs.blobs[0, 0] == pytest.approx(expected_u, abs=1e-6)
    # camera 4 wakes with its first frame 4.5 ms after an epoch (cameras 1, 2 at +7 ms):
    # the set of that epoch leaves it out, the next one interpolates it
    sync = FrameSynchroniser([1, 2, 4])
    sets = feed(sync, merged(regular(1, 0.1070, 40), regular(2, 0.1074, 40),
                             regular(4, 0.2045, 10)))
    assert sync.counters['observations_dropped_skew'] >= 1
    first4 = min(s.epoch for s in sets if 4 in s.camera_ids)
    assert first4 == pytest.approx(0.21, abs=1e-9)


def test_the_frame_id_of_a_frame_is_checked_in_the_core():
    sync = FrameSynchroniser([1, 2])
    assert sync.accepts_frame_id(1, 'camera_01_optical')
    assert not sync.accepts_frame_id(1, 'camera_02_optical')      # another camera's topic
    assert not sync.accepts_frame_id(1, 'camera_09_optical')      # not in the rig
    assert not sync.accepts_frame_id(1, 'map')
    assert not sync.accepts_frame_id(1, None)                     # not a frame at all
    c = sync.counters
    assert (c['frame_id_mismatch'], c['camera_not_in_rig'], c['unknown_camera_id'],
            c['malformed_frame']) == (1, 1, 1, 1)
