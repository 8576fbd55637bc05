"""The scheduler's coverage plan (``plan_coverage``) on the simulated route: how many cameras
it keeps awake and how it hands over and replaces, with min_cameras 1 and 2."""

import numpy as np
import pytest

from camera_scheduler.core import CameraScheduler, SchedulerConfig
from camera_scheduler.simulation import compute_metrics, simulate

WAKE = 0.3          # simulated wake-up delay, s (the scheduler's default belief)
FRAME = 0.01        # frame period, s
DECISION = 1 / 50   # decision period, s


def _covered_fraction(result, at_least: int, skip_s: float = 1.0) -> float:
    keep = result.times >= skip_s
    return float(np.mean(result.covered[keep] >= at_least))


@pytest.mark.parametrize('min_cameras', [1, 2])
def test_the_plan_covers_with_fewer_cameras_than_every_entering_one(site, min_cameras):
    planned = simulate(site, SchedulerConfig(min_cameras=min_cameras, plan_coverage=True),
                       laps=1.0, wake_delay_s=WAKE)
    entering = simulate(site, SchedulerConfig(min_cameras=min_cameras, plan_coverage=False),
                        laps=1.0, wake_delay_s=WAKE)
    assert _covered_fraction(planned, min_cameras) >= 0.99
    m_plan = compute_metrics(planned, skip_s=1.0)
    m_enter = compute_metrics(entering, skip_s=1.0)
    assert m_plan.mean_awake < m_enter.mean_awake
    if min_cameras == 1:
        assert m_plan.mean_awake <= 1.4, m_plan
    assert m_plan.chatter == 0


def test_the_plan_wakes_the_incoming_camera_before_the_outgoing_leaves(site):
    """With min_cameras 1 every hand-over overlaps: at every tick after the start a camera
    that delivers sees the markers, and each camera woken by the plan delivers before the
    sample it was woken for."""
    result = simulate(site, SchedulerConfig(min_cameras=1, plan_coverage=True), laps=1.0,
                      wake_delay_s=WAKE)
    woken = [r for _, r in result.reasons if 'the cover needs it' in r]
    assert len(woken) >= 8            # about one per camera on a lap of 16
    assert result.covered[result.times >= 1.0].min() >= 1


def test_the_only_camera_dying_is_replaced_within_suspect_frames_and_a_wake_up(site):
    cfg = SchedulerConfig(min_cameras=1, plan_coverage=True)
    sched = CameraScheduler(site, cfg)
    probe = simulate(site, cfg, laps=0.5, wake_delay_s=WAKE)
    k = int(np.argmax((probe.times > 3.0) & (probe.enabled.sum(axis=1) == 1)))
    t_fail = float(probe.times[k])
    victim = probe.camera_ids[int(np.argmax(probe.enabled[k]))]
    result = simulate(site, cfg, laps=0.5, wake_delay_s=WAKE, failures={victim: t_fail},
                      scheduler=sched)
    after = result.times >= t_fail
    ok = result.covered[after] >= 1
    back = float(result.times[after][np.argmax(~ok):][np.argmax(ok[np.argmax(~ok):])]) \
        if not ok.all() else t_fail
    bound = cfg.suspect_frames * FRAME + WAKE + 3 * DECISION
    assert back - t_fail <= bound, (victim, t_fail, back)
    assert any('replacement' in r for t, r in result.reasons if t >= t_fail)
