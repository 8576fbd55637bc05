"""A camera that stops delivering: suspect after a few frames (a replacement is woken at once),
kept on while no other pair covers (its frames may come back), woken again as last resort."""

import math

from hypothesis import example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.simulation import simulate

WAKE = 0.3          # simulated wake-up delay, s
DECISION = 1 / 50   # simulator decision period, s
FRAME = 1 / 100     # frame period, s


def _first(reasons, text, after=-math.inf):
    return min((t for t, r in reasons if text in r and t >= after), default=math.inf)


@pytest.mark.parametrize('suspect_frames', [5, 25])
def test_replacement_is_woken_after_suspect_frames(site, suspect_frames):
    """Camera 3 stops at 1.9 s, where camera 1 or 2 still sees the markers: the replacement
    is woken suspect_frames frame periods after its last frame, not fail_frames."""
    t_stop = 1.9
    cfg = SchedulerConfig(suspect_frames=suspect_frames, plan_coverage=False)
    result = simulate(site, cfg, laps=0.2, wake_delay_s=WAKE, failures={3: t_stop})
    woken = _first(result.reasons, 'activate: replacement', after=t_stop)
    assert t_stop + suspect_frames * FRAME - FRAME <= woken
    assert woken <= t_stop + suspect_frames * FRAME + 2 * DECISION + 1e-9
    assert any('suspect: camera_03' in r for _, r in result.reasons) == (suspect_frames < 25)


class _Logged(CameraScheduler):
    """Records the reason of every decision (KEEP ones included) with its time."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.log = []

    def step(self, t):
        decisions = super().step(t)
        self.log += [(t, d.reason) for d in decisions if d.reason]
        return decisions


def test_a_woken_camera_without_frames_is_suspect_after_its_wake_up_plus_grace(site):
    """Camera 5 is dead from the start: when woken it is suspect one wake-up + wake_grace_s
    later (a replacement could be woken then) and failed after wake_timeout_s."""
    sched = _Logged(site, SchedulerConfig(wake_grace_s=0.1))
    simulate(site, laps=0.25, wake_delay_s=WAKE, failures={5: 0.0}, scheduler=sched)
    woken = _first(sched.log, 'camera_05 activate')
    suspect = _first(sched.log, 'camera_05 suspect: no frame')
    failed = _first(sched.log, 'camera_05 failed: no frame')
    assert woken + WAKE + 0.1 - 1e-9 <= suspect <= woken + WAKE + 0.1 + DECISION + 1e-9
    assert failed >= woken + SchedulerConfig().wake_timeout_s - 1e-9
    assert sched.stats.suspects >= 1


@pytest.mark.parametrize('hold', [True, False])
def test_a_camera_that_stops_in_a_two_camera_stretch_is_kept_on(site, hold):
    """Camera 4 sends nothing from 2.6 s to 3.2 s, where only cameras 3 and 4 see the
    markers: it is reported failed after fail_frames; held, it stays on and delivers again
    when its frames come back; not held, it is off until its retry."""
    cfg = SchedulerConfig(hold_failed=hold)
    sched = CameraScheduler(site, cfg)
    result = simulate(site, laps=0.2, wake_delay_s=WAKE, outages=[(4, 2.6, 3.2)],
                      scheduler=sched)
    c4 = result.camera_ids.index(4)
    window = (result.times >= 2.6) & (result.times < 3.5)
    assert sched.stats.failures == 1
    assert result.enabled[window, c4].all() == hold
    after = (result.times >= 3.2 + 2 * DECISION) & (result.times < 3.5)
    assert (result.covered[after].min() >= 2) == hold
    assert (sched.stats.recoveries == 1) == hold
    assert (4 in sched.failed()) != hold


@pytest.mark.slow
@settings(max_examples=8, deadline=None, derandomize=True)
@given(camera=st.integers(1, 16), start=st.floats(0.0, 1.0), length=st.floats(0.1, 0.6))
@example(camera=4, start=0.09, length=0.5)   # off until its retry without hold_failed
@example(camera=9, start=0.5, length=0.5)
def test_coverage_returns_when_a_camera_comes_back(site, camera, start, length):
    """Any camera, silent for 0.1-0.6 s from any time of the lap while it is awake or not:
    once its frames are back, two cameras cover again within one wake-up (+ 2 decisions)
    -- a camera failed in a two-camera stretch is not left off until its retry."""
    route = site.route
    t0 = 1.0 + start * route.lap_period
    t1 = t0 + length
    laps = (t1 + 3.0) / route.lap_period
    result = simulate(site, SchedulerConfig(), laps=laps, wake_delay_s=WAKE,
                      outages=[(camera, t0, t1)], seed=camera)
    back = result.times >= t1 + WAKE + 2 * DECISION
    assert result.covered[back].min() >= 2, result.times[back][np.argmin(result.covered[back])]
    assert result.covered[result.times < t0].min() >= 2


@pytest.mark.parametrize('grace', [0.25, 0.0])
def test_a_silence_of_every_camera_at_once_blames_none(site, grace):
    """Every camera sends nothing from 1.9 s to 2.1 s (a starved host, not a camera): no
    camera is suspect and none is woken as a replacement, while up to stall_grace_s of the
    common silence is forgiven; without it the scheduler wakes replacements (more load)."""
    cfg = SchedulerConfig(stall_grace_s=grace, plan_coverage=False)
    sched = CameraScheduler(site, cfg)
    stall = [(cam.camera_id, 1.9, 2.1) for cam in site.cameras]
    result = simulate(site, laps=0.2, wake_delay_s=WAKE, outages=stall, scheduler=sched)
    replaced = _first(result.reasons, 'activate: replacement', after=1.9)
    if grace:
        assert sched.stats.suspects == 0 and replaced == math.inf
    else:
        assert sched.stats.suspects >= 1 and replaced < 2.2
