"""The tracker core's journal: a replay reproduces every published odometry exactly."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from ekf_tracker import synthetic as syn
from ekf_tracker.odometry import odometry_vector
from ekf_tracker.tracker import (
    journal_records,
    JournalError,
    KIND_ODOMETRY,
    KIND_START,
    replay_journal,
    TrackerCore,
)
from lsvls_bringup.core_configs import ekf_parameters

#: A non-default configuration: the replay must take it from the same values.
CHANGED = {'gate_probability': 0.999, 'measurement_cov_scale': 1.7, 'publish_timeout_s': 0.3,
           'pose_variance_floor': [1e-6, 2e-6, 3e-7]}


def values(mode: str = 'markers', **changed):
    out = ekf_parameters('tuned')
    out.update(measurement_mode=mode, **changed)
    return out


def live_run(core: TrackerCore, seed: int, *, duration_s: float = 6.0, gap_at_s: float = 3.0):
    """Feed a synthetic marker stream with a 0.5 s gap; publish at jittered node times."""
    rng = np.random.default_rng(seed)
    samples = list(syn.stream(syn.SyntheticConfig(duration_s=duration_s, seed=seed)))
    published, journal = [], []
    now = 0.0
    for s in samples:
        if gap_at_s <= s.t < gap_at_s + 0.5:
            continue
        while now < s.t:
            out = core.odometry(now)
            if out is not None:
                published.append(out)
            now += 0.02 + 0.004 * rng.standard_normal()
        core.markers(s.t + 0.003, s.t, s.markers, s.covs)
        if rng.random() < 0.5:
            out = core.odometry(s.t + 0.004)
            if out is not None:
                published.append(out)
        if rng.random() < 0.1:
            journal += core.take_journal()
    journal += core.take_journal()
    return published, journal


@pytest.mark.parametrize('changed', [{}, CHANGED])
def test_the_replay_of_the_journal_reproduces_every_publish_exactly(site, changed):
    vals = values(**changed)
    published, journal = live_run(TrackerCore(vals, site, journal=True), seed=3)
    assert len(published) > 200
    replayed = replay_journal(lambda: TrackerCore(vals, site), journal)
    assert len(replayed) == len(published)
    for a, b in zip(published, replayed):
        sa, va = odometry_vector(a.t_s, a.mean, a.covariance, 1e6)
        sb, vb = odometry_vector(b.t_s, b.mean, b.covariance, 1e6)
        assert sa == sb
        assert np.array_equal(va, vb)


def test_a_replay_with_other_parameters_differs(site):
    published, journal = live_run(TrackerCore(values(**CHANGED), site, journal=True), seed=4)
    replayed = replay_journal(lambda: TrackerCore(values(), site), journal)
    diffs = [np.max(np.abs(a.mean - b.mean)) for a, b in zip(published, replayed)]
    assert len(replayed) != len(published) or max(diffs) > 1e-6


def test_a_restart_record_starts_a_fresh_core(site):
    vals = values()
    first, j1 = live_run(TrackerCore(vals, site, journal=True), seed=5, duration_s=3.0)
    second, j2 = live_run(TrackerCore(vals, site, journal=True), seed=6, duration_s=3.0)
    assert j2[0] == KIND_START
    replayed = replay_journal(lambda: TrackerCore(vals, site), j1 + j2)
    assert len(replayed) == len(first) + len(second)
    assert all(np.array_equal(a.mean, b.mean) for a, b in zip(first + second, replayed))


def test_the_pixels_mode_journal_replays_exactly(site):
    from lsvls_bringup.pixel_pipeline import simulate_frames

    vals = values('pixels')
    live = TrackerCore(vals, site, journal=True)
    stream = simulate_frames(site, duration_s=4.0, seed=2)
    published = []
    for now, _, frames in stream.steps:
        for frame in frames:
            live.blobs(frame.arrival_time, frame.camera_id, frame.stamp, frame.blobs)
        out = live.odometry(now)
        if out is not None:
            published.append(out)
    assert len(published) > 100
    replayed = replay_journal(lambda: TrackerCore(vals, site), live.take_journal())
    assert [p.t_s for p in replayed] == [p.t_s for p in published]
    assert all(np.array_equal(a.covariance, b.covariance) for a, b in zip(published, replayed))


def test_odometry_is_withheld_when_stale_or_not_newer(site):
    core = TrackerCore(values(publish_timeout_s=0.2), site)
    assert core.odometry(0.0) is None                  # not initialised
    for s in syn.stream(syn.SyntheticConfig(duration_s=1.0, drop_probability=0.0)):
        core.markers(s.t, s.t, s.markers, s.covs)
    t_last = core.ekf.last_accept_time
    assert core.odometry(t_last + 0.05) is not None
    assert core.odometry(t_last + 0.01) is None        # not newer than the last publish
    assert core.counters['odom_skipped_clock'] == 1
    assert core.odometry(t_last + 0.5) is None         # stale
    assert core.counters['odom_stale_ticks'] == 1


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=60))
def test_a_malformed_journal_is_a_clear_error_or_is_read(data):
    try:
        records = list(journal_records(data))
    except JournalError:
        return
    for kind, now, payload in records:
        assert kind in (0.0, 1.0, 2.0, 3.0, KIND_ODOMETRY)
        assert isinstance(now, float) or math.isnan(now)
        assert payload.ndim == 1
